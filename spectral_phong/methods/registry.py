"""The one registry of evaluation methods: what each is, what it costs, where it is exact, how auto may try it.

Each entry of ``METHODS`` is a ``Method`` with its strategy (methods.strategies), which samples, costs and sets up
its renders; adding a method means adding one entry, and its name to spectral_phong.method_names (which the scene
parser reads, below the methods; a test holds the two equal).

| method | spectral samples | exact? |
| --- | --- | --- |
| reference | the 1 nm grid, 360–830 nm | ground truth |
| grid | a uniform grid of ``render.step`` nm (spectra hat/point-sampled onto it) | approximate |
| adaptive | grid's, and a dispersive refraction's 1 nm paths where glass disperses | approximate |
| quadrature | per emitter ``render.samples`` nodes for X, Y, Z: Gauss for S·(x̄+ȳ+z̄), moments per channel | approximate |
| hero | ``render.samples`` points per pixel by the visible response, hero + rotations [Wilkie2014] | unbiased, noisy |
| rgb | the three linear-sRGB channels: every spectrum reduced to a triplet first | biased |
| factorized | XYZ (and spectral bands) of each spectral product precomputed on the 1 nm grid | exact (Fresnel: table error) |
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import TYPE_CHECKING

from ..grid import REFERENCE_GRID
from .quadrature import quadrature_samples, quadrature_sampling
from .sampling import (
    SpectralSampling,
    adaptive_nodes,
    adaptive_sampling,
    disperses,
    grid_for_step,
    grid_sampling,
    reference_sampling,
    rgb_sampling,
)
from .shading import DirectIllumination, Illumination
from .strategies import AdaptiveStrategy, FactorizedStrategy, HeroStrategy, SampledStrategy, Spectra, Strategy

if TYPE_CHECKING:
    from ..scene import Scene

__all__ = ["METHODS", "Method", "charted", "sampling_for", "spectra_for"]


@dataclass(frozen=True)
class Method:
    """One evaluation method.

    name, summary : its name and one line on what it does.
    spectral_image : whether it can yield a spectral image.
    samples : spectral samples per pixel it evaluates on a scene.
    auto_settings : the render settings ``auto`` may try it at; empty: never a candidate.
    strategy : how it samples, costs and sets up a render (methods.strategies).
    label_of : its name with the settings it runs at on a scene (None: the name alone).
    exact_on : why it is exact on a scene, or None where its error must be measured.
    tuned_by : the RenderSettings field that sets its accuracy (grid: step_nm; quadrature, hero:
        samples), or "" where none does.
    refines_dispersion : whether it follows a dispersive refraction's wavelengths on the 1 nm grid
        (adaptive): auto's only approximate candidate where a dielectric disperses, and no
        candidate elsewhere (there it is grid).
    charts : the render settings that each of the project's charts renders it at, by chart (``charted``).
    """

    name: str
    summary: str
    spectral_image: bool
    samples: Callable[[Scene], int]
    auto_settings: tuple[Mapping[str, float], ...]
    strategy: Strategy
    label_of: Callable[[Scene], str] | None = None
    exact_on: Callable[[Scene], str | None] = lambda scene: None
    tuned_by: str = ""
    refines_dispersion: bool = False
    charts: Mapping[str, tuple[Mapping[str, float], ...]] = field(default_factory=dict)

    def label(self, scene: Scene) -> str:
        """The method and its settings on ``scene``, e.g. "grid (step 10 nm)"."""
        return self.label_of(scene) if self.label_of is not None else self.name

    def cost(self, scene: Scene) -> float:
        """Estimated operations of its illumination pass (and set-up) on ``scene``."""
        return self.strategy.cost(scene, self.samples(scene))

    def spectra(self, scene: Scene, keep_spectral: bool = False) -> Spectra:
        """Its SpectralSampling of ``scene`` (keep_spectral: with spectral bands, where it has them) and the
        EmittedSpectra that recursion adds; factorized's is the 1 nm grid its products are integrated on."""
        return self.strategy.spectra(scene, keep_spectral and self.spectral_image)

    def refusal(self, scene: Scene) -> str:
        """Why it cannot render ``scene`` ("": it can)."""
        return self.strategy.refusal(scene)

    def prepare(self, scene: Scene, keep_spectral: bool, probe: bool = False) -> Illumination:
        """The set-up of one render of ``scene`` (keep_spectral: with its spectral image, where it has one; probe: one
        of auto's probe renders, to XYZ)."""
        if probe:
            return self.strategy.prepare_probe(scene)
        return self.strategy.prepare(scene, keep_spectral and self.spectral_image)

    def prepare_direct(self, scene: Scene, keep_spectral: bool = False) -> DirectIllumination:
        """The set-up of ``scene``'s direct light alone, mirrors, glass and emitters aside (a preview's colours)."""
        return self.strategy.prepare_direct(scene, keep_spectral and self.spectral_image)


