"""Colour-accuracy reports of the user's own scenes and lamps (``spectral-phong report SCENE --lamp …``).

For a scene, under each lamp asked for (or its own lights): the reference render and
each approximate method's, with a ΔE2000 map of the image (CIELAB of the scene white),
a histogram over the covered pixels and a table (mean, p95, max, the worst pixel's
material). For a lamp alone: the ColorChecker section of ``spectral-phong report`` and
the lamp's quality figures from colour-science — CIE 13.3 colour rendering index,
ANSI/IES TM-30-18 fidelity and gamut with its colour vector graphic, CCT and D_uv.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from unittest import mock

import colour
import numpy as np
from tqdm import tqdm

from ._types import FloatArray
from .bench import setting_label
from .colorimetry import delta_e_2000, xyz_to_srgb
from .geometry import MISS, trace
from .grid import REFERENCE_GRID
from .methods import METHODS, charted
from .output import atomic_path
from .pipeline import RenderResult, render
from .report import (
    ACCURACY_METHODS,
    html_page,
    lamp_accuracy,
    lamp_accuracy_table,
    lamp_spectrum_name,
    patches_picture,
    png_bytes,
    provenance,
)
from .scene import RenderSettings, Scene, path_refusal, with_lamp
from .schema import RuleError, SceneError
from .spectra import Spectrum, SpectrumError, spectrum

__all__ = ["DEFAULT_METHODS", "MAP_RANGE", "LampQuality", "MethodError", "delta_e_map", "lamp_quality", "method_errors",
           "parse_lamps", "parse_methods", "run_scene_report"]

# The methods a scene report compares with reference unless told, as ``--methods`` writes them ("grid:10").
DEFAULT_METHODS = ",".join(name + "".join(f":{value:g}" for value in settings.values()) for name, settings in charted("scene report"))
# The ΔE maps' fixed, logarithmic colour scale: 0.01 (invisible) to 10 (another colour); 1 is about
# a just-noticeable difference. Fixed so that maps of methods, lamps and scenes compare.
MAP_RANGE = (0.01, 10.0)
_MAP_COLOURS = "magma"  # perceptually ordered, and readable in greyscale


def parse_methods(text: str) -> list[tuple[str, dict[str, float]]]:
    """``"rgb,grid:10,quadrature:16,hero:16"`` → [(method, render settings)]: N sets the method's
    ``tuned_by`` setting (the grid step in nm, quadrature nodes per emitter, hero wavelengths per pixel)."""
    methods = []
    approximate = [name for name in METHODS if name != "reference"]
    for token in (t.strip() for t in text.split(",")):
        name, sep, number = token.partition(":")
        if name not in approximate:
            tuned = ", ".join(n for n in approximate if METHODS[n].tuned_by)
            raise SceneError("--methods", token or "(empty)", f"expected one of {', '.join(approximate)}, with :N for {tuned}")
        key = METHODS[name].tuned_by
        if not sep:
            methods.append((name, {}))
            continue
        if not key:
            raise SceneError("--methods", token, f"{name} takes no :N setting")
        try:
            value = float(number) if key == "step_nm" else int(number)
        except ValueError:
            raise SceneError("--methods", token, f"expected {name}:N with N {'in nm' if key == 'step_nm' else 'an integer'}") from None
        try:
            RenderSettings(**{key: value})  # the bounds of its rule
        except RuleError as error:
            raise SceneError("--methods", token, error.message) from None
        methods.append((name, {key: value}))
    return methods


def parse_lamps(specs: Sequence[str]) -> list[Spectrum]:
    """Each ``--lamp`` spectrum name (``illuminant:FL11``, ``blackbody:2700``, ``csv:my_led.csv``) read now,
    so that a bad one fails before any work."""
    lamps = []
    for spec in specs:
        try:
            lamp = spectrum(spec)
        except SpectrumError as error:
            raise SceneError(f"--lamp {spec}", "", str(error)) from None
        if not lamp.integral() > 0.0:
            raise SceneError(f"--lamp {spec}", "", "the lamp emits nothing (its spectrum integrates to 0)")
        lamps.append(lamp)
    return lamps


@dataclass(frozen=True)
class MethodError:
    """One method's render against the reference: its ΔE2000 map (H, W), NaN where no surface is seen."""

    label: str
    delta_e: FloatArray
    srgb: FloatArray
    seconds: float
    worst_material: str
    worst_pixel: tuple[int, int]

    @property
    def covered(self) -> FloatArray:
        return self.delta_e[np.isfinite(self.delta_e)]


def delta_e_map(xyz: FloatArray, reference: FloatArray, covered: np.ndarray, white_xyz: FloatArray) -> FloatArray:
    """(H, W) ΔE2000 of ``xyz`` against ``reference`` in CIELAB of ``white_xyz`` where ``covered``, else NaN."""
    out = np.full(covered.shape, np.nan)
    out[covered] = delta_e_2000(xyz[covered], reference[covered], white_xyz)
    return out


