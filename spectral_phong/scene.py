"""Scenes: parse and validate TOML, JSON or dict scene descriptions (DESIGN.md, "Scene file").

Every problem raises ``SceneError`` naming the source, the key path (for example
``lights[1].intensity``) and what was expected. Unknown keys are errors too, so a
typo is never silently ignored.
"""

from __future__ import annotations

import difflib
import json
import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ._types import FloatArray
from .colorimetry import OBSERVERS, integration_weights
from .geometry import SHADING_MODELS, Camera, Mesh, Plane, Sphere, TriangleSoup, triangle_soup
from .fresnel import DEFAULT_SCHLICK_IOR, RefractiveIndex, cauchy, refractive_index
from .illumination import (
    ATTENUATION_MODELS,
    LOBE_MODELS,
    AmbientLight,
    Attenuation,
    DirectionalLight,
    PhongMaterial,
    PointLight,
)
from .grid import REFERENCE_GRID
from .mesh import MeshError, Transform, load_mesh
from .methods import METHOD_NAMES
from .spectra import Spectrum, SpectrumError, spectrum, srgb_to_reflectance

__all__ = [
    "RenderSettings",
    "Scene",
    "SceneError",
    "builtin_scene_names",
    "builtin_scene_path",
    "load_scene",
]

_MAX_PIXELS_PER_SIDE = 16384
_BUILTIN_DIR = Path(__file__).resolve().parent / "scenes"
_MISSING = object()


class SceneError(ValueError):
    """A scene that cannot be rendered: ``source: key.path: what was expected``."""

    def __init__(self, source: str, key: str, message: str) -> None:
        self.source, self.key, self.message = source, key, message
        super().__init__(f"{source}: {key}: {message}" if key else f"{source}: {message}")


@dataclass(frozen=True)
class RenderSettings:
    """The ``[render]`` table; spectral output is box-averaged on ``spectral_range_nm`` every ``spectral_step_nm``."""

    width: int = 512
    height: int = 512
    method: str = "auto"
    tolerance: float = 0.1
    white: Spectrum | None = None
    observer: str = OBSERVERS[0]
    samples_per_pixel: int = 1
    adapt: bool = False
    spectral_step_nm: float = 10.0
    spectral_range_nm: tuple[float, float] = (380.0, 780.0)
    step_nm: float = 5.0
    samples: int = 8
    seed: int = 0


@dataclass(frozen=True)
class Scene:
    render: RenderSettings
    camera: Camera
    ambient: AmbientLight
    lights: tuple[PointLight | DirectionalLight, ...]
    materials: tuple[PhongMaterial, ...]
    objects: tuple[Sphere | Plane | Mesh, ...]
    source: str = "<dict>"

    @property
    def triangle_soup(self) -> TriangleSoup:
        """The scene's meshes in one array set with their BVH (built on first use, then shared)."""
        return triangle_soup(self.objects)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], source: str = "<dict>", base_dir: str | Path | None = None) -> Scene:
        """Build a scene from the keys of DESIGN.md; ``base_dir`` resolves relative ``csv:`` paths."""
        return _Parser(source, Path(base_dir) if base_dir is not None else None).scene(data)

    def white(self) -> Spectrum:
        """The normalising white: render.white, else the first light (× intensity), else the ambient."""
        if self.render.white is not None:
            return self.render.white
        if self.lights:
            return self.lights[0].spectrum.scaled(self.lights[0].intensity)
        return self.ambient.spectrum.scaled(self.ambient.intensity)

    def white_xyz(self) -> FloatArray:
        """(3,) XYZ of the white (Y = 1 by construction): the white point of every ΔE and adaptation."""
        white = self.white().on_grid(REFERENCE_GRID)
        return white @ integration_weights(REFERENCE_GRID, self.render.observer, white)


