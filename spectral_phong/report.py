"""Colour-accuracy and stability reports (``spectral-phong report``).

benchmark.md: the speed–accuracy table and Pareto chart of ``spectral-phong bench``.
colour_accuracy.md: the 24 ColorChecker patches as a Lambertian plane lit head-on
under eight lamps, ΔE2000 of every approximate method against the reference, with
and without chromatic adaptation to D65; a picture of reference and RGB-rendered
patches side by side. stability.md: each failure regime, what we measured and the
safeguard the renderer applies. report.html: both, with the charts, self-contained.
Everything is computed when the command runs (seeded), never typed in.
"""

from __future__ import annotations

import base64
import hashlib
import io
from dataclasses import replace
from pathlib import Path
from typing import Any

import colour
import numpy as np
from tqdm import tqdm

from ._provenance import commit, versions
from .bench import run_benchmark, setting_label
from .colorimetry import delta_e_2000, xyz_to_srgb
from .fresnel import METALS
from .grid import REFERENCE_GRID
from .methods import METHODS, charted
from .pipeline import render
from .scene import Scene, builtin_scene_path
from .spectra import data_files

__all__ = ["ACCURACY_LAMPS", "ACCURACY_METHODS", "html_page", "lamp_accuracy", "lamp_accuracy_table", "lamp_spectrum_name",
           "patch_xyz", "patches_picture", "png_bytes", "provenance", "run_report"]

ACCURACY_LAMPS = ("D65", "A", "FL2", "FL7", "FL11", "LED-B1", "LED-RGB1", "HP1")
ACCURACY_METHODS: list[tuple[str, dict[str, float]]] = charted("accuracy")
CONVERGENCE_LAMPS = ("D65", "A", "FL2", "FL11", "LED-B1")
# Each approximate method at rising sample counts: grid steps, quadrature nodes per emitter, hero wavelengths per pixel.
CONVERGENCE: list[tuple[str, dict[str, float]]] = charted("convergence")
ADAPTATIONS = ("Bradford", "CAT02", "CAT16", "Von Kries")
PATCHES = tuple(colour.SDS_COLOURCHECKERS["ColorChecker N Ohta"])
_PLANE_PIXELS = 8  # a hero estimate per pixel: ΔE is averaged over the 64 pixels of a patch


def lamp_spectrum_name(lamp: str) -> str:
    """A lamp's spectrum name: a library illuminant's key ("FL11"), or any spectrum name as it is."""
    return lamp if ":" in lamp else f"illuminant:{lamp}"


def _patch_scene(lamp: str, patch: str, size: int, seed: int) -> Scene:
    return Scene.from_dict(
        {
            "render": {"width": size, "height": size, "spectral_step": 0, "seed": seed},
            "camera": {"type": "orthographic", "position": [0, 0, 5], "height": 1.0},
            "lights": [{"type": "directional", "direction": [0, 0, 1], "spectrum": lamp_spectrum_name(lamp)}],
            "materials": [{"name": "patch", "diffuse": f"colorchecker:{patch}", "k_a": 0.0, "k_d": 1.0, "k_s": 0.0}],
            "objects": [{"type": "plane", "point": [0, 0, 0], "normal": [0, 0, 1], "material": "patch"}],
        },
        source=f"{patch} under {lamp}",
    )


def patch_xyz(
    lamp: str, method: str, changes: dict[str, float] | None = None, seed: int = 0, patches: tuple[str, ...] = PATCHES
) -> np.ndarray:
    """(24, pixels, 3) XYZ of every patch, a Lambertian plane facing the lamp (white = the lamp)."""
    size = _PLANE_PIXELS if method == "hero" else 1
    out = []
    for index, patch in enumerate(patches):
        scene = _patch_scene(lamp, patch, size, seed + index)
        scene = replace(scene, render=replace(scene.render, **(changes or {})))
        out.append(render(scene, method, spectral=False).xyz.reshape(-1, 3))
    return np.array(out)


def _white(lamp: str) -> np.ndarray:
    return _patch_scene(lamp, "white", 1, 0).white_xyz()


def _adapt(xyz: np.ndarray, white: np.ndarray, transform: str) -> np.ndarray:
    d65 = colour.xy_to_XYZ(colour.CCS_ILLUMINANTS["CIE 1931 2 Degree Standard Observer"]["D65"])
    return colour.chromatic_adaptation(xyz, white, d65, method="Von Kries", transform=transform)


