"""Light-distance dependence: inverse-square quarters at double distance; offset follows 1/(C + U)."""


from ._common import CheckResult, Renderer, cli, plane_scene, reference_renderer, timed_check

NAME = "light_distance_dependence"
TOLERANCE = 1e-12
REASON = "f_att is evaluated in closed form at the exact distance: float64 rounding"
_CAMERA = {"type": "orthographic", "position": [0, 0, 10], "height": 0.2}


def centre_luminance(renderer: Renderer, height: float, attenuation: object) -> float:
    light = {"type": "point", "position": [0, 0, height], "spectrum": "illuminant:D65", "attenuation": attenuation}
    return float(renderer(plane_scene([light], _CAMERA, material={"k_a": 0.0}, size=1))[0, 0, 1])


def run(quick: bool = False, renderer: Renderer = reference_renderer) -> CheckResult:
    heights = [1.0, 3.0] if quick else [0.5, 1.0, 2.0, 3.0, 7.5]
    offset = 1.5

    def measure() -> tuple[float, str]:
        errors = []
        for u in heights:
            ratio = centre_luminance(renderer, 2 * u, "inverse_square") / centre_luminance(renderer, u, "inverse_square")
            errors.append(abs(ratio / 0.25 - 1.0))
            measured = centre_luminance(renderer, u, {"model": "offset", "c": offset})
            errors.append(abs(measured * (offset + u) - 1.0))
        return max(errors), f"U = {heights}; inverse-square ratio at 2U, and offset C = {offset}"

    return timed_check(NAME, TOLERANCE, REASON, measure)


if __name__ == "__main__":
    cli(run)
