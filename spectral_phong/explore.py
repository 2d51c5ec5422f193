"""The explorer's model: one scene file, the changes made to it, its controls and its renders (docs/explorer.md).

Every change is an ``Override`` of the scene file, read by the same parser as ``--set``: what the page shows
is what ``render(load_scene(path, changes))`` renders, and a value the schema refuses comes back as the
schema's one-line message while the scene stays as it was. The controls are generated from the schema's
rules (``scene.SECTIONS``), so their bounds are the schema's: a slider never reaches a refused value.
``LatestOnly`` runs the page's renders on one thread, the newest only: a render overtaken by a change is
dropped, whether it waited or was running (it stops at its next band of rows).
"""

from __future__ import annotations

import copy
import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from .colorimetry import delta_e_2000
from .fresnel import METALS, fresnel_reflectance, schlick_reflectance
from .geometry import MISS, trace
from .grid import REFERENCE_GRID
from .method_names import METHOD_NAMES
from .methods import METHODS
from .output import atomic_path, write_exr, write_png
from .pipeline import RenderResult, chosen_method, prepare_render, render_rows, result_of
from .scene import SECTIONS, Override, Scene, load_scene, read_scene_data
from .schema import InputError, Rule
from .spectra import library_names

__all__ = ["Control", "Explorer", "LatestOnly", "PixelSpectra", "render_progressively", "toml_value"]

PREVIEW_DIVISOR = 4  # the preview's width and height are the image's over this
SIZES = (128, 256, 384, 512, 768, 1024)  # the image's longer side, a choice of the page
_BAND_SECONDS = 0.2  # a progressive render shows its progress (and can be dropped) this often
_FIRST_BAND, _BAND_GROWTH = 8, 8  # rows of its first band; the most its bands grow from one to the next
_BLACKBODY = "blackbody"

# Display ranges of the keys whose schema bound is open-ended: the slider spans [schema low, this], inside the
# schema's range. Intensities scale with the scene, so theirs also reach past the scene's own value.
_OPEN_HIGH = {"n": 1000.0, "tolerance": 2.0, "intensity": 4.0, "emission_intensity": 8.0, "ior": 3.0}
_STEPS = {"n": 1.0, "tolerance": 0.01, "ior": 0.005}
_TEMPERATURE = (1000.0, 20000.0, 100.0)  # blackbody slider: low, high, step in K (Planck's law takes any T > 0)
_REFLECTANCES = ("constant:0.2", "constant:0.5", "constant:0.8", "constant:1")
_SPECULARS = {"constant": "constant", "schlick": "schlick",
              **{f"dielectric {glass}": {"fresnel": "dielectric", "ior": glass} for glass in ("glass:BK7", "glass:fused-silica")},
              **{f"conductor metal:{metal}": {"fresnel": "conductor", "ior": f"metal:{metal}"} for metal in METALS}}
_GLASSES = ("glass:BK7", "glass:fused-silica")
# A material's keys that have a control only where the material sets the key named: those of a dielectric or an emitter.
_OPTIONAL_MATERIAL_KEYS = {"ior": "ior", "k_t": "ior", "absorption": "absorption", "emission": "emission",
                          "emission_intensity": "emission"}


