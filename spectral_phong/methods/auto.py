"""``auto``: the cheapest method whose error bound for a scene is under ``render.tolerance``, and why."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace
from typing import TYPE_CHECKING

import numpy as np

from .._types import FloatArray
from ..colorimetry import delta_e_2000
from ..fresnel import fresnel_reflectance, schlick_reflectance
from ..geometry import trace
from .registry import METHODS, spectra_for
from .sampling import EmittedSpectra, SpectralSampling, disperses

if TYPE_CHECKING:
    from ..scene import Scene

__all__ = ["choose_method", "dispersion_rows"]

_PROBE_SIZE = 24  # pixels per side of the scene probe that auto measures errors on


_PROBE_COSINES = (1.0, 0.5, 0.05)  # angles of incidence at which auto checks Fresnel terms


_DISPERSION_ROWS = 4  # full-resolution image rows through dispersive glass that auto measures adaptive on


def _with_render(scene: Scene, **changes: float) -> Scene:
    return replace(scene, render=replace(scene.render, **changes))


def _probe_scene(scene: Scene) -> Scene:
    return _with_render(scene, width=_PROBE_SIZE, height=_PROBE_SIZE, samples_per_pixel=1)


def _single_ray(scene: Scene) -> Scene:
    return _with_render(scene, samples_per_pixel=1)


def dispersion_rows(scene: Scene, count: int = _DISPERSION_ROWS) -> tuple[int, ...]:
    """Up to ``count`` image rows, spread evenly over those (of every 64th of the height) where a camera ray meets
    a dispersive dielectric first: where a dispersive refraction's fringes are, at the image's own resolution."""
    settings = scene.render
    glass = [m for m, material in enumerate(scene.materials) if material.dispersive]
    hit = [row for row in range(0, settings.height, max(1, settings.height // 64))
           if np.isin(trace(scene.camera, scene.objects, scene.lights, settings.width, settings.height, (row, row + 1),
                            scene.triangle_soup, uv_repeat=scene.uv_repeat).material_id, glass).any()]
    if not hit:
        return ()
    return tuple(int(hit[i]) for i in np.unique(np.linspace(0, len(hit) - 1, count).round().astype(int)))


def _term_xyz(scene: Scene, spectra: tuple[SpectralSampling, EmittedSpectra]) -> FloatArray:
    """XYZ of each pure term at full weight: ambient, per light the diffuse and the specular lobe at a few θ,
    each emission and the background."""
    sampling, emitted = spectra
    terms = []
    for m, material in enumerate(scene.materials):
        terms.append(material.k_a * (sampling.ambient_spd * sampling.diffuse[m]) @ sampling.cmf_weights)
        for p in range(sampling.light_spd.shape[0]):
            light = sampling.light_spd[p]
            terms.append(material.k_d * (light * sampling.diffuse[m]) @ sampling.cmf_weights)
            if material.specular == "constant":  # the same lobe at every angle
                terms.append(material.k_s * light @ sampling.cmf_weights)
                continue
            for cosine in _PROBE_COSINES:
                if material.specular == "schlick":
                    fresnel = schlick_reflectance(cosine, sampling.ior_n[m], sampling.ior_k[m])
                else:
                    fresnel = fresnel_reflectance(cosine, sampling.ior_n[m], sampling.ior_k[m])
                terms.append(material.k_s * (light * fresnel) @ sampling.cmf_weights)
        if material.emits:
            terms.append(emitted.emission[m] @ sampling.cmf_weights)
    if scene.background.intensity > 0.0:
        terms.append(emitted.background @ sampling.cmf_weights)
    return np.array(terms).reshape(-1, 3)


def choose_method(scene: Scene, spectral: bool, probe: Callable[[Scene, str, tuple[int, ...]], FloatArray]
                  ) -> tuple[Scene, str, str]:
    """``auto``: the cheapest method whose error bound for ``scene`` is under ``render.tolerance``.

    Exact methods (``Method.exact_on``) have bound 0; every other bound is measured: the
    largest ΔE2000 against reference over each pure term (ambient, each light's diffuse,
    its lobe at three angles, each emission) at full weight, and where those pass, over a
    24×24 render of the scene (``probe(scene, method, ())`` renders one to XYZ). Where a
    dielectric disperses, adaptive is the only approximate candidate, and where it passes the
    probe it is measured on ``dispersion_rows`` of the image too (``probe(scene, method, rows)``). Methods without
    a spectral image are skipped when one is asked for.

    Returns the scene with the chosen method's settings, the method, and why.
    """
    tolerance = scene.render.tolerance
    needs_spectral = spectral and scene.render.spectral_step_nm > 0
    if scene.render.indirect == "path":
        return _choose_for_paths(scene, needs_spectral)
    # Where costs tie (rgb and quadrature at 3 samples, quadrature at 12 and a 40 nm grid), the
    # later registry entry is tried first: the sort is stable over the reversed registry.
    # Factorized's products describe a path only where its weights are scalars (scalar_path_weights). A
    # dispersive refraction images fringes as fine as a pixel at every resolution, which the 24×24 probe
    # misses (a grid that passes on it can fail at full size), so there the candidates are the exact methods
    # and adaptive, which is measured on full rows through the fringes as well.
    dispersive = disperses(scene)
    options = [
        (method, _with_render(scene, **settings))
        for method in reversed(METHODS.values())
        if (method.spectral_image or not needs_spectral) and not method.refusal(scene)
        and ((method.refines_dispersion or method.exact_on(scene) is not None) if dispersive else not method.refines_dispersion)
        for settings in method.auto_settings
    ]
    options.sort(key=lambda option: option[0].cost(option[1]))
    reference = METHODS["reference"]
    reference_cost = reference.cost(scene)
    white = scene.white_xyz()
    rejected: list[str] = []
    reference_terms: FloatArray | None = None
    reference_probe: FloatArray | None = None
    rows: tuple[int, ...] = ()
    measured_rows: FloatArray | None = None
    for method, candidate in options:
        label = method.label(candidate)
        cost = method.cost(candidate) / reference_cost
        exact = method.exact_on(candidate)
        if exact is not None:
            reason = _auto_reason(label, exact, cost, rejected)
            if dispersive:
                glass = ", ".join(f"'{m.name}'" for m in scene.materials if m.dispersive)
                reason += f"; of the approximate methods only adaptive is a candidate: the dispersive dielectric {glass} " \
                          f"images fringes finer than the probe"
            return candidate, method.name, reason
        if reference_terms is None:
            reference_terms = _term_xyz(scene, spectra_for(scene, reference.name, False))
        # Each pure term on the method's own samples first (factorized's are the 1 nm grid's: its only error is its
        # Fresnel table's, which the probe render checks): a few XYZ, where a probe is a render.
        terms = float(np.max(delta_e_2000(_term_xyz(candidate, method.spectra(candidate)), reference_terms, white)))
        if terms > tolerance:
            rejected.append(f"{label} ΔE2000 {terms:.3g} on its pure terms")
            continue
        if reference_probe is None:
            reference_probe = probe(_probe_scene(scene), reference.name, ())
        errors = [terms, float(np.max(delta_e_2000(probe(_probe_scene(candidate), method.name, ()), reference_probe, white)))]
        where = "on this scene"
        if method.refines_dispersion and dispersive and max(errors) <= tolerance:  # the rows only where it can still pass
            if measured_rows is None:
                rows = dispersion_rows(scene)
                measured_rows = probe(_single_ray(scene), reference.name, rows) if rows else np.empty((0, 0, 3))
            if rows:
                errors.append(float(np.max(delta_e_2000(probe(_single_ray(candidate), method.name, rows), measured_rows, white))))
                where += f" (and on {len(rows)} full rows through its dispersive glass)"
        error = max(errors)
        if error <= tolerance:
            return candidate, method.name, _auto_reason(label, f"measured ΔE2000 ≤ {error:.3g} {where}", cost, rejected)
        rejected.append(f"{label} ΔE2000 {error:.3g}")
    raise AssertionError("reference is always a candidate")  # pragma: no cover


def _path_term_xyz(scene: Scene, spectra: tuple[SpectralSampling, EmittedSpectra]) -> FloatArray:
    """XYZ of what paths carry, per source (each light, the ambient environment, each emission, the background)
    reflected by each material's O_dλ once and by each ordered pair twice: the spectral products of up to two bounces
    that a method's samples must integrate."""
    sampling, emitted = spectra
    sources = [*sampling.light_spd, sampling.ambient_spd, emitted.background,
               *(emitted.emission[m] for m, material in enumerate(scene.materials) if material.emits)]
    reflectances = [sampling.diffuse[m] for m, material in enumerate(scene.materials) if material.k_d > 0.0]
    terms = list(sources)
    terms += [source * first for source in sources for first in reflectances]
    terms += [source * first * second for source in sources for first in reflectances for second in reflectances]
    return np.array(terms).reshape(-1, sampling.wavelengths.size) @ sampling.cmf_weights


