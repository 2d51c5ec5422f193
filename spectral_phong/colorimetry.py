"""Colorimetry: spectral values → CIE XYZ → sRGB.

XYZ = k Σ_i S(λ_i) c̄(λ_i) Δλ_i with c̄ the observer's CMFs, k = 1 / Σ W ȳ Δλ for a
white W (so a perfect white diffuser lit by W has Y = 1), or k = 1 / Σ ȳ Δλ without
one. XYZ are in 0–1 (colour-science's "Integration" result divided by 100).
The normaliser is always computed on the wavelengths in use, never hard-coded.
"""

from __future__ import annotations

from functools import lru_cache
from typing import Any

import numpy as np

from ._jit import in_parallel
from ._kernels import integrate as _integrate
from ._kernels import srgb as _srgb
from ._tables import CMFS, stored_array, stored_spectrum
from ._types import FloatArray
from .grid import WavelengthGrid

__all__ = [
    "OBSERVERS",
    "cmfs_at",
    "delta_e_2000",
    "delta_e_2000_lab",
    "integration_weights",
    "spectral_to_xyz",
    "srgb_to_linear",
    "xyz_to_lab",
    "xyz_to_srgb",
]

OBSERVERS = ("CIE 1931 2 Degree Standard Observer", "CIE 1964 10 Degree Standard Observer")
_LAB_EPSILON, _LAB_KAPPA = 216.0 / 24389.0, 24389.0 / 27.0  # [CIE15]'s exact ratios


def _check_observer(observer: str) -> None:
    if observer not in OBSERVERS:
        raise ValueError(f"observer must be one of {OBSERVERS}, got '{observer}'")


@lru_cache(maxsize=8)
def _cmf_table(observer: str) -> tuple[FloatArray, FloatArray]:
    return stored_spectrum(CMFS, observer)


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


def _xy_to_xyz(xy: FloatArray) -> FloatArray:
    x, y = xy
    return np.array([x / y, 1.0, (1.0 - x - y) / y])


@lru_cache(maxsize=16)
def _xyz_to_linear_srgb_matrix(adapt_from_xy: tuple[float, float] | None) -> FloatArray:
    """IEC 61966-2-1's XYZ → linear sRGB matrix, after a von Kries adaptation in Bradford's space from the white
    ``adapt_from_xy`` to D65: M_sRGB B⁻¹ diag(B W_D65 / B W) B [Lindbloom2009] (colour.XYZ_to_RGB with Bradford)."""
    to_srgb = stored_array("srgb.matrix_XYZ_to_RGB")
    if adapt_from_xy is None:
        return np.ascontiguousarray(to_srgb)
    bradford = stored_array("bradford.matrix")
    gains = (bradford @ _xy_to_xyz(stored_array("srgb.whitepoint"))) / (bradford @ _xy_to_xyz(np.array(adapt_from_xy)))
    return np.ascontiguousarray(to_srgb @ (np.linalg.inv(bradford) @ np.diag(gains) @ bradford))


