"""Additivity of lights: a two-light render equals the sum of the one-light renders, with
the ambient term counted once."""


import spectral_phong as sp

from ._common import CheckResult, Renderer, cli, reference_renderer, relative_error, timed_check

NAME = "additivity_of_lights"
TOLERANCE = 1e-12
REASON = "the equation is a sum over lights: float64 rounding of the reordered sum"


def _scene(lights: list[dict], ambient: float, size: int) -> sp.Scene:
    return sp.Scene.from_dict({
        "render": {"width": size, "height": size, "spectral_step": 0, "white": "illuminant:D65"},
        "camera": {"position": [0, 2, 6], "look_at": [0, 0.4, 0], "fov": 45},
        "ambient": {"spectrum": "illuminant:D65", "intensity": ambient},
        "lights": lights,
        "materials": [{"name": "ball", "diffuse": "colorchecker:blue", "k_d": 0.6, "k_s": 0.4, "n": 25},
                      {"name": "floor", "diffuse": "colorchecker:neutral 8", "k_d": 0.9, "k_s": 0.0}],
        "objects": [{"type": "sphere", "center": [0, 0.8, 0], "radius": 0.8, "material": "ball"},
                    {"type": "plane", "point": [0, 0, 0], "normal": [0, 1, 0], "material": "floor"}],
    }, source="validation")


def run(quick: bool = False, renderer: Renderer = reference_renderer) -> CheckResult:
    size = 24 if quick else 64
    first = {"type": "point", "position": [3, 4, 3], "spectrum": "illuminant:A", "attenuation": "inverse_square", "intensity": 20.0}
    second = {"type": "directional", "direction": [-1, 1.5, 0.5], "spectrum": "illuminant:FL11", "intensity": 0.7}

    def measure() -> tuple[float, str]:
        both = renderer(_scene([first, second], 0.15, size))
        parts = renderer(_scene([first], 0.15, size)) + renderer(_scene([second], 0.0, size))
        return relative_error(both, parts), f"{size}×{size}; point (A, inverse square) + directional (FL11), shadows on"

    return timed_check(NAME, TOLERANCE, REASON, measure)


if __name__ == "__main__":
    cli(run)
