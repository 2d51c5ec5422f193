"""Colorimetry: spectral values → CIE XYZ → sRGB.

XYZ = k Σ_i S(λ_i) c̄(λ_i) Δλ_i with c̄ the observer's CMFs, k = 1 / Σ W ȳ Δλ for a
white W (so a perfect white diffuser lit by W has Y = 1), or k = 1 / Σ ȳ Δλ without
one. XYZ are in 0–1 (colour-science's "Integration" result divided by 100).
The normaliser is always computed on the wavelengths in use, never hard-coded.
"""

from __future__ import annotations

from functools import lru_cache
from typing import Any

import colour
import numpy as np

from ._jit import in_parallel
from ._kernels import integrate as _integrate
from ._kernels import srgb as _srgb
from ._types import FloatArray
from .grid import WavelengthGrid

__all__ = [
    "OBSERVERS",
    "delta_e_2000",
    "cmfs_at",
    "integration_weights",
    "spectral_to_xyz",
    "xyz_to_srgb",
]

OBSERVERS = ("CIE 1931 2 Degree Standard Observer", "CIE 1964 10 Degree Standard Observer")


def _check_observer(observer: str) -> None:
    if observer not in OBSERVERS:
        raise ValueError(f"observer must be one of {OBSERVERS}, got '{observer}'")


@lru_cache(maxsize=8)
def _cmf_table(observer: str) -> tuple[FloatArray, FloatArray]:
    cmfs = colour.MSDS_CMFS[observer]
    return np.asarray(cmfs.wavelengths, dtype=np.float64), np.asarray(cmfs.values, dtype=np.float64)


def cmfs_at(wavelengths: Any, observer: str = OBSERVERS[0]) -> FloatArray:
    """(L, 3) CMFs x̄ ȳ z̄ at ``wavelengths`` (nm): linear between the 1 nm table, zero outside."""
    _check_observer(observer)
    table_nm, table = _cmf_table(observer)
    query = np.asarray(wavelengths, dtype=np.float64)
    return np.stack(
        [np.interp(query, table_nm, table[:, c], left=0.0, right=0.0) for c in range(3)], axis=-1
    )


def _widths(wavelengths: FloatArray) -> FloatArray:
    """Δλ per sample: the step on a uniform grid, the midpoint-cell width otherwise."""
    if wavelengths.size < 2:
        raise ValueError("spectral integration needs at least two wavelengths")
    steps = np.diff(wavelengths)
    if np.any(steps <= 0):
        raise ValueError("wavelengths must be strictly increasing")
    if np.allclose(steps, steps[0], rtol=1e-9, atol=0.0):
        return np.full(wavelengths.size, steps[0])
    return np.gradient(wavelengths)


@lru_cache(maxsize=16)
def _grid_cmf_widths(grid: WavelengthGrid, observer: str) -> FloatArray:
    """c̄(λ) Δλ on a uniform grid, shared by every render on it (read-only)."""
    cmfs = cmfs_at(grid.wavelengths, observer) * grid.step_nm
    cmfs.setflags(write=False)
    return cmfs


def integration_weights(
    wavelengths: Any, observer: str = OBSERVERS[0], white: Any = None
) -> FloatArray:
    """(L, 3) weights M with XYZ = values @ M: M = k c̄(λ) Δλ (see the module docstring)."""
    if isinstance(wavelengths, WavelengthGrid):
        grid = wavelengths.wavelengths
        cmfs = _grid_cmf_widths(wavelengths, observer)
    else:
        grid = np.asarray(wavelengths, dtype=np.float64)
        cmfs = cmfs_at(grid, observer) * _widths(grid)[:, None]
    if white is None:
        normaliser = cmfs[:, 1].sum()
    else:
        white_values = np.asarray(getattr(white, "values", white), dtype=np.float64)
        if white_values.shape != grid.shape:
            raise ValueError(f"white must have shape {grid.shape}, got {white_values.shape}")
        normaliser = float(white_values @ cmfs[:, 1])
    if not normaliser > 0.0:
        raise ValueError("the white spectrum has zero luminance: Σ white ȳ Δλ must be > 0")
    return cmfs / normaliser


