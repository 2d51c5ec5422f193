"""Scenes: parse and validate TOML, JSON or dict scene descriptions (docs/scene.md).

Every key is a ``Rule`` declared once (spectral_phong.schema): on the dataclass field it
fills, or in ``EXTRA_KEYS`` below for keys that fill none. ``SECTIONS`` lists them per
table; the parser reads each key through its rule, so every problem raises
``SceneError`` naming the source, the key path (for example ``lights[1].intensity``)
and what was expected. Unknown keys are errors too, with the closest name as a hint.
"""

from __future__ import annotations

import copy
import difflib
import json
import math
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from ._types import FloatArray
from .colorimetry import OBSERVERS, integration_weights
from .fresnel import DEFAULT_SCHLICK_IOR, RefractiveIndex, cauchy, refractive_index
from .geometry import Camera, Mesh, Plane, Sphere, TriangleSoup, triangle_soup
from .grid import REFERENCE_GRID
from .illumination import AmbientLight, Attenuation, Background, DirectionalLight, PhongMaterial, PointLight
from .mesh import MeshError, Transform, load_mesh
from .method_names import METHOD_NAMES
from .scenes import builtin_scene_names, builtin_scene_path
from .schema import REQUIRED, SCENE_EXTENT, Rule, RuleError, SceneError, check_fields, field_rules, rule
from .spectra import Spectrum, SpectrumError, spectrum, srgb_to_reflectance
from .texture import Texture, TextureError, checker_texture, texture_file

__all__ = [
    "EXTRA_KEYS",
    "SECTIONS",
    "Override",
    "RenderSettings",
    "Scene",
    "SceneError",
    "builtin_scene_names",
    "builtin_scene_path",
    "load_scene",
    "path_refusal",
    "read_scene_data",
    "with_lamp",
]

_MAX_PIXELS_PER_SIDE = 16384


INDIRECT_MODES = ("ambient", "path", "auto")
_MOST_SUPERSAMPLES = 256  # a k×k grid of rays per pixel, k ≤ 16
_MOST_PATHS_PER_PIXEL = 1 << 16


def _perfect_square(count: int) -> bool:
    return math.isqrt(count) ** 2 == count


# OpenEXR's lossless compressions (the lossy ones would change the radiance the file records).
EXR_COMPRESSIONS = ("none", "rle", "zips", "zip", "piz", "zstd", "htj2k256", "htj2k32")
DEFAULT_EXR_COMPRESSION = "zip"
SPECTRAL_DTYPES = ("float32", "half")
OUTPUTS = ("exr", "spectral_exr", "png", "zarr")
UNITS = ("relative", "absolute")
DEFAULT_OUTPUTS = OUTPUTS[:3]