def xyz_to_srgb(xyz: Any, encode: bool = True, adapt_from_xy: Any = None, clip: bool = False) -> FloatArray:
    """sRGB (IEC 61966-2-1, D65) of XYZ in 0–1: its matrix and encoding (colour.XYZ_to_RGB's), in one pass.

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


def srgb_to_linear(encoded: Any) -> FloatArray:
    """Linear sRGB of encoded values in 0–1 (IEC 61966-2-1): V / 12.92 up to the encoding of 0.0031308, else
    ((V + 0.055) / 1.055)^2.4 (as colour.cctf_decoding "sRGB")."""
    values = np.asarray(encoded, dtype=np.float64)
    knee = 1.055 * np.power(0.0031308, 1 / 2.4) - 0.055
    return np.where(values <= knee, values / 12.92, np.power((values + 0.055) / 1.055, 2.4))


def xyz_to_lab(xyz: Any, white_xyz: Any) -> FloatArray:
    """CIE 1976 L*a*b* of XYZ (…, 3) relative to the white of chromaticity ``white_xyz``'s at Y = 1
    ([CIE15], with ε = 216/24389 and κ = 24389/27, as colour.XYZ_to_Lab)."""
    white = np.asarray(white_xyz, dtype=np.float64)
    x, y = white[0] / white.sum(), white[1] / white.sum()
    ratios = np.asarray(xyz, dtype=np.float64) / np.array([x / y, 1.0, (1.0 - x - y) / y])
    f = np.where(ratios > _LAB_EPSILON, np.cbrt(ratios), (_LAB_KAPPA * ratios + 16.0) / 116.0)
    return np.stack([116.0 * f[..., 1] - 16.0, 500.0 * (f[..., 0] - f[..., 1]), 200.0 * (f[..., 1] - f[..., 2])], axis=-1)


def delta_e_2000_lab(lab_a: Any, lab_b: Any) -> FloatArray:
    """CIEDE2000 ΔE00 of two L*a*b* arrays (…, 3), k_L = k_C = k_H = 1: [Sharma2005], eqs. (1)–(22).
    Written here, not taken from colour-science, so that auto's probes do not import it."""
    (l1, a1, b1), (l2, a2, b2) = np.moveaxis(np.asarray(lab_a, dtype=np.float64), -1, 0), \
        np.moveaxis(np.asarray(lab_b, dtype=np.float64), -1, 0)
    mean_chroma_7 = ((np.hypot(a1, b1) + np.hypot(a2, b2)) / 2.0) ** 7
    g = 0.5 * (1.0 - np.sqrt(mean_chroma_7 / (mean_chroma_7 + 25.0**7)))
    a1, a2 = (1.0 + g) * a1, (1.0 + g) * a2
    c1, c2 = np.hypot(a1, b1), np.hypot(a2, b2)
    h1 = np.where((a1 == 0.0) & (b1 == 0.0), 0.0, np.degrees(np.arctan2(b1, a1)) % 360.0)
    h2 = np.where((a2 == 0.0) & (b2 == 0.0), 0.0, np.degrees(np.arctan2(b2, a2)) % 360.0)
    achromatic, difference, total = c1 * c2 == 0.0, h2 - h1, h1 + h2
    dh = np.where(achromatic, 0.0, np.where(difference > 180.0, difference - 360.0,
                                            np.where(difference < -180.0, difference + 360.0, difference)))
    dh_big = 2.0 * np.sqrt(c1 * c2) * np.sin(np.radians(dh / 2.0))
    mean_l, mean_c = (l1 + l2) / 2.0, (c1 + c2) / 2.0
    mean_h = np.where(achromatic, total, np.where(np.abs(difference) <= 180.0, total / 2.0,
                                                  np.where(total < 360.0, (total + 360.0) / 2.0, (total - 360.0) / 2.0)))
    t = (1.0 - 0.17 * np.cos(np.radians(mean_h - 30.0)) + 0.24 * np.cos(np.radians(2.0 * mean_h))
         + 0.32 * np.cos(np.radians(3.0 * mean_h + 6.0)) - 0.20 * np.cos(np.radians(4.0 * mean_h - 63.0)))
    rotation = 30.0 * np.exp(-(((mean_h - 275.0) / 25.0) ** 2))
    mean_c_7 = mean_c**7
    r_t = -np.sin(np.radians(2.0 * rotation)) * 2.0 * np.sqrt(mean_c_7 / (mean_c_7 + 25.0**7))
    s_l = 1.0 + 0.015 * (mean_l - 50.0) ** 2 / np.sqrt(20.0 + (mean_l - 50.0) ** 2)
    s_c, s_h = 1.0 + 0.045 * mean_c, 1.0 + 0.015 * mean_c * t
    lightness, chroma, hue = (l2 - l1) / s_l, (c2 - c1) / s_c, dh_big / s_h
    return np.sqrt(lightness**2 + chroma**2 + hue**2 + r_t * chroma * hue)


def delta_e_2000(xyz_a: Any, xyz_b: Any, white_xyz: Any) -> FloatArray:
    """CIEDE2000 difference of two XYZ arrays (…, 3) in CIELAB relative to ``white_xyz`` (Y = 1)."""
    return delta_e_2000_lab(xyz_to_lab(xyz_a, white_xyz), xyz_to_lab(xyz_b, white_xyz))
