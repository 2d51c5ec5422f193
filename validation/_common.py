"""Shared pieces of the validation checks: the result record, the renderer hook, scene builders."""

from __future__ import annotations

import json
import sys
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

import spectral_phong as sp

Renderer = Callable[[sp.Scene], np.ndarray]


def reference_renderer(scene: sp.Scene) -> np.ndarray:
    """The renderer under validation: (H, W, 3) XYZ of the reference method."""
    return sp.render(scene, "reference", spectral=False).xyz


def rendered_with_bound(scene: sp.Scene, renderer: Renderer) -> tuple[np.ndarray, float]:
    """``renderer``'s XYZ of a recursive scene and the truncation bound the reference render states for it."""
    result = sp.render(scene, "reference", spectral=False)
    return (result.xyz if renderer is reference_renderer else renderer(scene)), result.truncation_bound


@dataclass
class CheckResult:
    """One property: the measured error, its tolerance (with the reason), and the verdict."""

    name: str
    measured: float | None
    tolerance: float
    passed: bool | None
    seconds: float
    reason: str
    detail: str = ""
    skipped: str | None = None

    def as_json(self) -> dict[str, Any]:
        return asdict(self)


def timed_check(name: str, tolerance: float, reason: str, measure: Callable[[], tuple[float, str]]) -> CheckResult:
    """Run ``measure`` → (error, detail) and compare with ``tolerance``."""
    started = time.perf_counter()
    error, detail = measure()
    return CheckResult(name, float(error), tolerance, bool(error <= tolerance), time.perf_counter() - started, reason, detail)


def cli(*runs: Callable[..., CheckResult]) -> None:
    """``python -m spectral_phong.validation.<check> [--quick]``: print each result as JSON, exit 1 if any fails."""
    results = [run(quick="--quick" in sys.argv[1:]) for run in runs]
    print(json.dumps([result.as_json() for result in results], indent=2))
    sys.exit(0 if all(result.passed is not False for result in results) else 1)


def relative_error(measured: np.ndarray, expected: np.ndarray) -> float:
    return float(np.max(np.abs(np.asarray(measured) - expected)) / np.max(np.abs(expected)))


def plane_scene(lights: list[dict[str, Any]], camera: dict[str, Any], material: dict[str, Any] | None = None,
                ambient: float = 0.0, size: int = 4, extra_objects: list[dict[str, Any]] | None = None,
                extra_materials: list[dict[str, Any]] | None = None, white: str = "illuminant:D65") -> sp.Scene:
    """The plane z = 0 (normal +z) of a white Lambertian, under ``lights``, seen by ``camera``."""
    base = {"name": "patch", "diffuse": "constant:1", "k_a": 1.0, "k_d": 1.0, "k_s": 0.0, "n": 10}
    return sp.Scene.from_dict({
        "render": {"width": size, "height": size, "spectral_step": 0, "white": white},
        "camera": camera,
        "ambient": {"spectrum": "illuminant:D65", "intensity": ambient},
        "lights": lights,
        "materials": [base | (material or {}), *(extra_materials or [])],
        "objects": [{"type": "plane", "point": [0, 0, 0], "normal": [0, 0, 1], "material": "patch"}, *(extra_objects or [])],
    }, source="validation")


def view_camera(direction: np.ndarray, distance: float = 5.0, orthographic: bool = True) -> dict[str, Any]:
    """A camera at ``distance`` along unit ``direction`` from the origin, looking at it."""
    direction = np.asarray(direction, dtype=float)
    up = [0.0, 1.0, 0.0] if abs(direction[1]) < 0.9 else [1.0, 0.0, 0.0]
    camera = {"position": list(distance * direction), "look_at": [0, 0, 0], "up": up}
    if orthographic:
        return camera | {"type": "orthographic", "height": 0.2}
    return camera | {"type": "perspective", "fov": 2.0}


def directional(theta_deg: float, phi_deg: float = 0.0, spectrum: str = "illuminant:D65", intensity: float = 1.0) -> dict[str, Any]:
    t, p = np.radians(theta_deg), np.radians(phi_deg)
    return {"type": "directional", "direction": [np.sin(t) * np.cos(p), np.sin(t) * np.sin(p), np.cos(t)],
            "spectrum": spectrum, "intensity": intensity}


def unit(theta_deg: float, phi_deg: float = 0.0) -> np.ndarray:
    t, p = np.radians(theta_deg), np.radians(phi_deg)
    return np.array([np.sin(t) * np.cos(p), np.sin(t) * np.sin(p), np.cos(t)])


def path_methods(scene: sp.Scene) -> list[str]:
    """The methods that trace ``scene``'s paths (every registered one but auto and those that refuse it)."""
    from spectral_phong.methods import METHODS

    return [name for name, method in METHODS.items() if not method.refusal(scene)]


def exact_methods(scene: sp.Scene) -> list[str]:
    """The methods exact on ``scene`` by construction (the registry's exact_on)."""
    from spectral_phong.methods import METHODS

    return [name for name, method in METHODS.items() if method.exact_on(scene) is not None]


def path_mean(result: sp.RenderResult, mask: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The mean XYZ of a path-traced render's pixels (those of ``mask``) and its standard error: the pixels' own
    standard errors combined, each pixel an independent estimate."""
    xyz, error = result.xyz.reshape(-1, 3), result.standard_error.reshape(-1, 3)
    if mask is not None:
        xyz, error = xyz[mask.reshape(-1)], error[mask.reshape(-1)]
    return xyz.mean(axis=0), np.sqrt((error**2).sum(axis=0)) / len(xyz)


def scene_xyz(values: np.ndarray, white: str = "illuminant:D65") -> np.ndarray:
    """XYZ of a spectrum on the 1 nm grid, relative to ``white``'s Y, as renders state it."""
    return sp.spectral_to_xyz(values, sp.REFERENCE_GRID.wavelengths, white=sp.spectrum(white).on_grid())