def load_scene(path: str | Path) -> Scene:
    """Read a scene from a .toml or .json file."""
    path = Path(path)
    source = str(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise SceneError(source, "", "file not found") from None
    except (OSError, UnicodeDecodeError) as error:
        raise SceneError(source, "", f"cannot read the file ({error})") from None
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
    return Scene.from_dict(data, source, path.parent)


def builtin_scene_names() -> list[str]:
    return sorted(p.stem for p in _BUILTIN_DIR.glob("*.toml"))


def builtin_scene_path(name: str) -> Path:
    path = _BUILTIN_DIR / f"{name}.toml"
    if not path.is_file():
        close = difflib.get_close_matches(name, builtin_scene_names(), n=3)
        hint = f"; closest: {', '.join(close)}" if close else f"; built-in scenes: {', '.join(builtin_scene_names())}"
        raise SceneError("--scene", "", f"no built-in scene '{name}'{hint}")
    return path


class _Parser:
    """Walks the scene mapping, keeping the key path for error messages."""

    def __init__(self, source: str, base_dir: Path | None) -> None:
        self.source, self.base_dir = source, base_dir

    def fail(self, key: str, message: str) -> SceneError:
        return SceneError(self.source, key, message)

    # ------------------------------------------------------------ values ---

    def table(self, value: Any, key: str, allowed: tuple[str, ...]) -> Mapping[str, Any]:
        if not isinstance(value, Mapping):
            raise self.fail(key, f"expected a table, got {type(value).__name__}")
        for name in value:
            if name not in allowed:
                close = difflib.get_close_matches(str(name), allowed, n=1)
                hint = f"; did you mean '{close[0]}'?" if close else f"; allowed: {', '.join(allowed)}"
                raise self.fail(f"{key}.{name}" if key else str(name), f"unknown key{hint}")
        return value

    def number(self, table: Mapping[str, Any], name: str, key: str, default: Any = _MISSING,
               low: float = -math.inf, high: float = math.inf, low_open: bool = False) -> float:
        path = f"{key}.{name}" if key else name
        value = table.get(name, default)
        if value is _MISSING:
            raise self.fail(path, "required number is missing")
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise self.fail(path, f"expected a number, got {value!r}")
        value = float(value)
        if not math.isfinite(value):
            raise self.fail(path, f"expected a finite number, got {value}")
        if value < low or (low_open and value == low) or value > high:
            lower = "(" if low_open else "["
            raise self.fail(path, f"expected a number in {lower}{low:g}, {high:g}], got {value:g}")
        return value

    def integer(self, table: Mapping[str, Any], name: str, key: str, default: int, low: int, high: int) -> int:
        path = f"{key}.{name}"
        value = table.get(name, default)
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.fail(path, f"expected an integer, got {value!r}")
        if not low <= value <= high:
            raise self.fail(path, f"expected an integer in [{low}, {high}], got {value}")
        return value

    def boolean(self, table: Mapping[str, Any], name: str, key: str, default: bool) -> bool:
        value = table.get(name, default)
        if not isinstance(value, bool):
            raise self.fail(f"{key}.{name}", f"expected true or false, got {value!r}")
        return value

    def choice(self, table: Mapping[str, Any], name: str, key: str, default: str, choices: tuple[str, ...]) -> str:
        value = table.get(name, default)
        if value not in choices:
            raise self.fail(f"{key}.{name}", f"expected one of {', '.join(repr(c) for c in choices)}, got {value!r}")
        return str(value)

    def vector(self, table: Mapping[str, Any], name: str, key: str, default: Any = _MISSING,
               nonzero: bool = False) -> tuple[float, float, float]:
        path = f"{key}.{name}"
        value = table.get(name, default)
        if value is _MISSING:
            raise self.fail(path, "required [x, y, z] is missing")
        if (not isinstance(value, (list, tuple)) or len(value) != 3
                or any(isinstance(v, bool) or not isinstance(v, (int, float)) for v in value)):
            raise self.fail(path, f"expected three numbers [x, y, z], got {value!r}")
        vector = tuple(float(v) for v in value)
        if not all(math.isfinite(v) for v in vector):
            raise self.fail(path, f"expected finite numbers, got {list(vector)}")
        if nonzero and not any(vector):
            raise self.fail(path, "expected a non-zero vector, got [0, 0, 0]")
        return vector  # type: ignore[return-value]

    def spectrum(self, value: Any, key: str) -> Spectrum:
        try:
            if isinstance(value, str):
                return spectrum(value, self.base_dir)
            if isinstance(value, Mapping) and "rgb" in value:
                rgb = self.table(value, key, ("rgb",))["rgb"]
                channels = self.number_list(rgb, f"{key}.rgb")
                if len(channels) != 3 or not all(0.0 <= c <= 1.0 for c in channels):
                    raise self.fail(f"{key}.rgb", f"expected three linear sRGB values in [0, 1], got {rgb!r}")
                return srgb_to_reflectance(channels)
            if isinstance(value, Mapping):
                inline = self.table(value, key, ("wavelengths", "values"))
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

    def number_list(self, value: Any, key: str) -> list[float]:
        if not isinstance(value, (list, tuple)) or any(isinstance(v, bool) or not isinstance(v, (int, float)) for v in value):
            raise self.fail(key, "expected a list of numbers")
        return [float(v) for v in value]

    # ---------------------------------------------------------- sections ---

    def scene(self, data: Mapping[str, Any]) -> Scene:
        top = self.table(data, "", ("render", "camera", "ambient", "lights", "materials", "objects"))
        materials = self.materials(top.get("materials", []))
        names = {m.name: index for index, m in enumerate(materials)}
        lights = self.lights(top.get("lights", []))
        objects = self.objects(top.get("objects", []), names)
        render = self.render(top.get("render", {}))
        ambient = self.ambient(top.get("ambient", {}))
        scene = Scene(render, self.camera(top.get("camera", {})), ambient, lights, materials, objects, self.source)
        white = scene.white()
        if not white.integral() > 0.0:
            raise self.fail("render.white", "the scene has no white to normalise by: give render.white, a light or an ambient with intensity > 0")
        return scene

    def render(self, value: Any) -> RenderSettings:
        key = "render"
        table = self.table(value, key, ("width", "height", "method", "tolerance", "white", "observer",
                                        "samples_per_pixel", "adapt", "spectral_step", "spectral_range",
                                        "step", "samples", "seed"))
        samples = self.integer(table, "samples_per_pixel", key, 1, 1, 256)
        if math.isqrt(samples) ** 2 != samples:
            raise self.fail(f"{key}.samples_per_pixel", f"expected a perfect square (1, 4, 9, 16, …: a k×k grid per pixel), got {samples}")
        spectral_range = table.get("spectral_range", [380.0, 780.0])
        if (not isinstance(spectral_range, (list, tuple)) or len(spectral_range) != 2
                or any(isinstance(v, bool) or not isinstance(v, (int, float)) for v in spectral_range)
                or not 360.0 <= spectral_range[0] <= spectral_range[1] <= 830.0):
            raise self.fail(f"{key}.spectral_range", f"expected [start, stop] nm within 360–830, got {spectral_range!r}")
        return RenderSettings(
            width=self.integer(table, "width", key, 512, 1, _MAX_PIXELS_PER_SIDE),
            height=self.integer(table, "height", key, 512, 1, _MAX_PIXELS_PER_SIDE),
            method=self.choice(table, "method", key, "auto", METHOD_NAMES),
            tolerance=self.number(table, "tolerance", key, 0.1, low=0.0, low_open=True),
            white=self.spectrum(table["white"], f"{key}.white") if "white" in table else None,
            observer=self.choice(table, "observer", key, OBSERVERS[0], OBSERVERS),
            samples_per_pixel=samples,
            adapt=self.boolean(table, "adapt", key, False),
            spectral_step_nm=self.number(table, "spectral_step", key, 10.0, low=0.0, high=470.0),
            spectral_range_nm=(float(spectral_range[0]), float(spectral_range[1])),
            step_nm=self.number(table, "step", key, 5.0, low=1.0, high=100.0),
            samples=self.integer(table, "samples", key, 8, 1, 471),
            seed=self.integer(table, "seed", key, 0, 0, 2**63 - 1),
        )

    def camera(self, value: Any) -> Camera:
        key = "camera"
        table = self.table(value, key, ("type", "position", "look_at", "up", "fov", "height"))
        kind = self.choice(table, "type", key, "perspective", ("perspective", "orthographic"))
        try:
            return Camera(
                position=self.vector(table, "position", key, [0.0, 0.0, 6.0]),
                look_at=self.vector(table, "look_at", key, [0.0, 0.0, 0.0]),
                up=self.vector(table, "up", key, [0.0, 1.0, 0.0], nonzero=True),
                type=kind,
                fov_deg=self.number(table, "fov", key, 40.0, low=0.0, high=179.9, low_open=True),
                height=self.number(table, "height", key, 2.0, low=0.0, low_open=True),
            )
        except ValueError as error:
            if isinstance(error, SceneError):
                raise
            raise self.fail(key, str(error)) from None

    def ambient(self, value: Any) -> AmbientLight:
        key = "ambient"
        table = self.table(value, key, ("spectrum", "intensity"))
        return AmbientLight(
            self.spectrum(table.get("spectrum", "illuminant:D65"), f"{key}.spectrum"),
            self.number(table, "intensity", key, 0.0, low=0.0),
        )

    def items(self, value: Any, key: str) -> list[Any]:
        if not isinstance(value, list):
            raise self.fail(key, f"expected a list of tables ([[{key}]]), got {type(value).__name__}")
        return value

    def lights(self, value: Any) -> tuple[PointLight | DirectionalLight, ...]:
        lights: list[PointLight | DirectionalLight] = []
        for index, item in enumerate(self.items(value, "lights")):
            key = f"lights[{index}]"
            table = self.table(item, key, ("type", "position", "direction", "spectrum", "intensity", "attenuation", "shadows"))
            kind = self.choice(table, "type", key, "point", ("point", "directional"))
            spd = self.spectrum(table.get("spectrum", "illuminant:D65"), f"{key}.spectrum")
            intensity = self.number(table, "intensity", key, 1.0, low=0.0)
            shadows = self.boolean(table, "shadows", key, True)
            if kind == "point":
                if "direction" in table:
                    raise self.fail(f"{key}.direction", "a point light has a position, not a direction")
                attenuation = self.attenuation(table.get("attenuation", "none"), f"{key}.attenuation")
                lights.append(PointLight(self.vector(table, "position", key), spd, intensity, attenuation, shadows))
            else:
                for name in ("position", "attenuation"):
                    if name in table:
                        raise self.fail(f"{key}.{name}", f"a directional light has no {name} (it is infinitely far away)")
                lights.append(DirectionalLight(self.vector(table, "direction", key, nonzero=True), spd, intensity, shadows))
        return tuple(lights)

    def attenuation(self, value: Any, key: str) -> Attenuation:
        if isinstance(value, str):
            value = {"model": value}
        table = self.table(value, key, ("model", "c", "c1", "c2", "c3"))
        model = self.choice(table, "model", key, "none", tuple(ATTENUATION_MODELS))
        expected = {"none": (), "inverse_square": (), "offset": ("c",), "foley": ("c1", "c2", "c3")}[model]
        for name in table:
            if name != "model" and name not in expected:
                raise self.fail(f"{key}.{name}", f"'{model}' attenuation takes {', '.join(expected) or 'no constants'}")
        if model == "offset":
            return Attenuation(model, c1=self.number(table, "c", key, 1.0, low=0.0))
        if model == "foley":
            c1, c2, c3 = (self.number(table, name, key, 0.0, low=0.0) for name in ("c1", "c2", "c3"))
            if c1 == c2 == c3 == 0.0:
                raise self.fail(key, "foley attenuation needs at least one of c1, c2, c3 > 0")
            return Attenuation(model, c1, c2, c3)
        return Attenuation(model)

    def materials(self, value: Any) -> tuple[PhongMaterial, ...]:
        materials: list[PhongMaterial] = []
        seen: set[str] = set()
        for index, item in enumerate(self.items(value, "materials")):
            key = f"materials[{index}]"
            table = self.table(item, key, ("name", "diffuse", "k_a", "k_d", "k_s", "n", "specular", "model", "diffuse_fresnel"))
            name = table.get("name")
            if not isinstance(name, str) or not name:
                raise self.fail(f"{key}.name", "expected a non-empty material name")
            if name in seen:
                raise self.fail(f"{key}.name", f"material '{name}' is defined twice")
            seen.add(name)
            specular, ior = self.specular(table.get("specular", "constant"), f"{key}.specular")
            diffuse_fresnel = self.boolean(table, "diffuse_fresnel", key, False)
            if diffuse_fresnel and specular not in ("schlick", "dielectric"):
                raise self.fail(f"{key}.diffuse_fresnel", "needs specular 'schlick' or { fresnel = \"dielectric\", ior = … }")
            materials.append(PhongMaterial(
                name=name,
                diffuse=self.spectrum(table.get("diffuse", "constant:0.8"), f"{key}.diffuse"),
                k_a=self.number(table, "k_a", key, 1.0, low=0.0, high=1.0),
                k_d=self.number(table, "k_d", key, 0.7, low=0.0, high=1.0),
                k_s=self.number(table, "k_s", key, 0.3, low=0.0, high=1.0),
                shininess=self.number(table, "n", key, 40.0, low=0.0),
                specular=specular,
                model=self.choice(table, "model", key, "classic", tuple(LOBE_MODELS)),
                ior=ior,
                diffuse_fresnel=diffuse_fresnel,
            ))
        return tuple(materials)

    def specular(self, value: Any, key: str) -> tuple[str, RefractiveIndex | None]:
        if value == "constant":
            return "constant", None
        if value == "schlick":
            return "schlick", RefractiveIndex.constant(DEFAULT_SCHLICK_IOR)
        if not isinstance(value, Mapping):
            raise self.fail(key, f"expected 'constant', 'schlick' or {{ fresnel = …, ior = … }}, got {value!r}")
        table = self.table(value, key, ("fresnel", "ior"))
        mode = self.choice(table, "fresnel", key, "dielectric", ("schlick", "dielectric", "conductor"))
        if "ior" not in table:
            raise self.fail(f"{key}.ior", "required: a library name (metal:Au, glass:BK7), a number, or inline data")
        ior = self.ior(table["ior"], f"{key}.ior")
        if mode == "dielectric" and not ior.is_dielectric:
            raise self.fail(f"{key}.ior", f"{ior.name or 'this IOR'} has k > 0: use fresnel = \"conductor\"")
        return mode, ior

    def ior(self, value: Any, key: str) -> RefractiveIndex:
        try:
            if isinstance(value, str):
                ior = refractive_index(value)
            elif isinstance(value, (int, float)) and not isinstance(value, bool):
                ior = RefractiveIndex.constant(self.number({"n": value}, "n", key, low=0.0, low_open=True))
            elif isinstance(value, Mapping) and "cauchy" in value:
                self.table(value, key, ("cauchy",))
                coefficients = tuple(self.number_list(value["cauchy"], f"{key}.cauchy"))
                if not coefficients:
                    raise self.fail(f"{key}.cauchy", "expected [A, B, …] with λ in µm")
                ior = RefractiveIndex.from_dispersion(cauchy(coefficients), f"cauchy{list(coefficients)}")
            elif isinstance(value, Mapping):
                table = self.table(value, key, ("wavelengths", "n", "k"))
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

    def objects(self, value: Any, materials: Mapping[str, int]) -> tuple[Sphere | Plane | Mesh, ...]:
        objects: list[Sphere | Plane | Mesh] = []
        shape_keys = {"sphere": ("center", "radius"), "plane": ("point", "normal"),
                      "mesh": ("path", "shading", "smooth", "translate", "rotate", "scale")}
        for index, item in enumerate(self.items(value, "objects")):
            key = f"objects[{index}]"
            if not isinstance(item, Mapping):
                raise self.fail(key, f"expected a table, got {type(item).__name__}")
            kind = self.choice(item, "type", key, "sphere", tuple(shape_keys))
            table = self.table(item, key, ("type", "material", *shape_keys[kind]))
            material = table.get("material")
            if material not in materials:
                close = difflib.get_close_matches(str(material), list(materials), n=3)
                hint = f"; closest: {', '.join(close)}" if close else f"; defined: {', '.join(materials) or 'none'}"
                raise self.fail(f"{key}.material", f"no material named {material!r}{hint}")
            if kind == "sphere":
                objects.append(Sphere(self.vector(table, "center", key),
                                      self.number(table, "radius", key, low=0.0, low_open=True), materials[material]))
            elif kind == "plane":
                objects.append(Plane(self.vector(table, "point", key),
                                     self.vector(table, "normal", key, nonzero=True), materials[material]))
            else:
                objects.append(self.mesh(table, key, materials[material]))
        return tuple(objects)

    def mesh(self, table: Mapping[str, Any], key: str, material: int) -> Mesh:
        path = table.get("path")
        if not isinstance(path, str) or not path:
            raise self.fail(f"{key}.path", "expected the path of a mesh file (PLY, OBJ, STL, VTK, …)")
        resolved = Path(path).expanduser()
        if not resolved.is_absolute():
            resolved = (self.base_dir or Path.cwd()) / resolved
        transform = Transform(
            translate=self.vector(table, "translate", key, [0.0, 0.0, 0.0]),
            rotate_deg=self.vector(table, "rotate", key, [0.0, 0.0, 0.0]),
            scale=self.number(table, "scale", key, 1.0, low=0.0, low_open=True),
        )
        try:
            return load_mesh(resolved, material, self.choice(table, "shading", key, "phong", tuple(SHADING_MODELS)),
                             self.boolean(table, "smooth", key, True), transform)
        except MeshError as error:
            raise self.fail(f"{key}.path", str(error)) from None