def _accuracy(quick: bool, progress: bool) -> dict[str, dict[str, np.ndarray]]:
    """lamp → {method label → (24,) mean ΔE2000 per patch}, plus "adapted <CAT>" entries for rgb."""
    lamps = ACCURACY_LAMPS[:3] if quick else ACCURACY_LAMPS
    methods = charted("accuracy, quick") if quick else ACCURACY_METHODS
    adaptations = ADAPTATIONS[:1] if quick else ADAPTATIONS
    with tqdm(total=len(lamps) * len(methods), desc="colour accuracy", disable=not progress, leave=False) as bar:
        return {lamp: lamp_accuracy(lamp, methods, adaptations, bar.update) for lamp in lamps}


def lamp_accuracy(lamp: str, methods: list[tuple[str, dict[str, float]]] = ACCURACY_METHODS,
                  adaptations: tuple[str, ...] = ADAPTATIONS, done: Any = lambda: None) -> dict[str, np.ndarray]:
    """{method label → (24,) mean ΔE2000 per patch} under ``lamp`` (an illuminant key or a spectrum name),
    plus "rgb, adapted (<CAT>)" entries; ``done`` is called after each method."""
    reference, white = patch_xyz(lamp, "reference"), _white(lamp)
    results: dict[str, np.ndarray] = {}
    for method, changes in methods:
        xyz = patch_xyz(lamp, method, changes)
        results[setting_label(method, changes)] = delta_e_2000(xyz, np.broadcast_to(reference, xyz.shape), white).mean(axis=1)
        if method == "rgb":
            d65 = _white("D65")
            for transform in adaptations:
                adapted = delta_e_2000(_adapt(xyz, white, transform), np.broadcast_to(_adapt(reference, white, transform), xyz.shape), d65)
                results[f"rgb, adapted ({transform})"] = adapted.mean(axis=1)
        done()
    return results


def _convergence(quick: bool, progress: bool) -> dict[str, dict[str, list[tuple[int, float, float]]]]:
    """lamp → method → [(samples, mean, max ΔE2000 over the patches)] at each of CONVERGENCE's settings."""
    lamps = CONVERGENCE_LAMPS[:2] if quick else CONVERGENCE_LAMPS
    out: dict[str, dict[str, list[tuple[int, float, float]]]] = {}
    per_method: dict[str, list[dict[str, float]]] = {}
    for method, changes in CONVERGENCE:
        per_method.setdefault(method, []).append(changes)
    jobs = [(lamp, method, changes) for lamp in lamps for method, settings in per_method.items()
            for changes in (settings[:3] if quick else settings)]
    references = {lamp: patch_xyz(lamp, "reference") for lamp in lamps}
    for lamp, method, changes in tqdm(jobs, desc="convergence", disable=not progress, leave=False):
        xyz = patch_xyz(lamp, method, changes)
        errors = delta_e_2000(xyz, np.broadcast_to(references[lamp], xyz.shape), _white(lamp)).mean(axis=1)
        scene = _patch_scene(lamp, "white", 1, 0)
        samples = METHODS[method].samples(replace(scene, render=replace(scene.render, **changes)))
        out.setdefault(lamp, {}).setdefault(method, []).append((samples, float(errors.mean()), float(errors.max())))
    return out


def _convergence_chart(convergence: dict[str, dict[str, list[tuple[int, float, float]]]]) -> bytes:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(1, len(convergence), figsize=(3.4 * len(convergence), 3.4), dpi=110, squeeze=False,
                                sharey=True)
    for axis, (lamp, by_method) in zip(axes[0], convergence.items(), strict=True):
        for method, points in by_method.items():
            samples, means, _ = zip(*points, strict=True)
            axis.plot(samples, [max(m, 1e-4) for m in means], marker="o", ms=3, label=method)
        axis.axhline(0.1, color="grey", lw=0.6, ls=":")
        axis.axhline(1.0, color="grey", lw=0.6, ls=":")
        axis.set_xscale("log")
        axis.set_yscale("log")
        axis.set_title(lamp, fontsize=9)
        axis.set_xlabel("spectral samples per pixel", fontsize=7)
        axis.tick_params(labelsize=6)
    axes[0][0].set_ylabel("mean ΔE2000, 24 patches", fontsize=7)
    axes[0][0].legend(fontsize=6)
    figure.suptitle("Convergence: error against the spectral samples each pixel evaluates", fontsize=9)
    figure.tight_layout()
    data = png_bytes(figure)
    plt.close(figure)
    return data