def toml_value(value: Any) -> str:
    """``value`` written as the TOML value of a ``KEY=VALUE`` override (numbers as repr: they read back exactly)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, float)):
        return repr(value)
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, dict):
        return "{ " + ", ".join(f"{key} = {toml_value(item)}" for key, item in value.items()) + " }"
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(toml_value(item) for item in value) + "]"
    raise TypeError(f"no TOML value for {value!r}")


@dataclass(frozen=True)
class Control:
    """One control of the page: ``key`` the scene path it sets (an override's KEY); ``widget`` "slider", "choice",
    "toggle" or "temperature" (a blackbody's, setting the spectrum ``key`` to ``blackbody:T``); ``low``, ``high``,
    ``step`` a slider's range (inside the schema's bounds); ``choices`` a choice's labels; ``values`` what each
    label writes (a label writes itself where absent)."""

    key: str
    label: str
    widget: str
    value: Any
    low: float = 0.0
    high: float = 1.0
    step: float = 0.01
    choices: tuple[str, ...] = ()
    values: tuple[Any, ...] = ()
    help: str = ""

    def written(self, shown: Any) -> Any:
        """What the control writes into the scene for the widget's value ``shown``."""
        if self.widget == "temperature":
            return f"{_BLACKBODY}:{float(shown):g}"
        if self.widget == "choice" and self.values:
            return self.values[self.choices.index(shown)]
        if self.widget == "slider" and self.step >= 1.0 and float(shown).is_integer() and isinstance(self.value, int):
            return int(shown)
        return shown


def _slider(key: str, declared: Rule, value: float) -> Control:
    step = _STEPS.get(declared.key, 0.01)
    low = declared.low + step if declared.low_open else declared.low
    high = declared.high - step if declared.high_open else declared.high
    if math.isinf(high):
        high = max(_OPEN_HIGH.get(declared.key, 10.0), 2.0 * value)
    return Control(key, declared.key, "slider", min(max(value, low), high), low, high, step, help=declared.help)


def _spectrum_controls(key: str, declared: Rule, value: Any) -> list[Control]:
    """A choice of library spectra for a spectrum key (reflectances where it is bounded by 1, emitters' spectra
    otherwise) and, for emitters', a blackbody temperature slider."""
    current = value if isinstance(value, str) else None
    if declared.high <= 1.0:
        names = [n for n in library_names() if n.startswith("colorchecker:")] + list(_REFLECTANCES)
    else:
        names = [n for n in library_names() if n.startswith("illuminant:")] + [_BLACKBODY]
    shown = current if current in names else None
    if current is not None and current.startswith(f"{_BLACKBODY}:") and _BLACKBODY in names:
        shown = _BLACKBODY
    choices = names if shown is not None else ["(as in the scene)", *names]
    values = [*([value] if shown is None else []), *(f"{_BLACKBODY}:6500" if n == _BLACKBODY else n for n in names)]
    controls = [Control(key, declared.key, "choice", shown or choices[0], choices=tuple(choices), values=tuple(values),
                        help=declared.help)]
    if _BLACKBODY in names:
        kelvin = float(current.partition(":")[2]) if shown == _BLACKBODY else 6500.0
        low, high, step = _TEMPERATURE
        controls.append(Control(key, f"{declared.key}: blackbody T (K)", "temperature", min(max(kelvin, low), high), low, high,
                                step, help="Planck's law at this temperature (colour-science), unit luminance"))
    return controls


def _specular_control(key: str, value: Any) -> Control:
    labels = list(_SPECULARS)
    shown = next((label for label, written in _SPECULARS.items() if written == value), None)
    choices = labels if shown is not None else ["(as in the scene)", *labels]
    values = [*([value] if shown is None else []), *_SPECULARS.values()]
    return Control(key, "specular", "choice", shown or choices[0], choices=tuple(choices), values=tuple(values),
                   help="W(θ, λ): constant, schlick, or the Fresnel reflectance of an IOR")


def _ior_controls(key: str, value: Any) -> list[Control]:
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        declared = Rule("ior", "number", low=0.0, low_open=True)
        return [_slider(key, replace(declared, low=1.0), float(value))]
    shown = value if value in _GLASSES else "(as in the scene)"
    choices = _GLASSES if shown in _GLASSES else (shown, *_GLASSES)
    return [Control(key, "ior", "choice", shown, choices=choices, values=(value, *_GLASSES) if shown not in _GLASSES else (),
                    help="k_t: the dielectric's refractive index")]


def _table_controls(prefix: str, rules: list[Rule], table: dict[str, Any], shown_with: dict[str, str] | None = None) -> list[Control]:
    """The controls of one table of the scene: a slider per number, a choice per choice, a toggle per boolean,
    spectra from the library; a key of ``shown_with`` only where the table sets the key it names."""
    controls: list[Control] = []
    for declared in dict((r.key, r) for r in rules).values():
        name = declared.key
        if shown_with and name in shown_with and shown_with[name] not in table:
            continue
        key, value = f"{prefix}.{name}", table.get(name, declared.default)
        if declared.kind == "number" and isinstance(value, (int, float)) and not isinstance(value, bool):
            controls.append(_slider(key, declared, float(value)))
        elif declared.kind == "choice":
            controls.append(Control(key, name, "choice", value, choices=declared.choices, help=declared.help))
        elif declared.kind == "boolean":
            controls.append(Control(key, name, "toggle", bool(value), help=declared.help))
        elif declared.kind == "spectrum" and value is not None:
            controls += _spectrum_controls(key, declared, value)
        elif declared.kind == "specular":
            controls.append(_specular_control(key, value))
        elif declared.kind == "ior" and value is not None:
            controls += _ior_controls(key, value)
    return controls


@dataclass(frozen=True)
class PixelSpectra:
    """What one pixel shows, per λ (``wavelengths`` nm): its relative spectral radiance (the reference method's, Y of
    the white = 1), the first light's spectrum and the material's O_d (each over its largest value; None where
    there is none), and the specular weight's F(θ, λ) at the pixel's angle of incidence (None where W is constant)."""

    row: int
    column: int
    wavelengths: np.ndarray
    radiance: np.ndarray
    light: np.ndarray | None
    reflectance: np.ndarray | None
    fresnel: np.ndarray | None
    material: str
    theta_deg: float | None


def _peak_normalised(values: np.ndarray) -> np.ndarray:
    peak = float(np.max(values)) if values.size else 0.0
    return values / peak if peak > 0.0 else values


def render_progressively(scene: Scene, overtaken: Callable[[], bool] = lambda: False,
                         progress: Callable[[int, np.ndarray], None] = lambda rows, xyz: None,
                         band_seconds: float = _BAND_SECONDS, spectral: bool = False) -> RenderResult | None:
    """``render(scene, spectral=spectral)``, bit for bit, in bands of rows (the first of 8, then growing at most 8-fold)
    towards about ``band_seconds`` each: after each band ``progress(rows done, their XYZ)`` is told, and None is returned as soon as
    ``overtaken()``. Auto's choice, before the first band, runs whole."""
    scene, method, reason, choosing = chosen_method(scene, None, spectral)
    prepared = prepare_render(scene, method, reason, spectral)
    height = scene.render.height
    parts, bound, seconds, row, band = [], 0.0, {"geometry": 0.0, "illumination": 0.0}, 0, min(_FIRST_BAND, height)
    while row < height:
        if overtaken():
            return None
        stop = min(height, row + band)
        tick = time.perf_counter()
        rows = render_rows(prepared, row, stop)
        elapsed = time.perf_counter() - tick
        parts.append(rows)
        bound = max(bound, rows.truncation_bound)
        for stage, value in rows.seconds.items():
            seconds[stage] += value
        row = stop
        # Towards band_seconds, growing at most _BAND_GROWTH-fold: a band of cheap rows (the sky) says little of the next.
        band = max(1, min(_BAND_GROWTH * band, height, int(band * band_seconds / max(elapsed, 1e-6))))
        progress(row, np.concatenate([p.xyz for p in parts]))
    errors = None if parts[0].standard_error is None else np.concatenate([p.standard_error for p in parts])
    result = result_of(prepared, np.concatenate([p.xyz for p in parts]), np.concatenate([p.spectral for p in parts]),
                       prepared.seconds | seconds, bound, errors)
    result.seconds["auto"] = choosing
    return result


class Explorer:
    """One scene file and the changes made to it in the page (each an override, the last per key kept).

    Where the file leaves the method to auto and nobody has chosen one, the explorer renders with factorized while
    factorized is exact on the scene (``live_method``), and with auto as soon as a change makes it inexact.
    """

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.changes: dict[str, Override] = {}
        self.method_chosen = False
        self.live_method = ""
        self.scene = load_scene(self.path)
        self._file_data = read_scene_data(self.path)
        self.file_size = (self.scene.render.width, self.scene.render.height)
        self.scene = self._with_live_method(self.scene, self.changes, chosen=False)

    def _with_live_method(self, scene: Scene, changes: dict[str, Override], chosen: bool) -> Scene:
        """``scene`` (read with ``changes``) with factorized where it is exact and the method is auto's to pick."""
        factorized = METHODS["factorized"]
        live = not chosen and scene.render.method == "auto" and not factorized.refusal(scene) and factorized.exact_on(scene)
        self.live_method = "factorized" if live else ""
        return replace(scene, render=replace(scene.render, method="factorized")) if live else scene

    @property
    def settings(self) -> list[str]:
        """The changes as ``KEY=VALUE`` lines, in the order made, and the live method where there is one."""
        return [override.setting for override in self.changes.values()] + (
            [f"render.method={self.live_method}"] if self.live_method else [])

    @property
    def data(self) -> dict[str, Any]:
        """The scene file's tables with the changes applied (what ``save`` writes)."""
        data = copy.deepcopy(self._file_data)
        for setting in self.settings:
            Override(setting).apply(data)
        return data

    def change(self, key: str, value: Any) -> str | None:
        """Set ``key`` (a dotted scene path) to ``value``: None, or the schema's message if the scene refuses it."""
        return self.apply(f"{key}={toml_value(value)}")

    def apply(self, setting: str) -> str | None:
        """Apply ``KEY=VALUE`` (as ``--set``): None, or the one-line message if refused (the scene unchanged)."""
        try:
            override = Override(setting, setting)
            changes = {**self.changes, override.key: override}
            chosen = self.method_chosen or override.key == "render.method"
            scene = load_scene(self.path, list(changes.values()))
        except InputError as error:
            return str(error)
        method = scene.render.method
        why = METHODS[method].refusal(scene) if method != "auto" else ""
        if why:
            return f"{setting}: render.method: '{method}' cannot render this scene ({why}); choose another method or auto"
        self.changes, self.method_chosen = changes, chosen
        self.scene = self._with_live_method(scene, changes, chosen)
        return None

    def resize(self, longer_side: int) -> str | None:
        """Scale the image so that its longer side is ``longer_side`` pixels, keeping the scene file's aspect ratio."""
        width, height = self.file_size
        scale = longer_side / max(width, height)
        changed = [self.apply(f"render.width={max(1, round(width * scale))}"),
                   self.apply(f"render.height={max(1, round(height * scale))}")]
        return next((message for message in changed if message), None)

    def groups(self) -> dict[str, str]:
        """The tables whose controls the page shows one at a time, by key prefix: label (``render``'s are always shown)."""
        scene = self.scene
        groups = {f"materials.{i}": f"material {m.name}" for i, m in enumerate(scene.materials)}
        groups |= {f"lights.{i}": f"light {i} ({type(light).__name__.removesuffix('Light').lower()})"
                   for i, light in enumerate(scene.lights)}
        return groups | {"ambient": "ambient", "background": "background"}

    def controls(self, group: str) -> list[Control]:
        """The controls of one group (``groups``), at the scene's current values."""
        data = self.data
        section, _, index = group.partition(".")
        if section == "render":
            table = data.get("render", {})
            method = table.get("method", "auto")
            render_rules = {r.key: r for r in SECTIONS["render"]}
            return [Control("render.method", "method", "choice", method, choices=METHOD_NAMES,
                            help=render_rules["method"].help),
                    _slider("render.tolerance", render_rules["tolerance"], float(table.get("tolerance", 0.1)))]
        if section in ("ambient", "background"):
            return _table_controls(section, SECTIONS[section], data.get(section, {}))
        table = data[section][int(index)]
        if section == "materials":
            return _table_controls(group, [r for r in SECTIONS["materials"] if r.key != "name"], table,
                                   shown_with=_OPTIONAL_MATERIAL_KEYS)
        light = self.scene.lights[int(index)]
        rules = [r for r in SECTIONS["lights"] if r.key not in ("type", "position" if hasattr(light, "direction") else "direction")]
        controls = _table_controls(group, rules, table)
        attenuation = table.get("attenuation", "none")
        if not hasattr(light, "direction"):
            model = attenuation.get("model", "none") if isinstance(attenuation, dict) else attenuation
            model_rule = next(r for r in SECTIONS["lights.attenuation"] if r.key == "model")
            controls.append(Control(f"{group}.attenuation.model", "attenuation", "choice", model, choices=model_rule.choices,
                                    help=model_rule.help))
        return controls

    def sizes(self) -> tuple[int, ...]:
        """The image sizes on offer (the longer side): the usual ones and the scene file's own."""
        return tuple(sorted({*SIZES, max(self.file_size)}))

    def preview_scene(self) -> Scene:
        """The scene at a quarter of the width and height."""
        settings = self.scene.render
        width, height = max(1, settings.width // PREVIEW_DIVISOR), max(1, settings.height // PREVIEW_DIVISOR)
        return replace(self.scene, render=replace(settings, width=width, height=height))

    def pixel_spectra(self, row: int, column: int) -> PixelSpectra:
        """The spectra of pixel (row, column) of the image, row 0 on top (``PixelSpectra``)."""
        scene = self.scene
        settings = scene.render
        if not (0 <= row < settings.height and 0 <= column < settings.width):
            raise IndexError(f"pixel ({row}, {column}) is outside the {settings.width}×{settings.height} image")
        spectral = replace(scene, render=replace(settings, spectral_step_nm=5.0, samples_per_pixel=1))
        prepared = prepare_render(spectral, "reference", "pixel", True)
        radiance = render_rows(prepared, row, row + 1).spectral[0, column].astype(np.float64)
        wavelengths = np.asarray(prepared.band_centres)
        hit = trace(scene.camera, scene.objects, scene.lights, settings.width, settings.height, (row, row + 1),
                    scene.triangle_soup, uv_repeat=scene.uv_repeat, parallel=False)
        light = _peak_normalised(scene.lights[0].spectrum.on_grid(REFERENCE_GRID)) if scene.lights else None
        grid = REFERENCE_GRID.wavelengths
        light = np.interp(wavelengths, grid, light) if light is not None else None
        material_id = int(hit.material_id[column])
        if material_id == MISS:
            return PixelSpectra(row, column, wavelengths, radiance, light, None, None, "background", None)
        material = scene.materials[material_id]
        reflectance = None if material.texture is not None else np.interp(wavelengths, grid, material.diffuse.on_grid(REFERENCE_GRID))
        fresnel, theta = None, None
        if material.specular != "constant" and scene.lights:
            cos_theta = float(np.clip(np.dot(hit.normal[column], hit.to_light[column, 0]), 0.0, 1.0))
            theta = math.degrees(math.acos(cos_theta))
            n, k = material.ior.on_grid(REFERENCE_GRID)
            weight = schlick_reflectance if material.specular == "schlick" else fresnel_reflectance
            fresnel = np.interp(wavelengths, grid, np.asarray(weight(cos_theta, n, k), dtype=np.float64).reshape(-1))
        return PixelSpectra(row, column, wavelengths, radiance, light, reflectance, fresnel, material.name, theta)

    def delta_e_map(self, spectral_xyz: np.ndarray, scene: Scene | None = None,
                    overtaken: Callable[[], bool] = lambda: False) -> np.ndarray | None:
        """(H, W) ΔE2000 of the rgb method's render against ``spectral_xyz``, a spectral method's render of ``scene``
        (None if ``overtaken()``)."""
        scene = scene or self.scene
        rgb = render_progressively(replace(scene, render=replace(scene.render, method="rgb")), overtaken)
        return None if rgb is None else delta_e_2000(rgb.xyz, spectral_xyz, scene.white_xyz())

    def save(self, folder: Path, result: RenderResult) -> list[Path]:
        """Write the scene (TOML, file paths made absolute so that it loads from anywhere) and ``result`` (PNG and
        EXR) into ``folder`` as ``<scene>_explored.*``."""
        import tomli_w

        folder.mkdir(parents=True, exist_ok=True)
        stem = f"{self.path.stem}_explored"
        target = folder / f"{stem}.toml"
        text = f"# {self.path.name} as explored: {'; '.join(self.settings) or 'unchanged'}\n" + tomli_w.dumps(
            _absolute_paths(self.data, self.path.parent))
        with atomic_path(target) as temporary:
            temporary.write_text(text, encoding="utf-8")
        return [target, write_png(folder / f"{stem}.png", result), write_exr(folder / f"{stem}.exr", result)]


def _absolute_paths(data: dict[str, Any], base: Path) -> dict[str, Any]:
    """``data`` with the files it names (meshes, textures, ``csv:`` spectra) resolved against ``base``."""
    def resolved(value: Any, key: str) -> Any:
        if isinstance(value, dict):
            return {k: resolved(v, k) for k, v in value.items()}
        if isinstance(value, list):
            return [resolved(v, key) for v in value]
        if isinstance(value, str) and value.startswith("csv:"):
            return f"csv:{(base / Path(value[4:]).expanduser()).resolve()}"
        if isinstance(value, str) and key in ("path", "texture"):
            return str((base / Path(value).expanduser()).resolve())
        return value

    return resolved(data, "")


class LatestOnly:
    """Runs jobs on one thread, the newest only: a job submitted while one waits replaces it (dropped, never run),
    and the running job's ``overtaken()`` turns true, so that it stops early and shows nothing."""

    def __init__(self) -> None:
        self._ready = threading.Condition()
        self._pending: tuple[int, Callable[[Callable[[], bool]], None]] | None = None
        self._generation = 0
        self._running = False
        self._closed = False
        self.dropped = 0  # jobs replaced before they ran
        self.failure: BaseException | None = None  # the last job's error that the job did not handle itself
        self._thread = threading.Thread(target=self._work, name="explorer-render", daemon=True)
        self._thread.start()

    def submit(self, job: Callable[[Callable[[], bool]], None]) -> int:
        """Queue ``job(overtaken)`` in place of any waiting one; returns its generation."""
        with self._ready:
            self.dropped += self._pending is not None
            self._generation += 1
            self._pending = (self._generation, job)
            self._ready.notify_all()
            return self._generation

    def _work(self) -> None:
        while True:
            with self._ready:
                while self._pending is None and not self._closed:
                    self._ready.wait()
                if self._closed:
                    return
                generation, job = self._pending  # type: ignore[misc]
                self._pending, self._running = None, True
            try:
                job(lambda: self._generation != generation or self._closed)
            except Exception as error:  # noqa: BLE001  (kept for the caller; the thread serves the next job)
                self.failure = error
            with self._ready:
                self._running = False
                self._ready.notify_all()

    def wait_idle(self, timeout: float = 60.0) -> bool:
        """Wait until no job runs or waits (tests, the benchmark); False on timeout."""
        deadline = time.monotonic() + timeout
        with self._ready:
            while self._pending is not None or self._running:
                left = deadline - time.monotonic()
                if left <= 0:
                    return False
                self._ready.wait(left)
        return True

    def close(self, wait: bool = True) -> None:
        """Stop after the running job's next check of ``overtaken()``; ``wait``: until then."""
        with self._ready:
            self._closed = True
            self._ready.notify_all()
        if wait:
            self._thread.join(timeout=30.0)