@dataclass(frozen=True)
class RenderSettings:
    """The ``[render]`` table; spectral output is box-averaged on ``spectral_range_nm`` every ``spectral_step_nm``."""

    width: int = rule("width", "integer", 512, "image width in pixels", low=1, high=_MAX_PIXELS_PER_SIDE)
    height: int = rule("height", "integer", 512, "image height in pixels", low=1, high=_MAX_PIXELS_PER_SIDE)
    method: str = rule("method", "choice", "auto", "evaluation method (docs/methods.md)", choices=METHOD_NAMES)
    tolerance: float = rule("tolerance", "number", 0.1, "ΔE2000 that auto's choice must stay under", low=0.0, low_open=True)
    white: Spectrum | None = rule("white", "spectrum", None, "the spectrum that normalises Y to 1 (none: the first light)",
                                  field_default=None, low=0.0)
    observer: str = rule("observer", "choice", OBSERVERS[0], "CIE standard observer of the CMFs", choices=OBSERVERS)
    samples_per_pixel: int = rule("samples_per_pixel", "integer", 1, "rays per pixel: a k×k grid (at most 256), or in "
                                  "path mode paths per pixel, any count (stratified when a square)", low=1,
                                  high=_MOST_PATHS_PER_PIXEL)
    adapt: bool = rule("adapt", "boolean", False, "adapt from the white to D65 (Bradford) before sRGB")
    spectral_step_nm: float = rule("spectral_step", "number", 10.0, "band width of the spectral image in nm (0: none)",
                                   low=0.0, high=470.0)
    spectral_range_nm: tuple[float, float] = rule("spectral_range", "range", (380.0, 780.0),
                                                  "[start, stop] nm of the spectral image's band centres",
                                                  field_default=(380.0, 780.0))
    step_nm: float = rule("step", "number", 5.0, "grid method: sample step in nm", low=1.0, high=100.0)
    dispersion_step_nm: int = rule("dispersion_step", "integer", 8,
                                   "adaptive method: a dispersive refraction's 1 nm paths traced every this many nm",
                                   low=1, high=470)
    samples: int = rule("samples", "integer", 8, "quadrature nodes, or hero wavelengths per pixel", low=1, high=471)
    seed: int = rule("seed", "integer", 0, "hero and path mode: seed of the per-pixel random numbers", low=0, high=2**63 - 1)
    exr_compression: str = rule("exr_compression", "choice", DEFAULT_EXR_COMPRESSION,
                                "lossless compression of the EXR files (docs/cli.md: size and time of each)",
                                choices=EXR_COMPRESSIONS)
    spectral_dtype: str = rule("spectral_dtype", "choice", "float32",
                               "spectral EXR's bands: float32, or half (half the size, 11 bits, at most 65504)",
                               choices=SPECTRAL_DTYPES)
    outputs: tuple[str, ...] = rule("outputs", "choices", DEFAULT_OUTPUTS,
                                    "files a render writes: exr, spectral_exr, png, zarr (the cube in Zarr, streamed)",
                                    choices=OUTPUTS)
    units: str = rule("units", "choice", "relative", "the spectral image's scale: relative (like XYZ: a white diffuser "
                      "lit by the white reads Y = 1) or absolute (docs/colorimetry.md: W·m⁻²·sr⁻¹·nm⁻¹)",
                      choices=UNITS)
    max_depth: int = rule("max_depth", "integer", 256,
                          "recursion: a cap on a path's mirror and refraction bounces (min_weight stops it first)",
                          low=0, high=1024)
    min_weight: float = rule("min_weight", "number", 3e-5,
                             "recursion: a branch weighing less than this (its largest weight per λ) is traced to its "
                             "next surface, no further", low=0.0, high=1.0, high_open=True)
    indirect: str = rule("indirect", "choice", "ambient", "indirect light: ambient (the local model's I_a k_a O_d), path "
                         "(global illumination by spectral path tracing) or auto (ambient where it is within tolerance)",
                         choices=INDIRECT_MODES)
    light_samples: int = rule("light_samples", "integer", 16, "draws of each emitter per shading point (path mode: at "
                              "a path's first vertex); 0: none, and the local model's emitters light nothing",
                              low=0, high=4096)
    min_bounces: int = rule("min_bounces", "integer", 3, "path mode: bounces before Russian roulette may end a path",
                            low=0, high=1024)
    max_bounces: int = rule("max_bounces", "integer", 64, "path mode: a safety cap on a path's bounces", low=0, high=1024)

    def __post_init__(self) -> None:
        check_fields(self)
        if self.indirect != "path" and not _perfect_square(self.samples_per_pixel):
            raise RuleError("samples_per_pixel", f"expected a perfect square (1, 4, 9, 16, …: a k×k grid per pixel) where "
                                                 f"render.indirect is not \"path\", got {self.samples_per_pixel}")
        if self.indirect != "path" and self.samples_per_pixel > _MOST_SUPERSAMPLES:
            raise RuleError("samples_per_pixel", f"expected at most {_MOST_SUPERSAMPLES} rays per pixel where "
                                                 f"render.indirect is not \"path\", got {self.samples_per_pixel}")
        if self.min_bounces > self.max_bounces:
            raise RuleError("min_bounces", f"expected at most render.max_bounces ({self.max_bounces}), got {self.min_bounces}")
        if self.spectral_step_nm:
            return
        if self.outputs == DEFAULT_OUTPUTS:  # no spectral image asked for: the default outputs lose theirs
            object.__setattr__(self, "outputs", tuple(o for o in DEFAULT_OUTPUTS if o != "spectral_exr"))
        for output in ("spectral_exr", "zarr"):
            if output in self.outputs:
                raise RuleError("outputs", f"{output} holds the spectral image, which render.spectral_step = 0 turns off: "
                                           f"give a spectral_step > 0, or leave {output} out")


@dataclass(frozen=True)
class Scene:
    render: RenderSettings
    camera: Camera
    ambient: AmbientLight
    lights: tuple[PointLight | DirectionalLight, ...]
    materials: tuple[PhongMaterial, ...]
    objects: tuple[Sphere | Plane | Mesh, ...]
    source: str = "<dict>"
    background: Background = field(default_factory=lambda: Background(spectrum("illuminant:D65")))

    @property
    def recursive(self) -> bool:
        """Whether a path goes beyond direct light: a mirror, a dielectric, an emitter or a background
        (docs/equation.md, "Recursion"); such scenes are rendered by spectral_phong.methods.transport."""
        return any(m.recursive for m in self.materials) or self.background.intensity > 0.0

    @property
    def uv_repeat(self) -> tuple[float, ...]:
        """Per object, the repeats of its material's texture per unit of its texture coordinates (0: untextured)."""
        repeats = []
        for o in self.objects:
            texture = self.materials[o.material].texture
            repeats.append(0.0 if texture is None else texture.plane_repeat if isinstance(o, Plane) else texture.surface_repeat)
        return tuple(repeats)

    @property
    def textures(self) -> tuple[Texture, ...]:
        """The textures of the materials, in material order (the kernels' texture numbers)."""
        return tuple(m.texture for m in self.materials if m.texture is not None)

    @property
    def triangle_soup(self) -> TriangleSoup:
        """The scene's meshes in one array set with their BVH (built on first use, then shared)."""
        return triangle_soup(self.objects)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], source: str = "<dict>", base_dir: str | Path | None = None) -> Scene:
        """Build a scene from the keys of docs/scene.md; ``base_dir`` resolves relative ``csv:`` paths."""
        return _Parser(source, Path(base_dir) if base_dir is not None else None).scene(data)

    def white(self) -> Spectrum:
        """The normalising white: render.white, else the first light (× intensity), else the ambient; the first
        two as a light is (× light_scale), so that a white diffuser facing a light of the white has Y = 1."""
        if self.render.white is not None:
            return self.render.white if self.light_scale == 1.0 else self.render.white.scaled(self.light_scale)
        if self.lights:
            return self.lights[0].spectrum.scaled(self.lights[0].intensity * self.light_scale)
        return self.ambient.spectrum.scaled(self.ambient.intensity)

    @property
    def light_scale(self) -> float:
        """What multiplies each light's spectrum × intensity I_p: 1, or 1/π where render.units = "absolute", which reads
        I_p as irradiance (directional, W·m⁻²·nm⁻¹) or radiant intensity (point, W·sr⁻¹·nm⁻¹), so that a Lambertian
        surface's radiance is k_d O_d E cos θ / π."""
        return 1.0 / math.pi if self.render.units == "absolute" else 1.0

    def white_xyz(self) -> FloatArray:
        """(3,) XYZ of the white (Y = 1 by construction): the white point of every ΔE and adaptation."""
        white = self.white().on_grid(REFERENCE_GRID)
        return white @ integration_weights(REFERENCE_GRID, self.render.observer, white)