def _convergence_markdown(convergence: dict[str, dict[str, list[tuple[int, float, float]]]]) -> list[str]:
    lines = ["## Convergence", "", "![error against sample count](convergence.png)", "",
             "| lamp | method | samples: mean / max ΔE2000 |", "| --- | --- | --- |"]
    for lamp, by_method in convergence.items():
        for method, points in by_method.items():
            lines.append(f"| {lamp} | {method} | " + ", ".join(f"{n}: {m:.3g} / {x:.3g}" for n, m, x in points) + " |")
    return [*lines, ""]


def png_bytes(figure) -> bytes:  # type: ignore[no-untyped-def]
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png")
    return buffer.getvalue()


def _accuracy_chart(results: dict[str, dict[str, np.ndarray]]) -> bytes:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    lamps = list(results)
    labels = [label for label in next(iter(results.values())) if not label.startswith("rgb, adapted")]
    figure, axis = plt.subplots(figsize=(10, 4.5), dpi=110)
    width = 0.8 / len(labels)
    for i, label in enumerate(labels):
        means = [max(float(results[lamp][label].mean()), 1e-4) for lamp in lamps]
        axis.bar(np.arange(len(lamps)) + i * width, means, width, label=label)
    axis.set_yscale("log")
    axis.axhline(1.0, color="grey", lw=0.8, ls=":")
    axis.set_xticks(np.arange(len(lamps)) + 0.4 - width / 2, lamps)
    axis.set_ylabel("mean ΔE2000 over the 24 patches")
    axis.set_title("ColorChecker under each lamp: approximate methods against reference")
    axis.legend(fontsize=7, ncol=3)
    figure.tight_layout()
    data = png_bytes(figure)
    plt.close(figure)
    return data


