"""Refractive indices and Fresnel reflectance for the specular weight W(θ, λ).

W(θ, λ) = k_s (``constant``), k_s F_schlick(θ, λ) (``schlick``), or k_s F(θ, λ) with F
the exact unpolarised Fresnel reflectance from air into a real (``dielectric``) or
complex (``conductor``) index n + ik; θ is the angle of incidence between L and N.

Library indices: ``metal:Au|Ag|Cu`` (Johnson & Christy 1972), ``metal:Al``
(McPeak et al. 2015), ``glass:BK7``, ``glass:fused-silica`` (Sellmeier). Tabulated
data is linear between samples and must cover the 360–830 nm reference grid;
dispersion formulas are sampled on it at 1 nm.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import lru_cache
from types import MappingProxyType
from typing import Any

import numpy as np

from ._jit import in_parallel
from ._kernels import fresnel as _fresnel
from ._types import FloatArray
from .grid import REFERENCE_GRID, WavelengthGrid
from .spectra import SpectrumError, data_file, load_spectrum

__all__ = [
    "FRESNEL_TABLE_ERROR",
    "RefractiveIndex",
    "fresnel_table",
    "fresnel_table_intervals",
    "fresnel_reflectance",
    "normal_incidence_reflectance",
    "refractive_index",
    "schlick_error",
    "schlick_reflectance",
]

METALS = ("Au", "Ag", "Cu", "Al")
DEFAULT_SCHLICK_IOR = 1.5  # a typical plastic or glass: F0 = 0.04


@dataclass(frozen=True, eq=False)
class RefractiveIndex:
    """A spectral complex refractive index n(λ) + i k(λ), linear between samples.

    Parameters
    ----------
    wavelengths : (N,) nm, strictly increasing, N ≥ 2.
    n, k : (N,) real part (> 0) and extinction coefficient (≥ 0).
    """

    wavelengths: FloatArray
    n: FloatArray
    k: FloatArray
    name: str = ""
    provenance: Mapping[str, str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        arrays = {name: np.array(getattr(self, name), dtype=np.float64) for name in ("wavelengths", "n", "k")}
        for name, values in arrays.items():
            if values.ndim != 1 or values.size != arrays["wavelengths"].size:
                raise SpectrumError(f"IOR {name} must be a list as long as the wavelengths")
            if not np.all(np.isfinite(values)):
                raise SpectrumError(f"IOR {name} must be finite (no NaN or inf)")
            values.setflags(write=False)
            object.__setattr__(self, name, values)
        if arrays["wavelengths"].size < 2:
            raise SpectrumError("an IOR needs at least two wavelengths")
        if np.any(np.diff(arrays["wavelengths"]) <= 0):
            raise SpectrumError("IOR wavelengths must be strictly increasing")
        if np.any(arrays["n"] <= 0):
            raise SpectrumError(f"IOR n must be > 0, got {arrays['n'].min():g}")
        if np.any(arrays["k"] < 0):
            raise SpectrumError(f"IOR k must be ≥ 0, got {arrays['k'].min():g}")
        object.__setattr__(self, "provenance", MappingProxyType(dict(self.provenance)))

    @property
    def is_dielectric(self) -> bool:
        return not np.any(self.k > 0)

    def on_grid(self, grid: WavelengthGrid = REFERENCE_GRID) -> tuple[FloatArray, FloatArray]:
        """(n, k) on ``grid``; an error where the data does not cover it (no extrapolation)."""
        if grid.start_nm < self.wavelengths[0] or grid.stop_nm > self.wavelengths[-1]:
            raise SpectrumError(
                f"IOR {self.name or '(inline)'} covers {self.wavelengths[0]:g}–{self.wavelengths[-1]:g} nm, "
                f"not the grid {grid.start_nm:g}–{grid.stop_nm:g} nm"
            )
        return (np.interp(grid.wavelengths, self.wavelengths, self.n), np.interp(grid.wavelengths, self.wavelengths, self.k))

    @classmethod
    def constant(cls, n: float, k: float = 0.0) -> RefractiveIndex:
        grid = REFERENCE_GRID
        return cls([grid.start_nm, grid.stop_nm], [n, n], [k, k], name=f"{n:g}+{k:g}i")

    @classmethod
    def from_dispersion(cls, n_of_um: Any, name: str, provenance: Mapping[str, str] | None = None) -> RefractiveIndex:
        """Sample n(λ) (λ in µm) on the reference grid at 1 nm; k = 0."""
        wavelengths = REFERENCE_GRID.wavelengths
        n = np.asarray(n_of_um(wavelengths / 1000.0), dtype=np.float64)
        return cls(wavelengths, n, np.zeros_like(n), name, provenance or {})


def sellmeier(b: tuple[float, float, float], c_um2: tuple[float, float, float]) -> Any:
    """n(λ) = √(1 + Σ B_i λ² / (λ² − C_i)), λ in µm [Malitson1965], eq. (1)."""

    def n_of_um(um: FloatArray) -> FloatArray:
        square = um * um
        return np.sqrt(1.0 + sum(bi * square / (square - ci) for bi, ci in zip(b, c_um2, strict=True)))

    return n_of_um


def cauchy(coefficients: tuple[float, ...]) -> Any:
    """n(λ) = A + B/λ² + C/λ⁴ + …, λ in µm."""

    def n_of_um(um: FloatArray) -> FloatArray:
        return sum(a * um ** (-2 * power) for power, a in enumerate(coefficients))

    return n_of_um


@lru_cache(maxsize=1)
def _glass_table() -> dict[str, tuple[tuple[float, float, float], tuple[float, float, float], dict[str, str]]]:
    path = data_file("glass_sellmeier.csv")
    lines = path.read_text(encoding="utf-8").splitlines()
    provenance = {k.strip(): v.strip() for k, v in (line[1:].split(":", 1) for line in lines if line.startswith("#"))}
    rows = [line.split(",") for line in lines if not line.startswith("#")][1:]
    return {row[0]: (tuple(map(float, row[1:4])), tuple(map(float, row[4:7])), provenance) for row in rows}  # type: ignore[misc]


def refractive_index(name: str) -> RefractiveIndex:
    """Look up ``metal:<Au|Ag|Cu|Al>`` or ``glass:<BK7|fused-silica>``."""
    return _library_index(name)


@lru_cache(maxsize=16)
def _library_index(name: str) -> RefractiveIndex:
    family, _, key = name.partition(":")
    if family == "metal":
        if key not in METALS:
            raise SpectrumError(f"unknown metal '{key}'; known: {', '.join(METALS)}")
        path = data_file(f"metal_{key}.csv")
        n, k = load_spectrum(path, "n"), load_spectrum(path, "k")
        return RefractiveIndex(n.wavelengths, n.values, k.values, name, n.provenance)
    if family == "glass":
        glasses = _glass_table()
        if key not in glasses:
            raise SpectrumError(f"unknown glass '{key}'; known: {', '.join(glasses)}")
        b, c, provenance = glasses[key]
        return RefractiveIndex.from_dispersion(sellmeier(b, c), name, provenance)
    raise SpectrumError(
        f"unknown refractive index '{name}'; use metal:<{'|'.join(METALS)}>, glass:<BK7|fused-silica>, a number or inline data"
    )


def normal_incidence_reflectance(n: Any, k: Any = 0.0) -> FloatArray:
    """F(0°) = ((n − 1)² + k²) / ((n + 1)² + k²) [BornWolf1999], §14.2."""
    n, k = np.asarray(n, dtype=np.float64), np.asarray(k, dtype=np.float64)
    return ((n - 1.0) ** 2 + k**2) / ((n + 1.0) ** 2 + k**2)


def fresnel_reflectance(cos_theta: Any, n: Any, k: Any = 0.0) -> FloatArray:
    """Exact unpolarised Fresnel reflectance from air into n + ik, broadcasting its arguments."""
    cos_theta, n, k = np.broadcast_arrays(*(np.asarray(a, dtype=np.float64) for a in (cos_theta, n, k)))
    out = np.empty(cos_theta.shape)
    in_parallel(_fresnel.fresnel_exact_array, *(np.ascontiguousarray(a).ravel() for a in (cos_theta, n, k)), out.reshape(-1))
    return out


def schlick_reflectance(cos_theta: Any, n: Any, k: Any = 0.0) -> FloatArray:
    """Schlick's approximation with F0 from n + ik, broadcasting its arguments."""
    f0 = normal_incidence_reflectance(n, k)
    cos_theta, f0 = np.broadcast_arrays(np.asarray(cos_theta, dtype=np.float64), f0)
    out = np.empty(cos_theta.shape)
    _fresnel.fresnel_schlick_array(np.ascontiguousarray(cos_theta).ravel(), np.ascontiguousarray(f0).ravel(), out.reshape(-1))
    return out