# Keys that fill no dataclass field: they pick a class, name a material, or read a file.
EXTRA_KEYS = {
    "light type": Rule("type", "choice", "point", "point or directional", choices=("point", "directional")),
    "offset constant": Rule("c", "number", 1.0, "offset: f_att = 1/(c + U)", low=0.0),
    "fresnel": Rule("fresnel", "choice", "dielectric", "which Fresnel reflectance W uses",
                    choices=("schlick", "dielectric", "conductor")),
    "ior": Rule("ior", "ior", help="refractive index: a library name (metal:Au, glass:BK7), a number, {cauchy = [A, B, …]} "
                                   "or {wavelengths, n, k}"),
    "object type": Rule("type", "choice", "sphere", "sphere, plane or mesh", choices=("sphere", "plane", "mesh")),
    "object material": Rule("material", "material", help="the name of one of the materials"),
    "mesh path": Rule("path", "string", help="mesh file (.ply, .obj, .stl, .vtk or .vtp), relative to the scene file"),
    "mesh smooth": Rule("smooth", "boolean", True, "interpolate vertex normals (false: faceted)"),
    "texture": Rule("texture", "string", help="an sRGB image (.png, .jpg, .tif; 8 or 16 bits) or a reflective spectral EXR "
                                              "(.exr, T.<λ>nm channels), relative to the scene file"),
    "checker": Rule("checker", "list", help="two reflectance spectra [A, B]: a checkerboard of them, A at the origin",
                    low=0.0, high=1.0),
    "checker scale": Rule("scale", "number", 1.0, "checker: a square's side in a plane's texture units, or 1/scale of a "
                                                  "sphere's or mesh's texture", low=1.0 / SCENE_EXTENT,
                             high=SCENE_EXTENT),
}


def _rules(cls: type, *skip: str) -> list[Rule]:
    return [r for r in field_rules(cls).values() if r.key not in skip]


# The keys of each object type beside ``type`` and ``material``.
_SHAPE_KEYS: dict[str, list[Rule]] = {
    "sphere": _rules(Sphere),
    "plane": _rules(Plane),
    "mesh": [EXTRA_KEYS["mesh path"], *_rules(Mesh), EXTRA_KEYS["mesh smooth"], *_rules(Transform)],
}

# The tables of a scene file and the keys each takes, in the order docs/scene.md lists them.
SECTIONS: dict[str, list[Rule]] = {
    "render": _rules(RenderSettings),
    "camera": _rules(Camera),
    "ambient": _rules(AmbientLight),
    "background": _rules(Background),
    "lights": [EXTRA_KEYS["light type"], *_rules(PointLight), *_rules(DirectionalLight, "spectrum", "intensity", "shadows")],
    "lights.attenuation": [*_rules(Attenuation, "c1", "c2", "c3"), EXTRA_KEYS["offset constant"],
                           *_rules(Attenuation, "model")],
    "materials": _rules(PhongMaterial),
    "materials.diffuse": [EXTRA_KEYS["texture"], EXTRA_KEYS["checker"], EXTRA_KEYS["checker scale"]],
    "materials.specular": [EXTRA_KEYS["fresnel"], EXTRA_KEYS["ior"]],
    "objects": [EXTRA_KEYS["object type"], EXTRA_KEYS["object material"], *(r for keys in _SHAPE_KEYS.values() for r in keys)],
}


