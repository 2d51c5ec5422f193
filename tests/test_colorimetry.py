import colour
import numpy as np
import pytest

import spectral_phong as sp
from spectral_phong._kernels.srgb import _power_5_12
from spectral_phong.colorimetry import OBSERVERS, delta_e_2000_lab, xyz_to_lab

from .tolerances import INTEGRATION_REL

GRID = sp.REFERENCE_GRID
PATCHES = list(colour.SDS_COLOURCHECKERS["ColorChecker N Ohta"])


def _colour_xyz(reflectance, illuminant, observer):
    """colour-science's integration of the same 1 nm samples, on its own 0–100 scale."""
    sd = colour.SpectralDistribution(reflectance, GRID.wavelengths)
    light = colour.SpectralDistribution(illuminant, GRID.wavelengths)
    return colour.sd_to_XYZ(sd, colour.MSDS_CMFS[observer], light, method="Integration") / 100


@pytest.mark.parametrize("observer", OBSERVERS)
@pytest.mark.parametrize("illuminant", ["D65", "A", "FL11"])
def test_spectral_to_xyz_matches_colour_integration(illuminant, observer):
    light = sp.spectrum(f"illuminant:{illuminant}").on_grid(GRID)
    reflectances = np.array([sp.spectrum(f"colorchecker:{p}").on_grid(GRID) for p in PATCHES])
    ours = sp.spectral_to_xyz(reflectances * light, GRID.wavelengths, observer=observer, white=light)
    theirs = np.array([_colour_xyz(r, light, observer) for r in reflectances])
    np.testing.assert_allclose(ours, theirs, rtol=INTEGRATION_REL)


def test_spectral_to_xyz_without_white_normalises_by_y_bar():
    flat = np.ones(GRID.size)
    assert sp.spectral_to_xyz(flat, GRID.wavelengths)[1] == pytest.approx(1.0, rel=INTEGRATION_REL)


def test_spectral_to_xyz_batches_leading_axes():
    rng = np.random.default_rng(1)
    values = rng.random((2, 3, 4, GRID.size))
    batched = sp.spectral_to_xyz(values, GRID.wavelengths)
    assert batched.shape == (2, 3, 4, 3)
    np.testing.assert_allclose(batched[1, 2, 3], sp.spectral_to_xyz(values[1, 2, 3], GRID.wavelengths), rtol=INTEGRATION_REL)


def test_spectral_to_xyz_on_a_coarse_grid_uses_its_own_normaliser():
    coarse = sp.WavelengthGrid(380, 780, 10)
    assert sp.spectral_to_xyz(np.ones(coarse.size), coarse.wavelengths)[1] == pytest.approx(1.0, rel=INTEGRATION_REL)


@pytest.mark.parametrize(
    "values, wavelengths, kwargs",
    [(np.ones(5), np.arange(4), {}), (np.ones(3), [400, 400, 500], {}), (np.ones(3), [400, 450, 500], {"observer": "CIE 2020"}),
     (np.ones(3), [400, 450, 500], {"white": np.zeros(3)})],
)
def test_spectral_to_xyz_rejects_bad_input(values, wavelengths, kwargs):
    with pytest.raises(ValueError):
        sp.spectral_to_xyz(values, wavelengths, **kwargs)


@pytest.mark.parametrize("adapt_from_xy", [None, (0.44757, 0.40745)])
@pytest.mark.parametrize("encode", [True, False])
def test_xyz_to_srgb_equals_colour_science(encode, adapt_from_xy):
    # Negatives and values above 1 included: both leave sRGB's gamut and the encoding's 0–1 domain.
    xyz = np.random.default_rng(2).uniform(-0.5, 3.0, (4000, 3))
    xyz[:4] = [[0.0, 0.0, 0.0], [0.0031308, 0.0031308, 0.0031308], [-1e-9, 0.0, 1e-9], [1e6, 1e6, 1e6]]
    if adapt_from_xy is None:
        expected = colour.XYZ_to_sRGB(xyz, apply_cctf_encoding=encode)
    else:
        expected = colour.XYZ_to_sRGB(xyz, illuminant=np.array(adapt_from_xy), chromatic_adaptation_transform="Bradford",
                                      apply_cctf_encoding=encode)
    # 1e-12 relative: the matrix product summed in another order, and libm's pow against numpy's; 1e-13 absolute
    # where the product cancels to near 0: its rounding, a few ε Σ|M x| ≈ 5e-15 here, times the encoding's slope 12.92.
    np.testing.assert_allclose(sp.xyz_to_srgb(xyz, encode=encode, adapt_from_xy=adapt_from_xy), expected, rtol=1e-12,
                               atol=1e-13)