def _choose_for_paths(scene: Scene, needs_spectral: bool) -> tuple[Scene, str, str]:
    """auto in path mode: the cheapest method whose error on the path terms (``_path_term_xyz``) is within the
    tolerance. No probe render: the paths' noise would hide the spectral error, which is what the choice is about;
    the noise is stated apart (RenderResult.standard_error). Hero is no candidate: it adds colour noise."""
    options = [(method, _with_render(scene, **settings)) for method in reversed(METHODS.values())
               if (method.spectral_image or not needs_spectral) and not method.refusal(scene) and method.name != "hero"
               for settings in method.auto_settings]
    options.sort(key=lambda option: option[0].cost(option[1]))
    reference = METHODS["reference"]
    reference_terms = _path_term_xyz(scene, spectra_for(scene, reference.name, False))
    white, rejected, tried = scene.white_xyz(), [], set()
    for method, candidate in options:
        label, cost = method.label(candidate), method.cost(candidate) / reference.cost(scene)
        if label in tried:  # settings that only matter elsewhere (adaptive's dispersion step): the same samples
            continue
        tried.add(label)
        exact = method.exact_on(candidate)
        if exact is not None:
            return candidate, method.name, _auto_reason(label, exact, cost, rejected)
        error = float(np.max(delta_e_2000(_path_term_xyz(candidate, method.spectra(candidate)), reference_terms, white)))
        if error <= scene.render.tolerance:
            return candidate, method.name, _auto_reason(
                label, f"measured ΔE2000 ≤ {error:.3g} on the light its paths carry (each source through up to two "
                       f"reflectances)", cost, rejected)
        rejected.append(f"{label} ΔE2000 {error:.3g}")
    raise AssertionError("reference is always a candidate")  # pragma: no cover


def _auto_reason(label: str, why: str, cost: float, rejected: list[str]) -> str:
    reason = f"auto: {label}, {why}; est. cost {cost:.3g}× reference"
    if rejected:
        reason += f"; cheaper but over tolerance: {', '.join(rejected)}"
    return reason