def patches_picture(lamp: str) -> bytes:
    """Each patch as a square: left half reference, right half the rgb method (both adapted to D65, Bradford)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    white = _white(lamp)
    reference = _adapt(patch_xyz(lamp, "reference")[:, 0], white, "Bradford")
    rgb = _adapt(patch_xyz(lamp, "rgb")[:, 0], white, "Bradford")
    tile = 40
    image = np.zeros((4 * tile, 6 * tile, 3))
    for index in range(24):
        row, column = divmod(index, 6)
        block = image[row * tile : (row + 1) * tile, column * tile : (column + 1) * tile]
        block[:, : tile // 2] = np.clip(xyz_to_srgb(reference[index]), 0, 1)
        block[:, tile // 2 :] = np.clip(xyz_to_srgb(rgb[index]), 0, 1)
        block[:2], block[:, :2] = 0.0, 0.0
    figure, axis = plt.subplots(figsize=(6, 4.3), dpi=110)
    axis.imshow(image, interpolation="nearest")
    axis.set_axis_off()
    axis.set_title(f"ColorChecker under {lamp}: reference (left half) vs rgb (right half)", fontsize=9)
    figure.tight_layout()
    data = png_bytes(figure)
    plt.close(figure)
    return data


# -------------------------------------------------------------- textures ---

_CHART_TEXELS = 124  # the built-in chart textures' width: one pixel per texel column
_CHART_ROWS = (84, 16, 4)  # their height, a patch's side and the frame, in texels (scenes/textures/generate.py)


def chart_texture(kind: str) -> Path:
    """The built-in ColorChecker texture: "png" (sRGB image) or "exr" (the measured spectra)."""
    return builtin_scene_path("textured").parent / "textures" / f"colorchecker.{kind}"


def _chart_scene(kind: str, lamp: str) -> Scene:
    """One copy of a chart texture filling an orthographic view head-on, lit along the normal by ``lamp``."""
    return Scene.from_dict({
        "render": {"width": _CHART_TEXELS, "height": _CHART_TEXELS, "spectral_step": 0},
        "camera": {"type": "orthographic", "position": [1, 1, 5], "look_at": [1, 1, 0], "height": 2.0},
        "lights": [{"type": "directional", "direction": [0, 0, 1], "spectrum": lamp_spectrum_name(lamp)}],
        "materials": [{"name": "chart", "diffuse": {"texture": str(chart_texture(kind))}, "k_a": 0.0, "k_d": 1.0, "k_s": 0.0}],
        "objects": [{"type": "plane", "point": [0, 0, 0], "normal": [0, 0, 1], "u_axis": [1, 0, 0], "texture_scale": 2.0,
                     "material": "chart"}],
    }, source=f"the {kind} chart under {lamp}")


def chart_patches(kind: str, lamp: str) -> np.ndarray:
    """(24, 3) XYZ of each patch of a chart texture rendered (reference) under ``lamp``, at its centre."""
    xyz = render(_chart_scene(kind, lamp), "reference", spectral=False).xyz
    height, patch, frame = _CHART_ROWS
    # Pixel column i sees texel column i; pixel row j sees texel row (j + ½)·height/width.
    centres = [frame + k * (patch + frame) + patch / 2 for k in range(6)]
    rows = [round(c * _CHART_TEXELS / height - 0.5) for c in centres[:4]]
    columns = [int(c) for c in centres]
    return np.array([xyz[rows[index // 6], columns[index % 6]] for index in range(24)])


def texture_accuracy(lamp: str) -> np.ndarray:
    """(24,) ΔE2000 between the sRGB-image chart (uplifted per texel) and the measured-spectra chart under ``lamp``."""
    return delta_e_2000(chart_patches("png", lamp), chart_patches("exr", lamp), _white(lamp))


def _textures_markdown(results: dict[str, np.ndarray]) -> list[str]:
    lines = [
        "## Textures: an sRGB image of the chart against its measured spectra",
        "",
        "The built-in `textured` scene's two ColorChecker textures, each rendered head-on (reference, k_d = 1) under "
        "each lamp: an 8-bit sRGB image holding the patches' colours under D65, uplifted per texel (Mallett & Yuksel "
        "2019), against a spectral EXR of the 24 measured reflectances. ΔE2000 per patch in CIELAB of the lamp's "
        "white: how wrong an RGB texture goes away from the illuminant its colours were taken under. Under D65 what "
        "remains is the image's own loss: 8-bit steps in the darkest patches, and cyan clipped to the sRGB gamut.",
        "",
        "![both charts under FL11](textures_FL11.png)",
        "",
        "| patch | " + " | ".join(results) + " |",
        "| --- | " + " | ".join("---:" for _ in results) + " |",
    ]
    for index, patch in enumerate(PATCHES):
        lines.append(f"| {patch} | " + " | ".join(f"{errors[index]:.2f}" for errors in results.values()) + " |")
    lines.append("| **mean** | " + " | ".join(f"**{errors.mean():.2f}**" for errors in results.values()) + " |")
    lines.append("| **max** | " + " | ".join(f"**{errors.max():.2f}**" for errors in results.values()) + " |")
    return [*lines, ""]


def textures_picture(lamp: str) -> bytes:
    """The image chart (left) and the measured chart (right) rendered under ``lamp``, adapted to D65 (Bradford)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    white = _white(lamp)
    figure, axes = plt.subplots(1, 2, figsize=(8, 2.9), dpi=110)
    for axis, kind, title in zip(axes, ("png", "exr"), ("sRGB image, uplifted", "measured spectra"), strict=True):
        xyz = render(_chart_scene(kind, lamp), "reference", spectral=False).xyz
        axis.imshow(np.clip(xyz_to_srgb(_adapt(xyz, white, "Bradford")), 0, 1), interpolation="antialiased",
                    aspect=_CHART_ROWS[0] / _CHART_TEXELS)
        axis.set_title(f"{title}, under {lamp}", fontsize=9)
        axis.set_axis_off()
    figure.tight_layout()
    data = png_bytes(figure)
    plt.close(figure)
    return data


# ------------------------------------------------------------- stability ---


