"""Depth convergence: as render.max_depth rises the image of the built-in glass scene converges, and
at every depth its difference from the deepest render stays inside the bound that render states."""

import numpy as np

import spectral_phong as sp
from spectral_phong.scene import builtin_scene_path

from ._common import CheckResult, Renderer, cli, reference_renderer, rendered_with_bound, timed_check

NAME = "depth_convergence"
TOLERANCE = 1e-12
REASON = "the bound holds by construction (docs/methods.md, \"Recursion\"): float64 rounding beyond it"


def run(quick: bool = False, renderer: Renderer = reference_renderer) -> CheckResult:
    width, depths = (48, (0, 1, 2, 4)) if quick else (128, (0, 1, 2, 3, 4, 6, 8))
    deepest = 12

    def render_at(depth: int) -> tuple[np.ndarray, float]:
        scene = sp.load_scene(builtin_scene_path("glass"), [f"render.width={width}", f"render.height={width * 9 // 16}",
                                                                f"render.max_depth={depth}", "render.min_weight=0"])
        return rendered_with_bound(scene, renderer)

    def measure() -> tuple[float, str]:
        limit, _ = render_at(deepest)
        excess, steps, differences = -np.inf, [], []
        for depth in depths:
            xyz, bound = render_at(depth)
            differences.append(float(np.max(np.abs(xyz - limit))))
            excess = max(excess, differences[-1] - bound)
            steps.append(f"depth {depth}: {differences[-1]:.2e} ≤ {bound:.2e}")
        converging = all(later <= earlier * (1 + 1e-9) for earlier, later in zip(differences, differences[1:], strict=False))
        return (max(excess, 0.0) if converging else float("inf")), (f"glass at {width} px wide against depth {deepest}: "
                                                                      + "; ".join(steps))

    return timed_check(NAME, TOLERANCE, REASON, measure)


if __name__ == "__main__":
    cli(run)
