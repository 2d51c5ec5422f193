"""Fresnel reflectance against closed forms, and Schlick's approximation against it."""

import numpy as np
import pytest
from spectral_phong.validation.numpy_fresnel import fresnel_exact as oracle_exact

from spectral_phong.fresnel import (
    METALS,
    RefractiveIndex,
    fresnel_reflectance,
    normal_incidence_reflectance,
    refractive_index,
    schlick_reflectance,
)
from spectral_phong.spectra import SpectrumError

from .tolerances import FRESNEL_ABS

LIBRARY = [f"metal:{m}" for m in METALS] + ["glass:BK7", "glass:fused-silica"]


@pytest.mark.parametrize("name", LIBRARY)
def test_fresnel_at_normal_incidence_is_the_closed_form(name):
    n, k = refractive_index(name).on_grid()
    np.testing.assert_allclose(fresnel_reflectance(1.0, n, k), ((n - 1) ** 2 + k**2) / ((n + 1) ** 2 + k**2), atol=FRESNEL_ABS)


def test_glass_of_index_1_5_reflects_4_percent_at_normal_incidence():
    assert fresnel_reflectance(1.0, 1.5) == pytest.approx(0.04, abs=FRESNEL_ABS)


@pytest.mark.parametrize("n", [1.33, 1.5, 1.9, 2.4])
def test_p_polarised_part_vanishes_at_brewsters_angle(n):
    # At θ_B (tan θ_B = n) R_p = 0 and θ_i + θ_t = 90°, so R_s = sin²(θ_i − θ_t) = cos²(2θ_B)
    # and the unpolarised F = ½ R_s.
    brewster = np.arctan(n)
    assert fresnel_reflectance(np.cos(brewster), n) == pytest.approx(0.5 * np.cos(2 * brewster) ** 2, abs=FRESNEL_ABS)


@pytest.mark.parametrize("name", LIBRARY)
def test_fresnel_tends_to_one_at_grazing_and_stays_in_unit_interval(name):
    n, k = refractive_index(name).on_grid()
    cosines = np.linspace(0.0, 1.0, 2001)[:, None]
    f = fresnel_reflectance(cosines, n, k)
    assert np.all((f >= 0.0) & (f <= 1.0))
    np.testing.assert_array_equal(f[0], 1.0)
    assert np.all(fresnel_reflectance(1e-6, n, k) > 0.999)


@pytest.mark.parametrize("name", LIBRARY)
def test_fresnel_kernel_matches_the_real_arithmetic_form(name):
    n, k = refractive_index(name).on_grid()
    cosines = np.linspace(0.0, 1.0, 101)[:, None]
    np.testing.assert_allclose(fresnel_reflectance(cosines, n, k), oracle_exact(cosines, n, k), atol=FRESNEL_ABS)


@pytest.mark.parametrize("name", LIBRARY)
def test_schlick_equals_exact_at_0_and_90_degrees(name):
    n, k = refractive_index(name).on_grid()
    for cosine in (0.0, 1.0):
        np.testing.assert_allclose(schlick_reflectance(cosine, n, k), fresnel_reflectance(cosine, n, k), atol=FRESNEL_ABS)


def test_metals_have_coloured_normal_reflectance():
    def f0(name, nm):
        n, k = refractive_index(name).on_grid()
        return float(normal_incidence_reflectance(n, k)[int(nm - 360)])

    assert f0("metal:Au", 650) > 1.5 * f0("metal:Au", 450)  # gold: red-yellow
    assert f0("metal:Cu", 650) > 1.5 * f0("metal:Cu", 450)
    assert abs(f0("metal:Ag", 650) - f0("metal:Ag", 450)) < 0.1  # silver: nearly neutral
    assert f0("metal:Al", 550) > 0.9


def test_glass_dispersion_matches_published_nd():
    # n_d at the helium d line, 587.56 nm: N-BK7 1.5168 (SCHOTT), fused silica 1.4585 (Malitson 1965).
    grid_nm = np.arange(360.0, 831.0)
    for name, n_d in (("glass:BK7", 1.5168), ("glass:fused-silica", 1.4585)):
        n, _ = refractive_index(name).on_grid()
        assert np.interp(587.56, grid_nm, n) == pytest.approx(n_d, abs=1e-4)


@pytest.mark.parametrize(
    "wavelengths, n, k, message",
    [([500, 400], [1.5, 1.5], [0, 0], "increasing"), ([400, 500], [1.5, 1.5], [0, -0.1], "k must be ≥ 0"),
     ([400, 500], [1.5, np.nan], [0, 0], "finite"), ([400, 500], [0.0, 1.5], [0, 0], "n must be > 0")],
)
def test_bad_ior_data_is_rejected(wavelengths, n, k, message):
    with pytest.raises(SpectrumError, match=message):
        RefractiveIndex(wavelengths, n, k)


def test_ior_must_cover_the_grid():
    with pytest.raises(SpectrumError, match="covers 400–700 nm"):
        RefractiveIndex([400, 700], [1.5, 1.5], [0, 0]).on_grid()