def test_srgb_power_is_within_a_few_ulp_of_pow_over_the_whole_float_range():
    # L^(1/2.4) by tables and a series (see _kernels/srgb.py) against libm's pow, from 2^-1022 to 1e300.
    rng = np.random.default_rng(4)
    values = np.concatenate([np.geomspace(2.0**-1022, 1e300, 3001), rng.uniform(0.0031308, 4.0, 2000),
                             1.0 + np.arange(257) / 256.0, np.nextafter(1.0 + np.arange(257) / 256.0, 0.0)])
    power = np.array([_power_5_12(v) for v in values])
    # pow raises to the double nearest 1/2.4, 5/12 + ε with |ε| < 3e-17; the series' 2^(5q) to 5/12 itself,
    # which differs by a factor 2^(12 q ε): |log2 L| × 3e-17 relative, beside a few ulp of rounding.
    allowed = 8 * np.finfo(float).eps + np.abs(np.log2(values)) * 3e-17
    assert np.all(np.abs(power / values ** (1.0 / 2.4) - 1.0) <= allowed)


def test_xyz_to_srgb_clips_in_the_same_pass():
    xyz = np.random.default_rng(6).uniform(-1.0, 4.0, (500, 3))
    np.testing.assert_array_equal(sp.xyz_to_srgb(xyz, clip=True), np.clip(sp.xyz_to_srgb(xyz), 0.0, 1.0))


def test_xyz_to_srgb_keeps_the_leading_shape():
    xyz = np.random.default_rng(3).random((5, 7, 3))
    assert sp.xyz_to_srgb(xyz).shape == (5, 7, 3)
    np.testing.assert_allclose(sp.xyz_to_srgb(xyz)[2, 3], sp.xyz_to_srgb(xyz[2, 3]))
    with pytest.raises(ValueError, match="3 components"):
        sp.xyz_to_srgb(np.ones((4, 2)))


def test_xyz_to_srgb_maps_d65_white_to_one():
    white = sp.spectral_to_xyz(sp.spectrum("illuminant:D65").on_grid(), GRID.wavelengths)
    # 1 nm integration of D65 gives a white point 1e-4 away from sRGB's 4-digit xy.
    np.testing.assert_allclose(sp.xyz_to_srgb(white), [1.0, 1.0, 1.0], atol=2e-3)


# Sharma, Wu & Dalal (2005) [Sharma2005], Table 1: pairs 1, 2, 3, 7, 17 and 21 with their published ΔE00 (4 decimals).
_SHARMA_PAIRS = [
    ((50.0000, 2.6772, -79.7751), (50.0000, 0.0000, -82.7485), 2.0425),
    ((50.0000, 3.1571, -77.2803), (50.0000, 0.0000, -82.7485), 2.8615),
    ((50.0000, 2.8361, -74.0200), (50.0000, 0.0000, -82.7485), 3.4412),
    ((50.0000, 0.0000, 0.0000), (50.0000, -1.0000, 2.0000), 2.3669),
    ((50.0000, 2.5000, 0.0000), (73.0000, 25.0000, -18.0000), 27.1492),
    ((50.0000, 2.5000, 0.0000), (50.0000, 3.1736, 0.5854), 1.0000),
]


def test_delta_e_2000_matches_sharmas_published_pairs():
    first, second, published = (np.array(column) for column in zip(*_SHARMA_PAIRS, strict=True))
    np.testing.assert_allclose(delta_e_2000_lab(first, second), published, atol=5e-5)  # published to 4 decimals


def test_delta_e_2000_and_lab_equal_colour_sciences_on_random_pairs():
    rng = np.random.default_rng(7)
    first = np.column_stack([rng.uniform(0, 100, 4000), rng.uniform(-120, 120, (4000, 2))])
    second = first + rng.normal(0, 4, first.shape) * rng.choice([0.01, 1.0, 10.0], (4000, 1))
    first[::9, 1:], second[::7, 1:] = 0.0, 0.0  # achromatic colours, where the hue is undefined
    np.testing.assert_allclose(delta_e_2000_lab(first, second), colour.delta_E(first, second, method="CIE 2000"),
                               rtol=1e-12, atol=1e-12)  # the same formula: float rounding at most
    xyz, white = rng.uniform(0, 1.2, (4000, 3)), np.array([0.9505, 1.0, 1.089])
    # colour goes through xy → XYZ of the white in another order: a few ulps of L* ≤ 100
    np.testing.assert_allclose(xyz_to_lab(xyz, white), colour.XYZ_to_Lab(xyz, white[:2] / white.sum()), atol=1e-11)