def method_errors(scene: Scene, methods: list[tuple[str, dict[str, float]]], progress: Callable[[], None] = lambda: None
                  ) -> tuple[RenderResult, list[MethodError]]:
    """The reference render, and each method's MethodError against it (progress: after each render)."""
    settings = scene.render
    reference = render(scene, "reference", spectral=False)
    progress()
    # What each pixel's centre sees, for the covered mask and the worst pixel's material.
    seen = trace(scene.camera, scene.objects, scene.lights, settings.width, settings.height).material_id
    seen = seen.reshape(settings.height, settings.width)
    covered = seen != MISS
    white = scene.white_xyz()
    errors = []
    for method, changes in methods:
        result = render(replace(scene, render=replace(settings, **changes)), method, spectral=False)
        progress()
        delta_e = delta_e_map(result.xyz, reference.xyz, covered, white)
        y, x = np.unravel_index(np.nanargmax(delta_e), delta_e.shape) if covered.any() else (0, 0)
        worst = scene.materials[seen[y, x]].name if covered.any() else "—"
        errors.append(MethodError(setting_label(method, changes), delta_e, result.srgb, sum(result.seconds.values()), worst,
                                  (int(x), int(y))))
    return reference, errors


def _map_figure(title: str, reference_srgb: FloatArray, other_srgb: FloatArray, delta_e: FloatArray,
                names: tuple[str, str]) -> bytes:
    """Reference | method above, the ΔE2000 map with its colour bar | its histogram over the covered pixels below."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import LogNorm

    low, high = MAP_RANGE
    height, width = delta_e.shape
    panel = 5.0 * min(1.0, width / height)  # inches of an image panel's width; tall images narrower
    figure, axes = plt.subplots(2, 2, figsize=(2 * panel + 1.2, 2 * panel * height / width + 1.6), dpi=100,
                                layout="constrained")
    for axis, image, name in zip(axes[0], (reference_srgb, other_srgb), names):
        axis.imshow(image, interpolation="nearest")
        axis.set_title(name, fontsize=9)
        axis.set_axis_off()
    palette = plt.get_cmap(_MAP_COLOURS).with_extremes(bad="#bbbbbb")
    shown = np.ma.masked_invalid(np.clip(delta_e, low, high))
    picture = axes[1, 0].imshow(shown, cmap=palette, norm=LogNorm(low, high), interpolation="nearest")
    axes[1, 0].set_title("ΔE2000 (grey: no surface)", fontsize=9)
    axes[1, 0].set_axis_off()
    figure.colorbar(picture, ax=axes[1, 0], extend="both", label="ΔE2000", shrink=0.9)
    covered = delta_e[np.isfinite(delta_e)]
    axes[1, 1].hist(np.clip(covered, low, high), bins=np.geomspace(low, high, 41), color="#5a3d8a")
    axes[1, 1].set_xscale("log")
    axes[1, 1].set_xlabel("ΔE2000 (clipped to the map's scale)", fontsize=9)
    axes[1, 1].set_ylabel("pixels", fontsize=9)
    axes[1, 1].axvline(1.0, color="grey", lw=0.8, ls=":")
    figure.suptitle(title, fontsize=10)
    data = png_bytes(figure)
    plt.close(figure)
    return data


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9._-]+", "-", text).strip("-")


def _table(errors: list[MethodError]) -> list[str]:
    lines = ["| method | mean | p95 | max | worst pixel (x, y) | its material | render s |",
             "| --- | ---: | ---: | ---: | --- | --- | ---: |"]
    for error in errors:
        values = error.covered
        mean, p95, top = (values.mean(), np.percentile(values, 95), values.max()) if values.size else (0.0, 0.0, 0.0)
        lines.append(f"| {error.label} | {mean:.3g} | {p95:.3g} | {top:.3g} | {error.worst_pixel} | {error.worst_material} "
                     f"| {error.seconds:.3g} |")
    return lines


def _scene_section(name: str, scene: Scene, lamp: str, methods: list[tuple[str, dict[str, float]]],
                   progress: Callable[[], None]) -> tuple[list[str], dict[str, bytes]]:
    reference, errors = method_errors(scene, methods, progress)
    settings = scene.render
    stem = _slug(f"{name}_{lamp}")
    images = {f"{stem}_{_slug(e.label)}.png": _map_figure(f"{name} under {lamp}: {e.label} against reference", reference.srgb,
                                                          e.srgb, e.delta_e, ("reference", e.label)) for e in errors}
    lines = [f"## {name} under {lamp}", "", f"{settings.width}×{settings.height}, {settings.samples_per_pixel} sample(s) "
             f"per pixel; ΔE2000 in CIELAB of the scene white over the {int(np.isfinite(errors[0].delta_e).sum()) if errors else 0} "
             "pixels whose centre sees a surface; the map's scale is fixed, "
             f"{MAP_RANGE[0]:g}–{MAP_RANGE[1]:g}, logarithmic.", ""]
    lines += [f"![{image}]({image})" for image in images] + [""]
    if settings.adapt:
        white = scene.white_xyz()
        d65 = colour.xy_to_XYZ(colour.CCS_ILLUMINANTS[settings.observer]["D65"])
        adapted = colour.chromatic_adaptation(reference.xyz, white, d65, method="Von Kries", transform="Bradford")
        covered = np.isfinite(errors[0].delta_e) if errors else np.ones(adapted.shape[:2], bool)
        shift = delta_e_map(adapted, reference.xyz, covered, d65)
        image = f"{stem}_adaptation.png"
        images[image] = _map_figure(f"{name} under {lamp}: adapted to D65 (Bradford) against unadapted",
                                    xyz_to_srgb(reference.xyz, clip=True), reference.srgb, shift, ("unadapted", "adapted to D65"))
        values = shift[covered]
        lines += [f"![{image}]({image})", "", "render.adapt is set: what the Bradford adaptation from the scene white to D65 "
                  f"changes, ΔE2000 in CIELAB of D65: mean {values.mean():.3g}, max {values.max():.3g}.", ""]
    more_lines, more_images = _ambient_against_paths(name, scene, lamp, reference, stem)
    return lines + _table(errors) + [""] + more_lines, images | more_images


_REPORT_PATHS = 16  # paths per pixel of the report's global-illumination render, at the least


def _ambient_against_paths(name: str, scene: Scene, lamp: str, reference: RenderResult, stem: str
                           ) -> tuple[list[str], dict[str, bytes]]:
    """The local model (``reference``: render.indirect "ambient", the ambient term for the light between surfaces,
    emitters only seen) against global illumination (path-traced, reference's samples on every path): the ΔE2000
    map, and the path render's own noise beside it."""
    title = [f"### {name} under {lamp}: ambient against global illumination", ""]
    settings = scene.render
    if settings.indirect == "path":
        return title + ["The scene is path-traced already (render.indirect = \"path\").", ""], {}
    traced_settings = replace(settings, indirect="path", samples_per_pixel=max(settings.samples_per_pixel, _REPORT_PATHS))
    traced_scene = replace(scene, render=traced_settings)
    refusal = path_refusal(traced_scene)
    if refusal is not None:
        return title + [f"Not path-traced: {refusal[0]}: {refusal[1]}.", ""], {}
    local = reference if settings.indirect == "ambient" else render(
        replace(scene, render=replace(settings, indirect="ambient")), "reference", spectral=False)
    traced = render(traced_scene, "reference", spectral=False)
    covered = np.ones(local.xyz.shape[:2], bool)
    white = scene.white_xyz()
    delta_e = delta_e_map(local.xyz, traced.xyz, covered, white)
    noise = delta_e_map(traced.xyz, traced.xyz + traced.standard_error, covered, white)
    image = f"{stem}_ambient_against_paths.png"
    figure = _map_figure(f"{name} under {lamp}: ambient (local model) against global illumination", local.srgb,
                         traced.srgb, delta_e, ("ambient", "path-traced"))
    return title + [f"![{image}]({image})", "",
                    f"Reference on both; the path-traced render at {traced_settings.samples_per_pixel} paths per pixel. "
                    f"ΔE2000 of the local model against it: mean {delta_e.mean():.3g}, 95th percentile "
                    f"{np.percentile(delta_e, 95):.3g}, max {delta_e.max():.3g}; the path render's noise, one standard "
                    f"error as ΔE2000: median {np.median(noise):.3g}, mean {noise.mean():.3g}.", ""], {image: figure}


@dataclass(frozen=True)
class LampQuality:
    """colour-science's figures of a lamp: CIE 13.3 R_a and R_1–R_14, ANSI/IES TM-30-18 R_f and R_g
    (with its full specification, for the colour vector graphic), and CCT (K) and D_uv (Ohno 2013)."""

    ra: float
    special: dict[int, float]
    rf: float
    rg: float
    cct: float
    duv: float
    tm30: object


def lamp_quality(lamp: Spectrum) -> LampQuality:
    """The lamp's colour-rendering figures, from its spectrum on the reference grid."""
    sd = colour.SpectralDistribution(lamp.on_grid(REFERENCE_GRID), REFERENCE_GRID.wavelengths, name=lamp.name)
    cri = colour.colour_rendering_index(sd, additional_data=True)
    tm30 = colour.colour_fidelity_index(sd, additional_data=True, method="ANSI/IES TM-30-18")
    uv = colour.UCS_to_uv(colour.XYZ_to_UCS(colour.sd_to_XYZ(sd)))
    cct, duv = colour.uv_to_CCT(uv, method="Ohno 2013")
    return LampQuality(float(cri.Q_a), {index: float(q.Q_a) for index, q in cri.Q_as.items()}, float(tm30.R_f),
                       float(tm30.R_g), float(cct), float(duv), tm30)


def _read_with_pillow(path: str, *args: object, **kwargs: object) -> FloatArray:
    from PIL import Image

    with Image.open(path) as image:
        return np.asarray(image.convert("RGB"), dtype=np.float32) / 255.0


def _vector_graphic(quality: LampQuality, lamp: str) -> bytes:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from colour.plotting.tm3018 import components

    figure, axis = plt.subplots(figsize=(4.5, 4.5), dpi=100)
    # colour-science reads the graphic's background JPEG through OpenImageIO only; Pillow (already
    # matplotlib's) reads it as well, so that OpenImageIO is not a dependency for one picture.
    with mock.patch.object(components, "read_image", _read_with_pillow):
        components.plot_colour_vector_graphic(quality.tm30, axes=axis, show=False)
    axis.set_title(f"TM-30 colour vector graphic: {lamp}", fontsize=9)
    figure.tight_layout()
    data = png_bytes(figure)
    plt.close(figure)
    return data


def _lamp_section(spec: str, lamp: Spectrum, progress: Callable[[], None]) -> tuple[list[str], dict[str, bytes]]:
    name = lamp_spectrum_name(spec)
    quality = lamp_quality(lamp)
    stem = _slug(spec)
    images = {f"patches_{stem}.png": patches_picture(name), f"tm30_{stem}.png": _vector_graphic(quality, spec)}
    accuracy = lamp_accuracy(name, done=progress)
    lines = [f"## Lamp {spec}", "", *(f"![{image}]({image})" for image in images), "",
             "| CIE 13.3 R_a | TM-30 R_f | TM-30 R_g | CCT (K) | D_uv |", "| ---: | ---: | ---: | ---: | ---: |",
             f"| {quality.ra:.1f} | {quality.rf:.1f} | {quality.rg:.1f} | {quality.cct:.0f} | {quality.duv:.4f} |", "",
             "| " + " | ".join(f"R_{i}" for i in quality.special) + " |", "| " + " | ".join("---:" for _ in quality.special) + " |",
             "| " + " | ".join(f"{v:.1f}" for v in quality.special.values()) + " |", "",
             "ColorChecker N Ohta as a Lambertian plane lit head-on by the lamp (as in colour_accuracy.md):", "",
             *lamp_accuracy_table(accuracy), ""]
    return lines, images


def run_scene_report(outdir: Path, scene: Scene | None, scene_name: str, lamp_specs: Sequence[str],
                     methods: list[tuple[str, dict[str, float]]], progress: bool = True) -> list[Path]:
    """Write report.md, report.html and the PNGs of the scene (under each lamp) or of the lamps alone
    into ``outdir``; every file appears whole (renamed into place) and report.html last."""
    lamps = parse_lamps(lamp_specs)
    sections: list[tuple[list[str], dict[str, bytes]]] = []
    steps = (1 + len(methods)) * max(1, len(lamps)) if scene is not None else len(ACCURACY_METHODS) * len(lamps)
    with tqdm(total=steps, desc="report", disable=not progress, leave=False) as bar:
        if scene is not None:
            variants = [(spec, with_lamp(scene, lamp)) for spec, lamp in zip(lamp_specs, lamps)] or [("its own lights", scene)]
            for lamp_name, variant in variants:
                sections.append(_scene_section(scene_name, variant, lamp_name, methods, bar.update))
        else:
            sections += [_lamp_section(spec, lamp, bar.update) for spec, lamp in zip(lamp_specs, lamps)]
    subject = scene_name if scene is not None else ", ".join(lamp_specs)
    lines = [f"# Colour accuracy: {subject}", "", *provenance(), "",
             "Generated by `spectral-phong report`" + (f" for the scene {scene_name}" if scene is not None else "")
             + (f" under {', '.join(lamp_specs)}" if lamp_specs else "") + ".", ""]
    images: dict[str, bytes] = {}
    for section_lines, section_images in sections:
        lines += section_lines
        images |= section_images
    written = []
    for name, data in images.items():
        with atomic_path(outdir / name) as temporary:
            temporary.write_bytes(data)
        written.append(outdir / name)
    for name, text in (("report.md", "\n".join(lines) + "\n"), ("report.html", html_page({"report": lines}, images))):
        with atomic_path(outdir / name) as temporary:
            temporary.write_text(text, encoding="utf-8")
        written.append(outdir / name)
    return written