class Override:
    """One ``KEY=VALUE`` change to a scene before it is validated (``--set``, ``--size``, ``--spp``).

    KEY is a dotted path: ``render.width``, ``camera.fov``, ``background.intensity``, ``lights.0.spectrum``,
    ``materials.red_plastic.n`` (a list item by index, a material also by name),
    ``lights.0.attenuation.model``. VALUE is read as a TOML value (``64``, ``true``,
    ``[0, 1, 0]``, ``{ cauchy = [1.5, 0.004] }``), else taken as a string
    (``illuminant:FL11``). ``origin`` names the override in errors.
    """

    def __init__(self, setting: str, origin: str | None = None) -> None:
        self.setting, self.origin = setting, origin or f"--set {setting}"
        key, sep, raw = setting.partition("=")
        self.key = key.strip()
        if not sep or not self.key or not raw.strip():
            raise SceneError(self.origin, "", "expected KEY=VALUE with KEY a dotted scene path such as render.width")
        self.path = self.key.split(".")
        try:
            self.value: Any = tomllib.loads(f"value = {raw.strip()}")["value"]
        except tomllib.TOMLDecodeError:
            self.value = raw.strip()

    def apply(self, data: dict[str, Any]) -> str:
        """Set the value in the raw scene ``data``; returns the key path the parser reports it under."""
        section, *rest = self.path
        tables = ("render", "camera", "ambient", "background")
        if section not in (*tables, *_LIST_SECTIONS):
            raise self._unknown(section, [*tables, *_LIST_SECTIONS], "section", "")
        if section in tables:
            table, where = data.setdefault(section, {}), section
        else:
            if len(rest) < 2:
                raise SceneError(self.origin, self.key, f"expected {section}.<index{' or name' if section == 'materials' else ''}>.<key>")
            items = data.get(section, [])
            index = self._item(section, items, rest.pop(0))
            table, where = items[index], f"{section}[{index}]"
        if not isinstance(table, dict):
            raise SceneError(self.origin, self.key, f"{where} is not a table in the scene")
        rules, name = section, rest[0]
        if len(rest) == 2 and f"{section}.{rest[0]}" in SECTIONS:
            inner = table.setdefault(rest[0], {})
            if isinstance(inner, str) and section == "lights":
                inner = table[rest[0]] = {"model": inner}
            if not isinstance(inner, dict):
                raise SceneError(self.origin, self.key, f"{where}.{rest[0]} is {inner!r}, not a table: set it whole, e.g. "
                                                         f"{section}.….{rest[0]}={{ … }}")
            table, where, rules, name = inner, f"{where}.{rest[0]}", f"{section}.{rest[0]}", rest[1]
        elif len(rest) != 1:
            raise SceneError(self.origin, self.key, f"{'.'.join(rest)} is not a key of {where}")
        allowed = list(dict.fromkeys(r.key for r in SECTIONS[rules]))
        if name not in allowed:
            raise self._unknown(name, allowed, "key", f" of {where}")
        table[name] = self.value
        return f"{where}.{name}"

    def _item(self, section: str, items: Any, token: str) -> int:
        count = len(items) if isinstance(items, list) else 0
        if token.isdigit() and int(token) < count:
            return int(token)
        names = [item.get("name") for item in items if isinstance(item, dict)] if section == "materials" and count else []
        if token in names:
            return names.index(token)
        known = f"indices 0–{count - 1}" if count else "none"
        known += f" or names {', '.join(map(str, names))}" if names else ""
        raise SceneError(self.origin, self.key, f"the scene has no {section} item '{token}' ({known})")

    def _unknown(self, name: str, allowed: list[str], what: str, where: str) -> SceneError:
        close = difflib.get_close_matches(name, allowed, n=1)
        hint = f"did you mean '{close[0]}'?" if close else f"allowed: {', '.join(allowed)}"
        return SceneError(self.origin, self.key, f"unknown {what} '{name}'{where}; {hint}")


_LIST_SECTIONS = ("lights", "materials", "objects")
_NO_DIFFUSE = Spectrum(REFERENCE_GRID.wavelengths, np.zeros(REFERENCE_GRID.size), name="textured",
                       provenance={"processing": "zero: the material's texture is its O_d"})


@lru_cache(maxsize=16)
def _texture_file(path: Path, modified: int | None) -> Texture:
    """A texture file read once per version (``modified``: its mtime): a sweep's variants share it."""
    return texture_file(path)


def _closed(vertices: FloatArray, triangles: np.ndarray) -> bool:
    """Whether every edge of the triangles is shared by exactly two of them (a closed surface), vertices
    at the same position counting as one (a faceted mesh repeats them per face)."""
    _, welded = np.unique(vertices, axis=0, return_inverse=True)
    corners = welded.reshape(-1)[triangles]
    edges = np.sort(np.concatenate([corners[:, [0, 1]], corners[:, [1, 2]], corners[:, [2, 0]]]), axis=1)
    _, counts = np.unique(edges, axis=0, return_counts=True)
    return bool(len(triangles)) and bool(np.all(counts == 2))


def _signed_volume(vertices: FloatArray, triangles: np.ndarray) -> float:
    """Volume enclosed by a closed triangle surface, positive where its triangles wind anticlockwise seen from outside."""
    a, b, c = (vertices[triangles[:, i]] for i in range(3))
    return float(np.einsum("ij,ij->", a, np.cross(b, c))) / 6.0