def _plane(light: dict, material: dict, camera: dict | None = None, size: int = 1, white: str = "illuminant:D65") -> Scene:
    return Scene.from_dict(
        {
            "render": {"width": size, "height": size, "spectral_step": 0, "white": white},
            "camera": camera or {"type": "orthographic", "position": [0, 0, 5], "height": 0.1},
            "lights": [light],
            "materials": [{"name": "m", "k_a": 0.0} | material],
            "objects": [{"type": "plane", "point": [0, 0, 0], "normal": [0, 0, 1], "material": "m"}],
        },
        source="stability",
    )


def _direction(theta_deg: float) -> list[float]:
    t = np.radians(theta_deg)
    return [float(np.sin(t)), 0.0, float(np.cos(t))]


def _grazing() -> list[str]:
    rows = ["| θ (deg) | Y (k_d = 1, k_s = 0.5, n = 10) | finite |", "| ---: | ---: | --- |"]
    for theta in (80.0, 89.0, 89.9, 89.99, 90.0, 90.01, 95.0):
        scene = _plane({"type": "directional", "direction": _direction(theta)}, {"diffuse": "constant:1", "k_d": 1.0, "k_s": 0.5, "n": 10})
        y = float(render(scene, "reference").xyz[0, 0, 1])
        rows.append(f"| {theta:g} | {y:.3e} | {np.isfinite(y)} |")
    return rows


def _huge_exponents() -> list[str]:
    rows = ["| n | R·V | (R·V)^n float64 | (R·V)^n float32 | float32 relative error |", "| ---: | ---: | ---: | ---: | ---: |"]
    for n in (1e3, 1e4, 1e5):
        for r_dot_v in (1 - 1e-6, 1 - 1e-4, 0.999):
            exact = r_dot_v**n
            single = float(np.float32(r_dot_v) ** np.float32(n))
            error = abs(single - exact) / exact if exact > 0 else 0.0
            rows.append(f"| {n:.0e} | {r_dot_v} | {exact:.6e} | {single:.6e} | {error:.1e} |")
    peak = render(
        _plane(
            {"type": "directional", "direction": _direction(30.0)},
            {"k_d": 0.0, "k_s": 1.0, "n": 1e5},
            camera={"type": "orthographic", "position": [-2.5, 0, 4.33], "look_at": [0, 0, 0], "height": 0.1},
        ),
        "reference",
    )
    rows.append("")
    rows.append(
        f"A mirror-direction render with n = 1e5 gives Y = {float(peak.xyz[0, 0, 1]):.6f} (expected k_s = 1 at R·V = 1), "
        f"finite: {bool(np.all(np.isfinite(peak.xyz)))}."
    )
    return rows


def _lines_between_samples() -> list[str]:
    rows = ["| light | method | ΔE2000 vs reference |", "| --- | --- | ---: |"]
    for light in ("monochromatic:532.4", "monochromatic:587.7", "illuminant:FL11", "illuminant:LED-RGB1"):
        scene = _plane(
            {"type": "directional", "direction": [0, 0, 1], "spectrum": light},
            {"diffuse": "colorchecker:green", "k_d": 1.0, "k_s": 0.0},
            white=light,
        )
        reference = render(scene, "reference").xyz
        white = scene.white_xyz()
        for method, changes in charted("line spectra"):
            xyz = render(replace(scene, render=replace(scene.render, **changes)), method).xyz
            rows.append(f"| {light} | {setting_label(method, changes)} | {float(delta_e_2000(xyz, reference, white).max()):.3g} |")
    return rows


def _schlick_near_grazing() -> list[str]:
    rows = ["| metal | θ = 60° | 75° | 85° | 89° |", "| --- | ---: | ---: | ---: | ---: |"]
    for metal in METALS:
        errors = []
        for theta in (60.0, 75.0, 85.0, 89.0):
            mirror = _direction(theta)
            camera = {"type": "orthographic", "position": [-5 * mirror[0], 0, 5 * mirror[2]], "look_at": [0, 0, 0], "height": 0.1}

            def xyz(specular: object) -> np.ndarray:
                return render(
                    _plane({"type": "directional", "direction": mirror}, {"k_d": 0.0, "k_s": 1.0, "n": 50, "specular": specular}, camera),
                    "reference",
                ).xyz

            exact, schlick = xyz({"fresnel": "conductor", "ior": f"metal:{metal}"}), xyz({"fresnel": "schlick", "ior": f"metal:{metal}"})
            errors.append(float(delta_e_2000(schlick, exact, _white("D65")).max()))
        rows.append(f"| metal:{metal} | " + " | ".join(f"{e:.2f}" for e in errors) + " |")
    return rows


