"""The reference kernel against the plain-numpy equation, and the attenuation forms."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from spectral_phong.validation.numpy_phong import attenuation as oracle_attenuation
from spectral_phong.validation.numpy_phong import phong_spectral_radiance

import spectral_phong as sp
from spectral_phong._kernels import phong
from spectral_phong.colorimetry import integration_weights
from spectral_phong.fresnel import normal_incidence_reflectance, refractive_index
from spectral_phong.illumination import ATTENUATION_MODELS, LOBE_MODELS, SPECULAR_MODES, Attenuation

from .kernels import shade_points
from .strategies import materials, nonnegative_spectra
from .tolerances import KERNEL_REL, ZERO_ABS

GRID = sp.REFERENCE_GRID


def _random_pixels(rng, n_pixels, n_lights):
    normal = rng.normal(size=(n_pixels, 3))
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    to_viewer = rng.normal(size=(n_pixels, 3))
    to_viewer /= np.linalg.norm(to_viewer, axis=1, keepdims=True)
    to_light = rng.normal(size=(n_pixels, n_lights, 3))
    to_light /= np.linalg.norm(to_light, axis=2, keepdims=True)
    distance = rng.uniform(0.5, 20.0, size=(n_pixels, n_lights))
    visibility = (rng.random((n_pixels, n_lights)) > 0.2).astype(float)
    return normal, to_viewer, to_light, distance, visibility


def _shade(
    material,
    light_spd,
    ambient_spd,
    diffuse,
    geometry,
    attenuation_rows,
    spectral_bins=None,
    specular="constant",
    ior=None,
    model="classic",
    diffuse_fresnel=False,
):
    normal, to_viewer, to_light, distance, visibility = geometry
    weights = integration_weights(GRID)
    bins, scale = spectral_bins if spectral_bins is not None else (None, None)
    row = np.array([*material, SPECULAR_MODES[specular], LOBE_MODELS[model], float(diffuse_fresnel), -1.0])  # no texture
    n, k = ior if ior is not None else (np.zeros(GRID.size), np.zeros(GRID.size))
    f0 = normal_incidence_reflectance(n, k)
    xyz, spectral = shade_points(
        normal,
        to_viewer,
        to_light,
        distance,
        visibility,
        row[None, :],
        attenuation_rows,
        diffuse[None, :],
        f0[None, :],
        n[None, :],
        k[None, :],
        light_spd,
        ambient_spd,
        weights,
        bins,
        scale,
        0 if scale is None else scale.size,
    )
    return xyz, spectral, weights


@given(
    seed=st.integers(0, 2**32 - 1),
    n_lights=st.integers(1, 4),
    material=materials(),
    model=st.sampled_from(sorted(ATTENUATION_MODELS)),
    knots=nonnegative_spectra(high=1.0),
)
def test_reference_kernel_matches_numpy_equation(seed, n_lights, material, model, knots):
    rng = np.random.default_rng(seed)
    diffuse = np.interp(GRID.wavelengths, np.linspace(360, 830, knots.size), knots)
    geometry = _random_pixels(rng, 64, n_lights)
    light_spd = rng.random((n_lights, GRID.size)) * 2
    ambient_spd = rng.random(GRID.size) * 0.2
    constants = dict(c1=1.0, c2=0.1, c3=0.01) if model == "foley" else dict(c1=0.5)
    rows = np.array([Attenuation(model, **constants).as_row()] * n_lights)
    xyz, _, weights = _shade(material, light_spd, ambient_spd, diffuse, geometry, rows)
    f_att = oracle_attenuation(model, constants.get("c1", 0), constants.get("c2", 0), constants.get("c3", 0), geometry[3])
    radiance = phong_spectral_radiance(
        geometry[0], geometry[1], geometry[2], geometry[4], f_att, *material, diffuse, light_spd, ambient_spd
    )
    np.testing.assert_allclose(xyz, radiance @ weights, rtol=KERNEL_REL, atol=ZERO_ABS)


def test_reference_radiance_is_linear_in_light_spd():
    rng = np.random.default_rng(3)
    geometry = _random_pixels(rng, 128, 1)
    rows = np.array([Attenuation().as_row()])
    diffuse, ambient = rng.random(GRID.size), np.zeros(GRID.size)
    a, b = rng.random((1, GRID.size)), rng.random((1, GRID.size))
    material = (1.0, 0.6, 0.3, 20.0)
    combined = _shade(material, 2.0 * a + 3.0 * b, ambient, diffuse, geometry, rows)[0]
    parts = 2.0 * _shade(material, a, ambient, diffuse, geometry, rows)[0] + 3.0 * _shade(material, b, ambient, diffuse, geometry, rows)[0]
    np.testing.assert_allclose(combined, parts, rtol=KERNEL_REL, atol=ZERO_ABS)


def test_reference_kernel_box_averages_spectral_bins():
    rng = np.random.default_rng(4)
    geometry = _random_pixels(rng, 16, 1)
    bins = np.where(GRID.wavelengths < 600, 0, 1)
    scale = 1.0 / np.bincount(bins).astype(float)
    diffuse, light = rng.random(GRID.size), rng.random((1, GRID.size))
    material = (1.0, 0.6, 0.3, 20.0)
    _, spectral, _ = _shade(material, light, light[0] * 0.1, diffuse, geometry, np.array([Attenuation().as_row()]), (bins, scale))
    f_att = np.ones((16, 1))
    radiance = phong_spectral_radiance(*geometry[:3], geometry[4], f_att, *material, diffuse, light, light[0] * 0.1)
    expected = np.stack([radiance[:, bins == 0].mean(axis=1), radiance[:, bins == 1].mean(axis=1)], axis=1)
    np.testing.assert_allclose(spectral, expected, rtol=1e-6)  # float32 output


@pytest.mark.parametrize("shininess", [0.0, 1e5, 1e300])
def test_reference_kernel_stays_finite_at_extremes(shininess):
    rng = np.random.default_rng(5)
    normal, to_viewer, to_light, distance, visibility = _random_pixels(rng, 64, 1)
    to_light[:8] = normal[:8, None, :] * np.array([1, 1, 1e-300])[None, None, :]  # grazing and degenerate
    distance[:8] = 0.0
    rows = np.array([Attenuation("inverse_square").as_row()])
    xyz, _, _ = _shade(
        (1.0, 0.5, 0.5, shininess),
        rng.random((1, GRID.size)),
        np.zeros(GRID.size),
        rng.random(GRID.size),
        (normal, to_viewer, to_light, distance, visibility),
        rows,
    )
    assert np.all(np.isfinite(xyz))


@given(
    st.lists(st.floats(0.0, 1.0), min_size=1, max_size=40),
    st.one_of(st.integers(0, int(phong.SQUARING_LIMIT)).map(float), st.floats(0.0, 1e6)),
)
def test_lobe_powers_match_pow(xs, n):
    # Squaring doubles the relative error each time: below n·2⁻⁵³ (+ 1 ulp for the last product).
    base = np.array(xs)
    expected = base**n
    power = np.empty_like(base)
    phong.lobe_powers(base.copy(), base.size, n, power)
    np.testing.assert_allclose(power, expected, rtol=(n + 2) * 2.0**-53, atol=1e-300)


@pytest.mark.parametrize(
    "model, constants", [("none", {}), ("offset", {"c1": 1.5}), ("inverse_square", {}), ("foley", {"c1": 0.2, "c2": 0.3, "c3": 0.05})]
)
def test_attenuation_factor_matches_formula(model, constants):
    distances = np.array([0.1, 0.5, 1.0, 2.0, 7.5])
    row = Attenuation(model, **constants).as_row()
    ours = [phong.attenuation_factor(int(row[0]), row[1], row[2], row[3], d) for d in distances]
    expected = oracle_attenuation(model, constants.get("c1", 0), constants.get("c2", 0), constants.get("c3", 0), distances)
    np.testing.assert_allclose(ours, expected, rtol=1e-15)


def test_attenuation_rejects_unknown_model_and_negative_constants():
    with pytest.raises(ValueError, match="one of"):
        Attenuation("cubic")
    with pytest.raises(ValueError, match=r"c1: expected a number in \[0, ∞\]"):
        Attenuation("offset", c1=-1.0)


IORS = {"schlick": "metal:Cu", "dielectric": "glass:BK7", "conductor": "metal:Au"}


@given(
    seed=st.integers(0, 2**32 - 1),
    n_lights=st.integers(1, 3),
    material=materials(),
    specular=st.sampled_from(sorted(IORS)),
    model=st.sampled_from(sorted(LOBE_MODELS)),
    diffuse_fresnel=st.booleans(),
)
def test_reference_kernel_matches_numpy_equation_with_fresnel(seed, n_lights, material, specular, model, diffuse_fresnel):
    rng = np.random.default_rng(seed)
    geometry = _random_pixels(rng, 48, n_lights)
    light_spd = rng.random((n_lights, GRID.size))
    diffuse = rng.random(GRID.size)
    ior = refractive_index(IORS[specular]).on_grid(GRID)
    rows = np.array([Attenuation().as_row()] * n_lights)
    options = dict(specular=specular, ior=ior, model=model, diffuse_fresnel=diffuse_fresnel)
    xyz, _, weights = _shade(material, light_spd, np.zeros(GRID.size), diffuse, geometry, rows, **options)
    radiance = phong_spectral_radiance(
        geometry[0],
        geometry[1],
        geometry[2],
        geometry[4],
        np.ones((48, n_lights)),
        *material,
        diffuse,
        light_spd,
        np.zeros(GRID.size),
        **options,
    )
    np.testing.assert_allclose(xyz, radiance @ weights, rtol=KERNEL_REL, atol=ZERO_ABS)