def read_scene_data(path: str | Path) -> dict[str, Any]:
    """The raw tables of a .toml or .json scene file, before any key is checked (SceneError if unreadable)."""
    path = Path(path)
    source = str(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise SceneError(source, "", "file not found") from None
    except IsADirectoryError:
        raise SceneError(source, "", "is a folder, not a scene file (.toml or .json)") from None
    except UnicodeDecodeError as error:
        raise SceneError(source, "", f"is not UTF-8 text: byte {error.start} is {error.object[error.start]:#04x}") from None
    except OSError as error:
        raise SceneError(source, "", f"cannot read the file ({error.strerror})") from None
    if text.startswith("\ufeff"):
        raise SceneError(source, "", "starts with a UTF-8 byte-order mark (BOM), which the scene reader does not "
                                     "take (nor do TOML's readers): save it as UTF-8 without BOM")
    suffix = path.suffix.lower()
    try:
        if suffix == ".toml":
            data = tomllib.loads(text)
        elif suffix == ".json":
            data = json.loads(text)
        else:
            raise SceneError(source, "", f"expected a .toml or .json file, got '{suffix or 'no extension'}'")
    except tomllib.TOMLDecodeError as error:
        raise SceneError(source, "", f"malformed TOML: {error}") from None
    except json.JSONDecodeError as error:
        raise SceneError(source, "", f"malformed JSON: {error.msg} at line {error.lineno}, column {error.colno}") from None
    if not isinstance(data, dict):
        raise SceneError(source, "", "the top level must be a table of [render], [camera], … sections")
    return data


def load_scene(path: str | Path, overrides: Sequence[str | Override] = ()) -> Scene:
    """Read a scene from a .toml or .json file, with ``overrides`` (``Override`` or ``KEY=VALUE``) applied."""
    path = Path(path)
    source = str(path)
    data = read_scene_data(path)
    if not overrides:
        return Scene.from_dict(data, source, path.parent)
    data = copy.deepcopy(data)
    changed = {}
    for override in (o if isinstance(o, Override) else Override(o) for o in overrides):
        changed[override.apply(data)] = override.origin
    try:
        return Scene.from_dict(data, source, path.parent)
    except SceneError as error:
        origin = next((o for key, o in changed.items() if error.key == key or error.key.startswith((f"{key}.", f"{key}["))), None)
        if origin is None:
            raise
        raise SceneError(origin, error.key, error.message) from None


def with_lamp(scene: Scene, lamp: Spectrum) -> Scene:
    """``scene`` with every light's and the ambient's spectrum replaced by ``lamp``, which becomes the white."""
    lights = tuple(replace(light, spectrum=lamp) for light in scene.lights)
    return replace(scene, lights=lights, ambient=replace(scene.ambient, spectrum=lamp),
                   render=replace(scene.render, white=None), source=f"{scene.source} under {lamp.name}")


def path_refusal(scene: Scene) -> tuple[str, str] | None:
    """(key, why) where path tracing cannot render ``scene`` (None: it can): it needs an energy-conserving lobe,
    emitters with an area to sample, a normal at every point, and one direction per path through a dielectric."""
    why = "path tracing" if scene.render.indirect == "ambient" else f'render.indirect = "{scene.render.indirect}" traces paths'
    for index, material in enumerate(scene.materials):
        key = f"materials[{index}]"
        if material.k_s > 0.0 and material.model == "classic":
            return (f"{key}.model", f"{why}, and the classic specular lobe k_s (R·V)^n is not energy-conserving (it can "
                                    f"reflect more than it receives): write model = \"normalized\", or k_s = 0")
        if material.texture is not None:
            return f"{key}.diffuse", f"{why}, which does not read textures yet: give a spectrum, or use render.indirect = \"ambient\""
        if material.dispersive:
            return (f"{key}.ior", f"{why}, each carrying one direction for all its wavelengths, and material "
                                  f"'{material.name}' disperses: give a constant ior, or use render.indirect = \"ambient\"")
    for index, shape in enumerate(scene.objects):
        if isinstance(shape, Plane) and scene.materials[shape.material].emits:
            return (f"objects[{index}].material", f"{why}, and an emitter lights the scene by its area, which an infinite "
                                                  f"plane does not bound: make the emitter a sphere or a mesh (e.g. a quad)")
        if isinstance(shape, Mesh) and shape.shading == "gouraud":
            return (f"objects[{index}].shading", f"{why}, shading each point it meets, and gouraud shades only at the "
                                                 f"vertices: use phong or flat")
    return None


def emitting_plane(scene: Scene) -> tuple[str, str] | None:
    """(key, why) where an emitting plane would light the scene (render.light_samples > 0), which it cannot: an
    emitter lights by its area, and an infinite plane does not bound it (None: no such plane)."""
    if not scene.render.light_samples:
        return None
    for index, shape in enumerate(scene.objects):
        if isinstance(shape, Plane) and scene.materials[shape.material].emits:
            return (f"objects[{index}].material", f"an emitter lights the scene by its area (render.light_samples = "
                                                  f"{scene.render.light_samples}), which an infinite plane does not bound: "
                                                  f"make the emitter a sphere or a mesh (e.g. a quad), or set "
                                                  f"render.light_samples = 0 to keep emitters seen but not lighting")
    return None


class _Parser:
    """Walks the scene mapping, keeping the key path for error messages."""

    def __init__(self, source: str, base_dir: Path | None) -> None:
        self.source, self.base_dir = source, base_dir

    def fail(self, key: str, message: str) -> SceneError:
        return SceneError(self.source, key, message)

    # ------------------------------------------------------------ values ---

    def table(self, value: Any, key: str, rules: list[Rule]) -> Mapping[str, Any]:
        if not isinstance(value, Mapping):
            raise self.fail(key, f"expected a table, got {type(value).__name__}")
        allowed = list(dict.fromkeys(r.key for r in rules))
        for name in value:
            if name not in allowed:
                close = difflib.get_close_matches(str(name), allowed, n=1)
                hint = f"; did you mean '{close[0]}'?" if close else f"; allowed: {', '.join(allowed)}"
                raise self.fail(f"{key}.{name}" if key else str(name), f"unknown key{hint}")
        return value

    def value(self, table: Mapping[str, Any], declared: Rule, key: str) -> Any:
        """The value of ``declared.key`` in ``table`` (or its default), checked by its rule."""
        path = f"{key}.{declared.key}"
        raw = table.get(declared.key, declared.default)
        if raw is REQUIRED:
            raise self.fail(path, f"required {declared.kind} is missing")
        if raw is None and declared.default is None:
            return None
        if declared.scalar:
            try:
                return declared.check(raw)
            except RuleError as error:
                raise self.fail(path, error.message) from None
        parse = {"spectrum": self.spectrum, "range": self.spectral_range, "attenuation": self.attenuation,
                 "ior": self.ior}[declared.kind]
        return parse(raw, path)

    def build(self, cls: type, table: Mapping[str, Any], key: str, **given: Any) -> Any:
        """An instance of ``cls`` from its ruled fields in ``table`` (``given`` fills the others)."""
        values = {name: self.value(table, r, key) for name, r in field_rules(cls).items() if name not in given}
        try:
            return cls(**values, **given)
        except RuleError as error:
            raise self.fail(f"{key}.{error.key}", error.message) from None
        except ValueError as error:
            raise self.fail(key, str(error)) from None

    def spectrum(self, value: Any, key: str) -> Spectrum:
        try:
            if isinstance(value, str):
                return spectrum(value, self.base_dir)
            if isinstance(value, Mapping) and "rgb" in value:
                rgb = self.table(value, key, [Rule("rgb", "list")])["rgb"]
                channels = self.number_list(rgb, f"{key}.rgb")
                if len(channels) != 3 or not all(0.0 <= c <= 1.0 for c in channels):
                    raise self.fail(f"{key}.rgb", f"expected three linear sRGB values in [0, 1], got {rgb!r}")
                return srgb_to_reflectance(channels)
            if isinstance(value, Mapping):
                inline = self.table(value, key, [Rule("wavelengths", "list"), Rule("values", "list")])
                if "wavelengths" not in inline or "values" not in inline:
                    raise self.fail(key, "an inline spectrum needs both 'wavelengths' and 'values'")
                return Spectrum(
                    self.number_list(inline["wavelengths"], f"{key}.wavelengths"),
                    self.number_list(inline["values"], f"{key}.values"),
                    name=f"inline {key}",
                )
        except SpectrumError as error:
            raise self.fail(key, str(error)) from None
        raise self.fail(key, f"expected a spectrum name such as 'illuminant:D65' or {{wavelengths, values}}, got {value!r}")

    def reflectance(self, value: Any, key: str) -> Spectrum:
        """A checker square's spectrum, each sample in [0, 1]."""
        square = self.spectrum(value, key)
        try:
            EXTRA_KEYS["checker"].check_samples(square.values, square.wavelengths, "sample")
        except RuleError as error:
            raise self.fail(key, error.message) from None
        return square

    def number_list(self, value: Any, key: str) -> list[float]:
        if not isinstance(value, (list, tuple)) or any(isinstance(v, bool) or not isinstance(v, (int, float)) for v in value):
            raise self.fail(key, "expected a list of numbers")
        return [float(v) for v in value]

    def spectral_range(self, value: Any, key: str) -> tuple[float, float]:
        if (not isinstance(value, (list, tuple)) or len(value) != 2
                or any(isinstance(v, bool) or not isinstance(v, (int, float)) for v in value)
                or not REFERENCE_GRID.start_nm <= value[0] <= value[1] <= REFERENCE_GRID.stop_nm):
            raise self.fail(key, f"expected [start, stop] nm within 360–830, got {value!r}")
        return float(value[0]), float(value[1])

    # ---------------------------------------------------------- sections ---

    def scene(self, data: Mapping[str, Any]) -> Scene:
        top = self.table(data, "", [Rule(name, "table") for name in ("render", "camera", "ambient", "background", "lights",
                                                                      "materials", "objects")])
        materials = self.materials(top.get("materials", []))
        lights = self.lights(top.get("lights", []))
        objects = self.objects(top.get("objects", []), {m.name: index for index, m in enumerate(materials)},
                               {m.name: m.texture is not None for m in materials})
        render = self.build(RenderSettings, self.table(top.get("render", {}), "render", SECTIONS["render"]), "render")
        ambient = self.build(AmbientLight, self.table(top.get("ambient", {}), "ambient", SECTIONS["ambient"]), "ambient")
        camera = self.build(Camera, self.table(top.get("camera", {}), "camera", SECTIONS["camera"]), "camera")
        background = self.build(Background, self.table(top.get("background", {}), "background", SECTIONS["background"]),
                                "background")
        scene = Scene(render, camera, ambient, lights, materials, objects, self.source, background)
        if scene.recursive:
            scene = replace(scene, objects=self.recursive_objects(scene))
        if scene.render.indirect != "ambient" and (refusal := path_refusal(scene)):
            raise self.fail(*refusal)
        if refusal := emitting_plane(scene):
            raise self.fail(*refusal)
        if not scene.white().integral() > 0.0:
            raise self.fail("render.white", "the scene has no white to normalise by: give render.white, a light or an "
                                            "ambient with intensity > 0")
        return scene

    def recursive_objects(self, scene: Scene) -> tuple[Sphere | Plane | Mesh, ...]:
        """The objects as recursion needs them: no Gouraud shading; a dielectric mesh closed, and wound
        so that its triangles' normals point out of it (the ray caster tells entering from leaving by them)."""
        objects = list(scene.objects)
        for index, shape in enumerate(objects):
            if not isinstance(shape, Mesh):
                continue
            if shape.shading == "gouraud":
                raise self.fail(f"objects[{index}].shading", "gouraud shades at the vertices, which a scene with mirrors, "
                                                             "dielectrics, emitters or a background does not: use phong or flat")
            material = scene.materials[shape.material]
            if material.k_t > 0.0 and not _closed(shape.vertices, shape.triangles):
                raise self.fail(f"objects[{index}].path", f"{shape.name or 'the mesh'} is not closed, so it has no inside for "
                                                          f"the dielectric of material '{material.name}' (k_t > 0): every "
                                                          f"edge must belong to exactly two triangles")
            if material.k_t > 0.0 and _signed_volume(shape.vertices, shape.triangles) < 0.0:
                objects[index] = replace(shape, triangles=np.ascontiguousarray(shape.triangles[:, ::-1]))
        return tuple(objects)

    def items(self, value: Any, key: str) -> list[Any]:
        if not isinstance(value, list):
            raise self.fail(key, f"expected a list of tables ([[{key}]]), got {type(value).__name__}")
        return value

    def lights(self, value: Any) -> tuple[PointLight | DirectionalLight, ...]:
        lights: list[PointLight | DirectionalLight] = []
        for index, item in enumerate(self.items(value, "lights")):
            key = f"lights[{index}]"
            table = self.table(item, key, SECTIONS["lights"])
            kind = self.value(table, EXTRA_KEYS["light type"], key)
            cls = PointLight if kind == "point" else DirectionalLight
            others = {r.key for r in SECTIONS["lights"]} - {r.key for r in field_rules(cls).values()} - {"type"}
            for name in sorted(others & set(table)):
                raise self.fail(f"{key}.{name}", f"a {kind} light takes no {name}"
                                + (" (it is infinitely far away)" if kind == "directional" else ""))
            lights.append(self.build(cls, table, key))
        return tuple(lights)

    def attenuation(self, value: Any, key: str) -> Attenuation:
        if isinstance(value, str):
            value = {"model": value}
        table = self.table(value, key, SECTIONS["lights.attenuation"])
        rules = field_rules(Attenuation)
        model = self.value(table, rules["model"], key)
        expected = {"none": (), "inverse_square": (), "offset": ("c",), "foley": ("c1", "c2", "c3")}[model]
        for name in table:
            if name != "model" and name not in expected:
                raise self.fail(f"{key}.{name}", f"'{model}' attenuation takes {', '.join(expected) or 'no constants'}")
        if model == "offset":
            return Attenuation(model, c1=self.value(table, EXTRA_KEYS["offset constant"], key))
        constants = {name: self.value(table, rules[name], key) for name in expected}
        if model == "foley" and not any(constants.values()):
            raise self.fail(key, "foley attenuation needs at least one of c1, c2, c3 > 0")
        return Attenuation(model, **constants)

    def materials(self, value: Any) -> tuple[PhongMaterial, ...]:
        materials: list[PhongMaterial] = []
        seen: set[str] = set()
        for index, item in enumerate(self.items(value, "materials")):
            key = f"materials[{index}]"
            table = self.table(item, key, SECTIONS["materials"])
            name = self.value(table, field_rules(PhongMaterial)["name"], key)
            if name in seen:
                raise self.fail(f"{key}.name", f"material '{name}' is defined twice")
            seen.add(name)
            specular, ior = self.specular(table.get("specular", "constant"), f"{key}.specular")
            diffuse = table.get("diffuse")
            if isinstance(diffuse, Mapping) and ("texture" in diffuse or "checker" in diffuse):
                texture = self.texture(diffuse, f"{key}.diffuse")
                materials.append(self.build(PhongMaterial, table, key, specular=specular, ior=ior, texture=texture,
                                            diffuse=_NO_DIFFUSE))
            else:
                materials.append(self.build(PhongMaterial, table, key, specular=specular, ior=ior))
        return tuple(materials)

    def texture(self, value: Mapping[str, Any], key: str) -> Texture:
        table = self.table(value, key, SECTIONS["materials.diffuse"])
        if ("texture" in table) == ("checker" in table):
            raise self.fail(key, "give either texture = \"file\" or checker = [A, B], not both")
        if "texture" in table:
            if "scale" in table:
                raise self.fail(f"{key}.scale", "scale belongs to a checker (an image's size is set by the object's texture "
                                                "coordinates, e.g. a plane's texture_scale)")
            name = self.value(table, EXTRA_KEYS["texture"], key)
            path = Path(name).expanduser()
            if not path.is_absolute():
                path = (self.base_dir or Path.cwd()) / path
            try:
                path = path.resolve()
                return _texture_file(path, path.stat().st_mtime_ns if path.is_file() else None)
            except TextureError as error:
                raise self.fail(f"{key}.texture", str(error)) from None
        squares = table["checker"]
        if not isinstance(squares, list) or len(squares) != 2:
            raise self.fail(f"{key}.checker", f"expected two spectra [A, B], got {squares!r}")
        first, second = (self.reflectance(item, f"{key}.checker[{i}]") for i, item in enumerate(squares))
        try:
            return checker_texture(first, second, self.value(table, EXTRA_KEYS["checker scale"], key))
        except TextureError as error:
            raise self.fail(f"{key}.checker", str(error)) from None

    def specular(self, value: Any, key: str) -> tuple[str, RefractiveIndex | None]:
        if value == "constant":
            return "constant", None
        if value == "schlick":
            return "schlick", RefractiveIndex.constant(DEFAULT_SCHLICK_IOR)
        if not isinstance(value, Mapping):
            raise self.fail(key, f"expected 'constant', 'schlick' or {{ fresnel = …, ior = … }}, got {value!r}")
        table = self.table(value, key, SECTIONS["materials.specular"])
        mode = self.value(table, EXTRA_KEYS["fresnel"], key)
        ior = self.value(table, EXTRA_KEYS["ior"], key)
        if mode == "dielectric" and not ior.is_dielectric:
            raise self.fail(f"{key}.ior", f"{ior.name or 'this IOR'} has k > 0: use fresnel = \"conductor\"")
        return mode, ior

    def ior(self, value: Any, key: str) -> RefractiveIndex:
        try:
            if isinstance(value, str):
                ior = refractive_index(value)
            elif isinstance(value, (int, float)) and not isinstance(value, bool):
                positive = Rule("ior", "number", low=0.0, low_open=True)
                try:
                    ior = RefractiveIndex.constant(positive.check(value))
                except RuleError as error:
                    raise self.fail(key, error.message) from None
            elif isinstance(value, Mapping) and "cauchy" in value:
                self.table(value, key, [Rule("cauchy", "list")])
                coefficients = tuple(self.number_list(value["cauchy"], f"{key}.cauchy"))
                if not coefficients:
                    raise self.fail(f"{key}.cauchy", "expected [A, B, …] with λ in µm")
                ior = RefractiveIndex.from_dispersion(cauchy(coefficients), f"cauchy{list(coefficients)}")
            elif isinstance(value, Mapping):
                table = self.table(value, key, [Rule(name, "list") for name in ("wavelengths", "n", "k")])
                for name in ("wavelengths", "n"):
                    if name not in table:
                        raise self.fail(f"{key}.{name}", "required in an inline IOR")
                wavelengths = self.number_list(table["wavelengths"], f"{key}.wavelengths")
                k = self.number_list(table["k"], f"{key}.k") if "k" in table else [0.0] * len(wavelengths)
                ior = RefractiveIndex(wavelengths, self.number_list(table["n"], f"{key}.n"), k, name=f"inline {key}")
            else:
                raise self.fail(key, f"expected a name, a number, {{wavelengths, n, k}} or {{cauchy = [...]}}, got {value!r}")
            ior.on_grid()
        except SpectrumError as error:
            raise self.fail(key, str(error)) from None
        return ior

    def objects(self, value: Any, materials: Mapping[str, int], textured: Mapping[str, bool]) -> tuple[Sphere | Plane | Mesh, ...]:
        objects: list[Sphere | Plane | Mesh] = []
        for index, item in enumerate(self.items(value, "objects")):
            key = f"objects[{index}]"
            if not isinstance(item, Mapping):
                raise self.fail(key, f"expected a table, got {type(item).__name__}")
            kind = self.value(item, EXTRA_KEYS["object type"], key)
            own = _SHAPE_KEYS[kind]
            table = self.table(item, key, [EXTRA_KEYS["object type"], EXTRA_KEYS["object material"], *own])
            material = table.get("material")
            if material not in materials:
                close = difflib.get_close_matches(str(material), list(materials), n=3)
                hint = f"; closest: {', '.join(close)}" if close else f"; defined: {', '.join(materials) or 'none'}"
                raise self.fail(f"{key}.material", f"no material named {material!r}{hint}")
            if kind == "mesh":
                mesh = self.mesh(table, key, materials[material])
                if textured[material] and not len(mesh.uv):
                    raise self.fail(f"{key}.path", f"{mesh.name} has no texture coordinates, which the texture of material "
                                                   f"'{material}' needs")
                if textured[material] and mesh.shading == "gouraud":
                    raise self.fail(f"{key}.shading", f"gouraud shades at the vertices, so it cannot show the texture of "
                                                      f"material '{material}' across a face: use phong or flat")
                objects.append(mesh)
            else:
                objects.append(self.build(Sphere if kind == "sphere" else Plane, table, key, material=materials[material]))
        return tuple(objects)

    def mesh(self, table: Mapping[str, Any], key: str, material: int) -> Mesh:
        path = self.value(table, EXTRA_KEYS["mesh path"], key)
        resolved = Path(path).expanduser()
        if not resolved.is_absolute():
            resolved = (self.base_dir or Path.cwd()) / resolved
        transform = self.build(Transform, table, key)
        shading = self.value(table, field_rules(Mesh)["shading"], key)
        try:
            mesh = load_mesh(resolved, material, shading, self.value(table, EXTRA_KEYS["mesh smooth"], key), transform)
        except MeshError as error:
            raise self.fail(f"{key}.path", str(error)) from None
        reach = float(np.abs(mesh.vertices).max(initial=0.0))
        if reach > SCENE_EXTENT:
            raise self.fail(key, f"{mesh.name or 'the mesh'} reaches {reach:g} from the origin once scaled and moved: its "
                                 f"vertices must lie within ±{SCENE_EXTENT:g} (the scale the ray tests resolve)")
        return mesh