def schlick_error(ior: RefractiveIndex, grid: WavelengthGrid = REFERENCE_GRID, angles: int = 901) -> tuple[float, float, float]:
    """Largest |F_schlick − F_exact| of ``ior`` over 0–90° (``angles`` steps) and ``grid``.

    Returns
    -------
    (error, angle in degrees, wavelength in nm) of the worst case; the sign of the
    error is kept (positive: Schlick reflects too much).
    """
    n, k = ior.on_grid(grid)
    cosines = np.cos(np.radians(np.linspace(0.0, 90.0, angles)))[:, None]
    error = schlick_reflectance(cosines, n, k) - fresnel_reflectance(cosines, n, k)
    angle, wavelength = np.unravel_index(int(np.argmax(np.abs(error))), error.shape)
    return float(error[angle, wavelength]), float(np.degrees(np.arccos(cosines[angle, 0]))), float(grid.wavelengths[wavelength])


# Largest interpolation error in F of the exact-Fresnel tables: a highlight of Y ≈ 1 moves by at
# most 1e-4, ΔE2000 ≈ 0.005, a twentieth of auto's default tolerance.
FRESNEL_TABLE_ERROR = 1e-4
_COARSE_TABLE_INTERVALS = 64  # the table whose error sets the interval count of the final one