def _hero_few_samples() -> list[str]:
    rows = ["| samples | ΔE2000 mean | p95 | max |", "| ---: | ---: | ---: | ---: |"]
    reference = patch_xyz("FL11", "reference")
    for samples in (1, 2, 3, 4):
        xyz = patch_xyz("FL11", "hero", {"samples": samples}, seed=3)
        errors = delta_e_2000(xyz, np.broadcast_to(reference, xyz.shape), _white("FL11")).ravel()
        rows.append(f"| {samples} | {errors.mean():.2f} | {np.percentile(errors, 95):.2f} | {errors.max():.2f} |")
    return rows


def _gamut_map_lab(xyz: np.ndarray, white_xy: np.ndarray, to_lab: str) -> np.ndarray:
    """Reduce chroma at constant lightness and hue (bisection) until linear sRGB is in [0, 1]."""
    forward = {"CIELAB": lambda x: colour.XYZ_to_Lab(x, white_xy), "Oklab": colour.XYZ_to_Oklab}[to_lab]
    backward = {"CIELAB": lambda x: colour.Lab_to_XYZ(x, white_xy), "Oklab": colour.Oklab_to_XYZ}[to_lab]
    lab = forward(xyz)
    low, high = 0.0, 1.0
    for _ in range(40):
        middle = 0.5 * (low + high)
        rgb = xyz_to_srgb(backward(lab * [1.0, middle, middle]), encode=False)
        low, high = (middle, high) if np.all((rgb >= -1e-9) & (rgb <= 1 + 1e-9)) else (low, middle)
    return backward(lab * [1.0, low, low])


def _out_of_gamut() -> list[str]:
    rows = ["| colour | clip linear sRGB | chroma ↓ in CIELAB | chroma ↓ in Oklab |", "| --- | ---: | ---: | ---: |"]
    d65 = _white("D65")
    white_xy = d65[:2] / d65.sum()
    cases = {
        "532 nm laser on white": "monochromatic:532",
        "470 nm LED on white": "monochromatic:470",
        "FL11 on ColorChecker green": "illuminant:FL11",
    }
    for label, light in cases.items():
        diffuse = "colorchecker:green" if "green" in label else "constant:1"
        xyz = render(
            _plane(
                {"type": "directional", "direction": [0, 0, 1], "spectrum": light, "intensity": 0.3},
                {"diffuse": diffuse, "k_d": 1.0, "k_s": 0.0},
            ),
            "reference",
        ).xyz[0, 0]
        clipped = colour.RGB_to_XYZ(np.clip(xyz_to_srgb(xyz, encode=False), 0, 1), "sRGB")
        mapped = [_gamut_map_lab(xyz, white_xy, space) for space in ("CIELAB", "Oklab")]
        errors = [float(delta_e_2000(candidate, xyz, d65)) for candidate in (clipped, *mapped)]
        rows.append(f"| {label} | " + " | ".join(f"{e:.2f}" for e in errors) + " |")
    return rows


def provenance() -> list[str]:
    hashes = ", ".join(f"{p.name} ({hashlib.sha256(p.read_bytes()).hexdigest()[:12]})" for p in data_files())
    return [
        f"Commit {commit()}; {versions()}; reference grid {REFERENCE_GRID.start_nm:g}–{REFERENCE_GRID.stop_nm:g} nm "
        f"at {REFERENCE_GRID.step_nm:g} nm; CIE 1931 2° observer. Data files: {hashes}; illuminants and "
        "ColorChecker N Ohta from colour-science."
    ]


def _accuracy_markdown(results: dict[str, dict[str, np.ndarray]], quick: bool) -> list[str]:
    lines = [
        "# Colour accuracy",
        "",
        *provenance(),
        "",
        f"Generated by `spectral-phong report{' --quick' if quick else ''}`. Each patch is a Lambertian plane "
        "(k_d = 1) lit head-on by the lamp, normalised so the lamp's perfect white diffuser has Y = 1. ΔE2000 "
        'in CIELAB of the lamp\'s white; hero is the mean over 64 independent pixels. "adapted" compares both '
        "images after adapting the lamp's white to D65 (colour-science's CATs), in CIELAB of D65.",
        "",
        "![mean ΔE per lamp](colour_accuracy.png)",
        "",
    ]
    for lamp, by_method in results.items():
        lines += [f"## {lamp}", "", f"![patches under {lamp}](patches_{lamp}.png)", "", *lamp_accuracy_table(by_method), ""]
    return lines


