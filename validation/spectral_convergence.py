"""Spectral convergence: the grid method tends to the reference as the step falls,
with its observed order (a smooth scene: blackbody light on a ColorChecker sphere)."""

from dataclasses import replace

import numpy as np

import spectral_phong as sp

from ._common import CheckResult, cli, timed_check

NAME = "spectral_convergence"
REASON = "max relative XYZ error at 2 nm, and an observed order ≥ 1 (rectangle rule on point samples)"
TOLERANCE = 1e-3


def run(quick: bool = False, renderer: object = None) -> CheckResult:
    steps = [20.0, 10.0, 5.0, 2.0] if quick else [40.0, 20.0, 10.0, 5.0, 2.0]
    scene = sp.Scene.from_dict(
        {
            "render": {"width": 16, "height": 16, "spectral_step": 0},
            "camera": {"type": "orthographic", "position": [0, 0, 5], "height": 2.0},
            "lights": [{"type": "directional", "direction": [0.3, 0.2, 1], "spectrum": "blackbody:4000"}],
            "materials": [{"name": "m", "diffuse": "colorchecker:orange", "k_d": 0.8, "k_s": 0.2, "n": 20}],
            "objects": [{"type": "sphere", "center": [0, 0, 0], "radius": 0.9, "material": "m"}],
        },
        source="validation",
    )

    def measure() -> tuple[float, str]:
        reference = sp.render(scene, "reference", spectral=False).xyz
        errors = np.array(
            [
                float(
                    np.max(
                        np.abs(sp.render(replace(scene, render=replace(scene.render, step_nm=s)), "grid", spectral=False).xyz - reference)
                    )
                    / reference.max()
                )
                for s in steps
            ]
        )
        order = float(np.polyfit(np.log(steps), np.log(errors), 1)[0])
        detail = ", ".join(f"{s:g} nm: {e:.1e}" for s, e in zip(steps, errors, strict=True)) + f"; observed order {order:.2f}"
        return (float(errors[-1]) if order >= 1.0 else float("inf")), detail

    return timed_check(NAME, TOLERANCE, REASON, measure)


if __name__ == "__main__":
    cli(run)