def spectral_to_xyz(
    values: Any,
    wavelengths: Any,
    observer: str = OBSERVERS[0],
    white: Any = None,
) -> FloatArray:
    """CIE XYZ of spectral values sampled at ``wavelengths``.

    Parameters
    ----------
    values : (..., L) spectral quantity at each wavelength.
    wavelengths : (L,) nm, strictly increasing (or a ``WavelengthGrid``).
    observer : a name in ``OBSERVERS``.
    white : (L,) spectrum that normalises Y to 1; None normalises by Σ ȳ Δλ.

    Returns
    -------
    (..., 3) XYZ in 0–1 ([CIE15], eq. 7.1 with the rectangle rule; k as above).
    """
    weights = integration_weights(wavelengths, observer, white)
    samples = np.asarray(values)
    if samples.dtype not in (np.float32, np.float64):
        samples = samples.astype(np.float64)
    if samples.shape[-1:] != (weights.shape[0],):
        raise ValueError(f"values must end in {weights.shape[0]} wavelengths, got shape {samples.shape}")
    flat = np.ascontiguousarray(samples.reshape(-1, weights.shape[0]))
    xyz = np.empty((flat.shape[0], 3))
    in_parallel(_integrate.contract_spectra, flat, weights, xyz)  # float32 spectral images are read as they are
    return xyz.reshape(samples.shape[:-1] + (3,))


@lru_cache(maxsize=16)
def _xyz_to_linear_srgb_matrix(adapt_from_xy: tuple[float, float] | None) -> FloatArray:
    """colour.XYZ_to_RGB's linear map to sRGB (with its Bradford adaptation), read off the unit vectors."""
    columns = colour.XYZ_to_RGB(np.eye(3), "sRGB", illuminant=None if adapt_from_xy is None else np.array(adapt_from_xy),
                                chromatic_adaptation_transform="Bradford" if adapt_from_xy is not None else None,
                                apply_cctf_encoding=False)
    return np.ascontiguousarray(np.asarray(columns, dtype=np.float64).T)


def xyz_to_srgb(xyz: Any, encode: bool = True, adapt_from_xy: Any = None, clip: bool = False) -> FloatArray:
    """sRGB (IEC 61966-2-1, D65) of XYZ in 0–1: colour.XYZ_to_RGB's matrix and encoding, in one pass.

    Parameters
    ----------
    xyz : (..., 3) CIE XYZ.
    encode : apply the sRGB transfer function; False returns linear sRGB.
    adapt_from_xy : (2,) chromaticity of the scene white to adapt from (Bradford CAT);
        None performs no adaptation.
    clip : clip to [0, 1] (in the same pass).

    Returns
    -------
    (..., 3) sRGB, unclipped unless ``clip`` (out-of-gamut values stay outside 0–1).
    """
    values = np.asarray(xyz, dtype=np.float64)
    if values.shape[-1:] != (3,):
        raise ValueError(f"xyz must end in 3 components, got shape {values.shape}")
    white = None if adapt_from_xy is None else tuple(float(v) for v in np.asarray(adapt_from_xy).ravel())
    flat = np.ascontiguousarray(values.reshape(-1, 3))
    out = np.empty(flat.shape)
    in_parallel(_srgb.xyz_to_srgb, flat, _xyz_to_linear_srgb_matrix(white), encode, clip, out)
    return out.reshape(values.shape)


def delta_e_2000(xyz_a: Any, xyz_b: Any, white_xyz: Any) -> FloatArray:
    """CIEDE2000 difference of two XYZ arrays (…, 3) in CIELAB relative to ``white_xyz`` (Y = 1)."""
    white = np.asarray(white_xyz, dtype=np.float64)
    white_xy = white[:2] / white.sum()
    lab_a = colour.XYZ_to_Lab(np.asarray(xyz_a, dtype=np.float64), white_xy)
    lab_b = colour.XYZ_to_Lab(np.asarray(xyz_b, dtype=np.float64), white_xy)
    return np.asarray(colour.delta_E(lab_a, lab_b, method="CIE 2000"), dtype=np.float64)