def lamp_accuracy_table(by_method: dict[str, np.ndarray]) -> list[str]:
    """The Markdown table of ``lamp_accuracy``: mean and max ΔE2000 over the patches, and the worst patch."""
    lines = ["| method | mean | max | worst patch |", "| --- | ---: | ---: | --- |"]
    for label, errors in by_method.items():
        lines.append(f"| {label} | {errors.mean():.3g} | {errors.max():.3g} | {PATCHES[int(np.argmax(errors))]} |")
    return lines


def _stability_markdown(quick: bool) -> list[str]:
    sections = [
        (
            "Grazing incidence (N·L → 0)",
            "N·L and R·V are clamped at 0 and the lobe is 0 where N·L ≤ 0, so radiance falls continuously to 0 at 90° and stays 0 beyond.",
            _grazing,
        ),
        (
            "Huge specular exponents",
            "kernels are float64 throughout; (R·V)^n underflows to 0, never NaN; float32 is shown for comparison "
            "(its rounding of R·V is amplified n times).",
            _huge_exponents,
        ),
        (
            "Monochromatic and spiky lights between grid samples",
            "lines are kept as hat pairs (their energy is exact on every grid), quadrature adds a node at each line, "
            "and auto measures the colour error a grid leaves.",
            _lines_between_samples,
        ),
        (
            "Schlick against exact Fresnel near grazing (mirror direction, ΔE2000)",
            "exact Fresnel is available for every metal; Schlick is opt-in, its worst reflectance error per metal is in the README.",
            _schlick_near_grazing,
        ),
        (
            "Hero wavelength at 1–4 samples (ColorChecker under FL11)",
            "hero is unbiased but never chosen by auto, since its noise has no bound a probe can measure.",
            _hero_few_samples,
        ),
        (
            "Out-of-gamut colours (ΔE2000 of each mapping to sRGB)",
            "renders keep XYZ and linear sRGB unclipped in the EXR; only the PNG clips. colour-science has no gamut "
            "mapping, so chroma reduction at constant lightness and hue (CIELAB, Oklab via colour-science) is shown "
            "beside clipping.",
            _out_of_gamut,
        ),
    ]
    lines = ["# Stability where methods fail", "", *provenance(), ""]
    for title, safeguard, compute in sections:
        lines += [f"## {title}", "", f"Safeguard: {safeguard}", "", *compute(), ""]
    lines += [
        "## Gouraud against Phong shading at low tessellation",
        "",
        "Safeguard: Phong shading (per-pixel illumination with interpolated normals) is the default; Gouraud is "
        "opt-in per object and documented to lose highlights that fall inside a triangle.",
        "",
        *_gouraud_phong(quick),
        "",
    ]
    return lines