def _adaptive_samples(scene: Scene) -> int:
    """Samples a pixel of adaptive evaluates: its coarse nodes, and where glass disperses the 1 nm paths of one split
    (every render.dispersion_step nm, and a third as many again for the bisections)."""
    if not disperses(scene):
        return grid_for_step(scene.render.step_nm).size
    return adaptive_nodes(scene).size + (4 * REFERENCE_GRID.size) // (3 * scene.render.dispersion_step_nm)


def _settings(key: str, *values: float) -> tuple[dict[str, float], ...]:
    return tuple({key: value} for value in values)


_METHOD_LIST = (
    Method(
        "reference",
        "per-pixel, per-λ Phong on the 1 nm grid, then CMF contraction",
        True,
        samples=lambda scene: REFERENCE_GRID.size,
        auto_settings=({},),
        strategy=SampledStrategy(reference_sampling),
        exact_on=lambda scene: "exact on the 1 nm grid",
        charts={"benchmark": ({},), "path convergence": ({},)},
    ),
    Method(
        "grid",
        "the same on a uniform render.step nm grid from 360 nm (lines kept as hats)",
        True,
        samples=lambda scene: grid_for_step(scene.render.step_nm).size,
        label_of=lambda scene: f"grid (step {scene.render.step_nm:g} nm)",
        auto_settings=tuple({"step_nm": step} for step in (40.0, 20.0, 10.0, 5.0, 2.0)),
        strategy=SampledStrategy(lambda scene, keep: grid_sampling(scene, grid_for_step(scene.render.step_nm), keep)),
        tuned_by="step_nm",
        charts={"benchmark": _settings("step_nm", 1.0, 2.0, 5.0, 10.0, 20.0, 40.0), "accuracy": _settings("step_nm", 5.0, 10.0, 20.0, 40.0),
                "accuracy, quick": _settings("step_nm", 5.0), "convergence": _settings("step_nm", 40.0, 20.0, 10.0, 5.0, 2.0),
                "scene report": _settings("step_nm", 10.0), "line spectra": _settings("step_nm", 5.0, 10.0, 20.0)},
    ),
    Method(
        "adaptive",
        "grid at render.step on the shared paths; a dispersive refraction's 1 nm paths traced every "
        "render.dispersion_step nm, bisected where their path changes, interpolated where it does not",
        True,
        samples=_adaptive_samples,
        label_of=lambda scene: f"adaptive (step {max(1, round(scene.render.step_nm))} nm, dispersion every "
                               f"{scene.render.dispersion_step_nm} nm)" if disperses(scene) else
                               f"adaptive (grid, step {scene.render.step_nm:g} nm)",
        auto_settings=tuple({"step_nm": step, "dispersion_step_nm": stride} for step in (10.0, 5.0, 2.0)
                            for stride in (32, 16, 8, 4)),
        strategy=AdaptiveStrategy(adaptive_sampling),
        tuned_by="dispersion_step_nm",
        refines_dispersion=True,
        charts={"benchmark": tuple({"dispersion_step_nm": stride, "step_nm": step}
                                   for step, stride in ((10.0, 32), (10.0, 16), (5.0, 32), (5.0, 16), (2.0, 8)))},
    ),
    Method(
        "quadrature",
        "per emitter render.samples nodes shared by X, Y, Z (Gauss for S·(x̄+ȳ+z̄), moments per channel), plus every line",
        False,
        samples=quadrature_samples,
        label_of=lambda scene: f"quadrature ({scene.render.samples} nodes per emitter)",
        auto_settings=tuple({"samples": count} for count in (2, 3, 4, 6, 8, 12, 16, 24, 32)),
        strategy=SampledStrategy(quadrature_sampling),
        tuned_by="samples",
        charts={"benchmark": _settings("samples", 2, 4, 8, 16, 24, 32), "accuracy": _settings("samples", 4, 8, 16, 32),
                "accuracy, quick": _settings("samples", 4), "convergence": _settings("samples", 2, 4, 8, 16, 24, 32),
                "scene report": _settings("samples", 16), "line spectra": _settings("samples", 8),
                "path convergence": _settings("samples", 16)},
    ),
    # hero is never a candidate of auto: its per-pixel error is random, and its maximum over
    # an image grows with the pixel count, so no bound measured on a probe holds.
    Method(
        "hero",
        "render.samples points per pixel by the visible response (hero and rotations), each blending two 1 nm samples",
        False,
        samples=lambda scene: 2 * scene.render.samples,
        label_of=lambda scene: f"hero ({scene.render.samples} samples)",
        auto_settings=(),
        strategy=HeroStrategy(lambda scene, keep: reference_sampling(scene, False)),
        tuned_by="samples",
        charts={"benchmark": _settings("samples", 1, 2, 4, 8, 16, 32), "accuracy": _settings("samples", 4, 16),
                "convergence": _settings("samples", 1, 2, 4, 8, 16, 32), "scene report": _settings("samples", 16),
                "path convergence": _settings("samples", 4)},
    ),
    Method(
        "rgb",
        "every spectrum reduced to linear sRGB first, triplets multiplied",
        False,
        samples=lambda scene: 3,
        auto_settings=({},),
        strategy=SampledStrategy(rgb_sampling),
        charts={"benchmark": ({},), "accuracy": ({},), "accuracy, quick": ({},), "scene report": ({},),
                "path convergence": ({},)},
    ),
    Method(
        "factorized",
        "XYZ and bands of each spectral product precomputed, combined per pixel with scalar weights",
        True,
        samples=lambda scene: REFERENCE_GRID.size,
        auto_settings=({},),
        strategy=FactorizedStrategy(),
        exact_on=FactorizedStrategy.exactness,
        charts={"benchmark": ({},)},
    ),
)
METHODS: Mapping[str, Method] = MappingProxyType({method.name: method for method in _METHOD_LIST})


def sampling_for(scene: Scene, method: str, keep_spectral: bool = True) -> SpectralSampling:
    """The SpectralSampling of ``method`` on ``scene`` (hero: the reference grid's, without bands)."""
    return spectra_for(scene, method, keep_spectral)[0]


def spectra_for(scene: Scene, method: str, keep_spectral: bool = True) -> Spectra:
    """sampling_for with the EmittedSpectra that recursion adds, sampled alike."""
    return METHODS[method].spectra(scene, keep_spectral)


def charted(chart: str) -> list[tuple[str, dict[str, float]]]:
    """(method, render settings) of every rendering of ``chart``, in the registry's order: "benchmark" (speed against
    accuracy, ``spectral-phong bench``), "accuracy" and "accuracy, quick" (the ColorChecker colour-accuracy report),
    "convergence" (its error as the samples rise), "line spectra" (the report's table of lamps with emission lines),
    "scene report" (``spectral-phong report SCENE``'s default), "path convergence" (path mode's error against time,
    ``spectral-phong bench``)."""
    return [(name, dict(settings)) for name, method in METHODS.items() for settings in method.charts.get(chart, ())]