@lru_cache(maxsize=64)
def fresnel_table(n_bytes: bytes, k_bytes: bytes, intervals: int) -> tuple[FloatArray, float]:
    """(T, L) exact Fresnel reflectance at T = intervals + 1 uniform cos θ in [0, 1] for the IOR n + ik
    given by its bytes (cached: auto's probes and the render share it), and the table's error bound.

    Linear interpolation errs by h² F''/8 between samples, which the second differences give:
    max |Δ²F| / 8 undershoots the error at the midpoints by a few percent (the third derivative's
    share, checked densely on every library IOR by tests/test_methods.py), hence the margin of 1.1.
    """
    n, k = np.frombuffer(n_bytes), np.frombuffer(k_bytes)
    shape = (intervals + 1, n.size)
    table = np.empty(shape)
    cosines = np.linspace(0.0, 1.0, intervals + 1)[:, None]
    c, nn, kk = (np.ascontiguousarray(np.broadcast_to(a, shape)).ravel() for a in (cosines, n, k))
    in_parallel(_fresnel.fresnel_exact_array, c, nn, kk, table.reshape(-1))
    error = 1.1 * float(np.max(np.abs(table[2:] - 2.0 * table[1:-1] + table[:-2]))) / 8.0
    table.setflags(write=False)
    return table, error


def fresnel_table_intervals(ior_n: FloatArray, ior_k: FloatArray) -> int:
    """Uniform cos θ intervals for an exact-Fresnel table of every (n, k) row to FRESNEL_TABLE_ERROR:
    the error falls as 1/intervals², from that of a coarse table, checked on the table chosen."""
    intervals, worst = _COARSE_TABLE_INTERVALS, 0
    while True:
        errors = [fresnel_table(n.tobytes(), k.tobytes(), intervals)[1] for n, k in zip(ior_n, ior_k, strict=True)]
        worst = int(np.argmax(errors))
        if errors[worst] <= FRESNEL_TABLE_ERROR:
            return intervals
        intervals = math.ceil(intervals * 1.02 * math.sqrt(errors[worst] / FRESNEL_TABLE_ERROR))
        ior_n, ior_k = ior_n[worst:worst + 1], ior_k[worst:worst + 1]  # the others' errors only fall