def _gouraud_phong(quick: bool) -> list[str]:
    """ΔE2000 of a pyvista sphere at several tessellations against the analytic sphere, interior pixels."""
    import tempfile

    import pyvista

    def scene(objects: list[dict]) -> Scene:
        return Scene.from_dict(
            {
                "render": {"width": 96, "height": 96, "spectral_step": 0, "white": "illuminant:D65"},
                "camera": {"position": [0, 0, 6], "look_at": [0, 0, 0], "fov": 24},
                "ambient": {"intensity": 0.05},
                "lights": [{"type": "point", "position": [3, 4, 6]}],
                "materials": [{"name": "m", "diffuse": "colorchecker:orange", "k_d": 0.6, "k_s": 0.4, "n": 30}],
                "objects": objects,
            },
            source="stability",
        )

    analytic = scene([{"type": "sphere", "center": [0, 0, 0], "radius": 1.0, "material": "m"}])
    reference = render(analytic, "factorized").xyz
    covered = np.any(reference > 0, axis=-1)
    inner = covered.copy()
    for dy in (-1, 0, 1):
        for dx in (-1, 0, 1):
            inner &= np.roll(np.roll(covered, dy, axis=0), dx, axis=1)
    white = analytic.white_xyz()
    rows = [
        "| tessellation (θ × φ) | triangles | Phong ΔE mean | max | Gouraud ΔE mean | max |",
        "| --- | ---: | ---: | ---: | ---: | ---: |",
    ]
    with tempfile.TemporaryDirectory() as folder:
        for resolution in (8, 16) if quick else (8, 16, 32, 64):
            path = Path(folder) / f"sphere{resolution}.ply"
            mesh = pyvista.Sphere(radius=1.0, theta_resolution=resolution, phi_resolution=resolution)
            mesh.save(path)
            cells = []
            for shading in ("phong", "gouraud"):
                xyz = render(scene([{"type": "mesh", "path": str(path), "material": "m", "shading": shading}]), "factorized").xyz
                errors = delta_e_2000(xyz[inner], reference[inner], white)
                cells += [f"{errors.mean():.2f}", f"{errors.max():.2f}"]
            rows.append(f"| {resolution} × {resolution} | {mesh.n_cells} | " + " | ".join(cells) + " |")
    return rows


def html_page(markdown: dict[str, list[str]], images: dict[str, bytes]) -> str:
    import html

    parts = [
        "<!doctype html><html><head><meta charset='utf-8'><title>spectral_phong reports</title>",
        "<style>body{font-family:sans-serif;max-width:1000px;margin:2em auto}table{border-collapse:collapse}"
        "td,th{border:1px solid #ccc;padding:2px 6px;font-size:13px}</style></head><body>",
    ]
    for lines in markdown.values():
        table: list[str] = []
        for line in lines + [""]:
            if line.startswith("|"):
                if not set(line) <= set("|-: "):
                    cells = [html.escape(c.strip()) for c in line.strip("|").split("|")]
                    table.append("<tr>" + "".join(f"<td>{c}</td>" for c in cells) + "</tr>")
                continue
            if table:
                parts.append("<table>" + "".join(table) + "</table>")
                table = []
            if line.startswith("!["):
                name = line[line.index("(") + 1 : -1]
                parts.append(f"<img alt='{html.escape(name)}' src='data:image/png;base64,{base64.b64encode(images[name]).decode()}'>")
            elif line.startswith("#"):
                level = len(line) - len(line.lstrip("#"))
                parts.append(f"<h{level}>{html.escape(line.lstrip('# '))}</h{level}>")
            elif line:
                parts.append(f"<p>{html.escape(line)}</p>")
    return "".join(parts) + "</body></html>"


def run_report(outdir: Path, quick: bool = False, progress: bool = True) -> list[Path]:
    """Write colour_accuracy.md, stability.md, benchmark.md, report.html and their PNG charts into ``outdir``."""
    outdir.mkdir(parents=True, exist_ok=True)
    benchmark = run_benchmark(outdir, quick=quick, progress=progress)
    results = _accuracy(quick, progress)
    convergence = _convergence(quick, progress)
    images = {"colour_accuracy.png": _accuracy_chart(results), "convergence.png": _convergence_chart(convergence)}
    images |= {f"patches_{lamp}.png": patches_picture(lamp) for lamp in results}
    textures = {lamp: texture_accuracy(lamp) for lamp in results}
    images["textures_FL11.png"] = textures_picture("FL11")
    markdown = {"colour_accuracy.md": _accuracy_markdown(results, quick) + _convergence_markdown(convergence)
                + _textures_markdown(textures),
                "stability.md": _stability_markdown(quick)}
    html_sections = markdown | {"benchmark.md": benchmark.read_text().splitlines()}
    charts = ("benchmark_pareto.png", "path_convergence.png")  # written by run_benchmark
    images |= {name: (outdir / name).read_bytes() for name in charts}
    written = []
    for name, data in images.items():
        if name not in charts:
            (outdir / name).write_bytes(data)
            written.append(outdir / name)
    for name, lines in markdown.items():
        (outdir / name).write_text("\n".join(lines) + "\n")
        written.append(outdir / name)
    (outdir / "report.html").write_text(html_page(html_sections, images))
    return [*written, benchmark, *(outdir / name for name in charts), outdir / "report.html"]
