"""W(θ, λ) in rendered images: the mirror-direction specular term, highlight colour,
and the normalised model's energy conservation and reciprocity."""

import colour
import numpy as np
import pytest
from spectral_phong.validation.numpy_fresnel import fresnel_exact, fresnel_schlick

import spectral_phong as sp
from spectral_phong.colorimetry import integration_weights
from spectral_phong.fresnel import refractive_index
from spectral_phong.illumination import LOBE_MODELS, SPECULAR_MODES

from .kernels import shade_points
from .tolerances import (
    ALBEDO_QUADRATURE_REL,
    DISPERSION_XY,
    INTEGRATION_REL,
    KERNEL_REL,
    ZERO_ABS,
)

GRID = sp.REFERENCE_GRID
CMFS = colour.MSDS_CMFS["CIE 1931 2 Degree Standard Observer"]


def mirror_scene(theta_deg, specular, diffuse="colorchecker:blue", k_d=0.0, light="illuminant:D65", size=4):
    """A plane seen exactly in the mirror direction of a directional light at θ: R·V = 1 everywhere."""
    theta = np.radians(theta_deg)
    to_light = [np.sin(theta), 0.0, np.cos(theta)]
    mirror = [-np.sin(theta), 0.0, np.cos(theta)]
    return sp.Scene.from_dict(
        {
            "render": {"width": size, "height": size, "spectral_step": 0, "white": light},
            "camera": {"type": "orthographic", "position": list(5 * np.array(mirror)), "look_at": [0, 0, 0], "height": 1.0},
            "lights": [{"type": "directional", "direction": to_light, "spectrum": light}],
            "materials": [{"name": "m", "diffuse": diffuse, "k_a": 0.0, "k_d": k_d, "k_s": 0.7, "n": 50, "specular": specular}],
            "objects": [{"type": "plane", "point": [0, 0, 0], "normal": [0, 0, 1], "material": "m"}],
        }
    )


def colour_xyz(values, light):
    sd = colour.SpectralDistribution(values, GRID.wavelengths)
    illuminant = colour.SpectralDistribution(sp.spectrum(light).on_grid(GRID), GRID.wavelengths)
    return colour.sd_to_XYZ(sd, CMFS, illuminant, method="Integration") / 100


@pytest.mark.parametrize("theta_deg", [0.0, 30.0, 60.0, 80.0])
@pytest.mark.parametrize("ior_name, fresnel", [("metal:Au", "conductor"), ("metal:Al", "conductor"), ("glass:BK7", "dielectric")])
def test_mirror_plane_isolates_ks_times_fresnel(theta_deg, ior_name, fresnel):
    scene = mirror_scene(theta_deg, {"fresnel": fresnel, "ior": ior_name})
    n, k = refractive_index(ior_name).on_grid(GRID)
    expected = 0.7 * colour_xyz(fresnel_exact(np.cos(np.radians(theta_deg)), n, k), "illuminant:D65")
    pixels = sp.render(scene, "reference").xyz.reshape(-1, 3)
    np.testing.assert_allclose(pixels, np.broadcast_to(expected, pixels.shape), rtol=1e-9)


@pytest.mark.parametrize("theta_deg", [0.0, 45.0, 75.0])
def test_mirror_plane_with_schlick_weight(theta_deg):
    scene = mirror_scene(theta_deg, {"fresnel": "schlick", "ior": "metal:Cu"})
    n, k = refractive_index("metal:Cu").on_grid(GRID)
    expected = 0.7 * colour_xyz(fresnel_schlick(np.cos(np.radians(theta_deg)), n, k), "illuminant:D65")
    np.testing.assert_allclose(sp.render(scene, "reference").xyz[0, 0], expected, rtol=1e-9)


def specular_chromaticity(specular, diffuse, light):
    """xy of (render with the lobe) − (the same render with k_s = 0) at the mirror direction."""
    lit = sp.render(mirror_scene(35.0, specular, diffuse=diffuse, k_d=0.5, light=light), "reference").xyz[0, 0]
    body_only = sp.render(sp.Scene.from_dict(_as_dict(35.0, diffuse, light)), "reference").xyz[0, 0]
    assert body_only[1] > 0
    specular_part = lit - body_only
    return specular_part[:2] / specular_part.sum()


def _as_dict(theta_deg, diffuse, light):
    theta = np.radians(theta_deg)
    return {
        "render": {"width": 4, "height": 4, "spectral_step": 0, "white": light},
        "camera": {"type": "orthographic", "position": [-5 * np.sin(theta), 0, 5 * np.cos(theta)], "look_at": [0, 0, 0], "height": 1.0},
        "lights": [{"type": "directional", "direction": [np.sin(theta), 0, np.cos(theta)], "spectrum": light}],
        "materials": [{"name": "m", "diffuse": diffuse, "k_a": 0.0, "k_d": 0.5, "k_s": 0.0}],
        "objects": [{"type": "plane", "point": [0, 0, 0], "normal": [0, 0, 1], "material": "m"}],
    }


def light_chromaticity(light):
    xyz = sp.spectral_to_xyz(sp.spectrum(light).on_grid(GRID), GRID.wavelengths)
    return xyz[:2] / xyz.sum()


@pytest.mark.parametrize("diffuse", ["colorchecker:red", "colorchecker:cyan", "colorchecker:yellow green"])
@pytest.mark.parametrize("light", ["illuminant:D65", "illuminant:FL11"])
def test_constant_highlight_has_the_lights_chromaticity_whatever_od(diffuse, light):
    np.testing.assert_allclose(specular_chromaticity("constant", diffuse, light), light_chromaticity(light), atol=1e-12)


@pytest.mark.parametrize("diffuse", ["colorchecker:red", "colorchecker:cyan"])
def test_dielectric_highlight_has_the_chromaticity_of_f_times_the_light(diffuse):
    specular = {"fresnel": "dielectric", "ior": "glass:BK7"}
    xy = specular_chromaticity(specular, diffuse, "illuminant:A")
    n, k = refractive_index("glass:BK7").on_grid(GRID)
    weighted = sp.spectral_to_xyz(
        fresnel_exact(np.cos(np.radians(35.0)), n, k) * sp.spectrum("illuminant:A").on_grid(GRID), GRID.wavelengths
    )
    np.testing.assert_allclose(xy, weighted[:2] / weighted.sum(), atol=1e-12)
    # …which is the light's own, but for the glass's dispersion.
    np.testing.assert_allclose(xy, light_chromaticity("illuminant:A"), atol=DISPERSION_XY)


def test_gold_highlight_is_yellow():
    xy = specular_chromaticity({"fresnel": "conductor", "ior": "metal:Au"}, "colorchecker:blue", "illuminant:D65")
    white = light_chromaticity("illuminant:D65")
    assert xy[0] > white[0] + 0.03 and xy[1] > white[1] + 0.03


# -------------------------------------------------- the normalised model ---


def lobe_values(to_light, to_viewer, k_d, k_s, n, model):
    """Y of the kernel for unit spectra, N = z: the rendered I_o / I_p (classic form, π absorbed)."""
    count = to_viewer.shape[0]
    normal = np.tile([0.0, 0.0, 1.0], (count, 1))
    to_light = np.broadcast_to(to_light, (count, 3)).reshape(count, 1, 3).copy()
    row = np.array([[0.0, k_d, k_s, n, SPECULAR_MODES["constant"], LOBE_MODELS[model], 0.0, -1.0]])  # untextured
    zeros = np.zeros((1, GRID.size))
    xyz, _ = shade_points(
        normal,
        np.ascontiguousarray(to_viewer),
        to_light,
        np.full((count, 1), np.inf),
        np.ones((count, 1)),
        row,
        np.zeros((1, 4)),
        np.ones((1, GRID.size)),
        zeros,
        zeros,
        zeros,
        np.ones((1, GRID.size)),
        np.zeros(GRID.size),
        integration_weights(GRID),
    )
    return xyz[:, 1]


def hemisphere(n_theta=600, n_phi=1200):
    theta = (np.arange(n_theta) + 0.5) * (np.pi / 2) / n_theta
    phi = (np.arange(n_phi) + 0.5) * 2 * np.pi / n_phi
    t, p = np.meshgrid(theta, phi, indexing="ij")
    directions = np.stack([np.sin(t) * np.cos(p), np.sin(t) * np.sin(p), np.cos(t)], axis=-1).reshape(-1, 3)
    solid_angle = (np.sin(t) * (np.pi / 2 / n_theta) * (2 * np.pi / n_phi)).ravel()
    return directions, solid_angle


def directional_albedo(theta_deg, k_d, k_s, n, model):
    """ρ(θ_i) = (1/π) ∫ f cos θ_o dω_o with f = I_o / (I_p N·L): midpoint rule on the hemisphere."""
    theta = np.radians(theta_deg)
    to_light = np.array([np.sin(theta), 0.0, np.cos(theta)])
    directions, solid_angle = hemisphere()
    brdf_times_pi = lobe_values(to_light, directions, k_d, k_s, n, model) / np.cos(theta)
    return float(np.sum(brdf_times_pi * directions[:, 2] * solid_angle) / np.pi)


@pytest.mark.parametrize("n", [1.0, 10.0, 100.0])
@pytest.mark.parametrize("theta_deg", [0.0, 30.0, 60.0, 85.0])
def test_normalized_directional_albedo_never_exceeds_kd_plus_ks(theta_deg, n):
    albedo = directional_albedo(theta_deg, 0.3, 0.7, n, "normalized")
    assert albedo <= 1.0 * (1 + ALBEDO_QUADRATURE_REL)


@pytest.mark.parametrize("n", [1.0, 10.0, 100.0])
def test_normalized_albedo_at_normal_incidence_is_exactly_kd_plus_ks(n):
    # ∫ cos^(n+1) θ dω = 2π/(n + 2): the (n + 2)/2 factor makes the lobe's albedo k_s.
    assert directional_albedo(0.0, 0.3, 0.7, n, "normalized") == pytest.approx(1.0, rel=ALBEDO_QUADRATURE_REL)


def test_classic_model_exceeds_kd_plus_ks_at_grazing_incidence():
    # The classic intensity form divides its lobe by N·L in BRDF terms: a broad lobe
    # (n = 1) reflects more than k_d + k_s near grazing incidence.
    assert directional_albedo(80.0, 0.3, 0.7, 1.0, "classic") > 1.2


def _random_upper_directions(rng, count):
    v = rng.normal(size=(count, 3))
    v[:, 2] = np.abs(v[:, 2]) + 0.05
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def test_normalized_brdf_is_reciprocal():
    rng = np.random.default_rng(11)
    lights, viewers = _random_upper_directions(rng, 200), _random_upper_directions(rng, 200)
    forward = np.array([lobe_values(l, v[None, :], 0.2, 0.8, 30.0, "normalized")[0] / l[2] for l, v in zip(lights, viewers)])
    backward = np.array([lobe_values(v, l[None, :], 0.2, 0.8, 30.0, "normalized")[0] / v[2] for l, v in zip(lights, viewers)])
    np.testing.assert_allclose(forward, backward, rtol=KERNEL_REL, atol=ZERO_ABS)


def test_classic_form_is_not_reciprocal():
    l, v = np.array([0.6, 0.0, 0.8]), np.array([-0.8, 0.0, 0.6])
    forward = lobe_values(l, v[None, :], 0.0, 1.0, 1.0, "classic")[0] / l[2]
    backward = lobe_values(v, l[None, :], 0.0, 1.0, 1.0, "classic")[0] / v[2]
    assert abs(forward - backward) > 0.1 * forward


# -------------------------------------------------------------- RGB uplift ---


@pytest.mark.parametrize("rgb", [(0.8, 0.2, 0.1), (0.1, 0.5, 0.2), (0.2, 0.3, 0.9), (0.5, 0.5, 0.5), (0.02, 0.02, 0.03)])
def test_rgb_uplift_round_trips_under_d65(rgb):
    reflectance = sp.spectra.srgb_to_reflectance(rgb)
    d65 = sp.spectrum("illuminant:D65").on_grid(GRID)
    assert np.all((reflectance.values >= 0) & (reflectance.values <= 1))
    xyz = sp.spectral_to_xyz(reflectance.on_grid(GRID) * d65, GRID.wavelengths, white=d65)
    target = colour.RGB_to_XYZ(np.array(rgb), "sRGB")
    white_xy = colour.XYZ_to_xy(sp.spectral_to_xyz(d65, GRID.wavelengths, white=d65))
    delta_e = colour.delta_E(colour.XYZ_to_Lab(xyz, white_xy), colour.XYZ_to_Lab(target, white_xy), method="CIE 2000")
    assert delta_e < 0.1


def test_rgb_diffuse_in_a_scene():
    scene = sp.Scene.from_dict(
        {"lights": [{"type": "point", "position": [1, 1, 5]}], "materials": [{"name": "m", "diffuse": {"rgb": [0.8, 0.2, 0.1]}}]}
    )
    assert scene.materials[0].diffuse.name.startswith("rgb:")
    with pytest.raises(sp.SceneError, match=r"materials\[0\].diffuse.rgb"):
        sp.Scene.from_dict(
            {"lights": [{"type": "point", "position": [1, 1, 5]}], "materials": [{"name": "m", "diffuse": {"rgb": [1.2, 0.2, 0.1]}}]}
        )


@pytest.mark.parametrize(
    "specular, key, message",
    [
        ({"fresnel": "dielectric", "ior": "metal:Au"}, "specular.ior", "conductor"),
        ({"fresnel": "conductor", "ior": "metal:Pt"}, "specular.ior", "unknown metal"),
        ({"fresnel": "conductor"}, "specular.ior", "required"),
        ({"fresnel": "dielectric", "ior": {"wavelengths": [400, 300], "n": [1.5, 1.5]}}, "specular.ior", "increasing"),
        ({"fresnel": "conductor", "ior": {"wavelengths": [360, 830], "n": [1.5, 1.5], "k": [1, -1]}}, "specular.ior", "k must be ≥ 0"),
        ({"fresnel": "dielectric", "ior": {"wavelengths": [360, 830], "n": [1.5, float("nan")]}}, "specular.ior", "finite"),
        ({"fresnel": "dielectric", "ior": {"wavelengths": [400, 700], "n": [1.5, 1.5]}}, "specular.ior", "not the grid"),
        ({"fresnel": "dielectric", "ior": -1.5}, "specular.ior", "expected a number in"),
        ({"fresnel": "mirror", "ior": 1.5}, "specular.fresnel", "'schlick'"),
        ("phong", "specular", "expected 'constant'"),
    ],
)
def test_bad_specular_settings_name_the_key(specular, key, message):
    with pytest.raises(sp.SceneError, match=message) as error:
        sp.Scene.from_dict(
            {"lights": [{"type": "point", "position": [1, 1, 5]}], "materials": [{"name": "m", "specular": specular}]}, source="s.toml"
        )
    assert f"s.toml: materials[0].{key}" in str(error.value)


def test_cauchy_ior_and_constant_ior():
    scene = sp.Scene.from_dict(
        {
            "lights": [{"type": "point", "position": [1, 1, 5]}],
            "materials": [
                {"name": "a", "specular": {"fresnel": "dielectric", "ior": {"cauchy": [1.5046, 0.00420]}}},
                {"name": "b", "specular": {"fresnel": "dielectric", "ior": 1.33}},
            ],
        }
    )
    n, _ = scene.materials[0].ior.on_grid(GRID)
    assert n[500 - 360] == pytest.approx(1.5046 + 0.00420 / 0.5**2, rel=INTEGRATION_REL)
    assert np.all(scene.materials[1].ior.on_grid(GRID)[0] == 1.33)


def test_materials_scene_renders_metals_and_plastics(tmp_path):
    from spectral_phong.scene import builtin_scene_names, builtin_scene_path

    assert {"default", "materials"} <= set(builtin_scene_names())
    scene = sp.load_scene(builtin_scene_path("materials"))
    kinds = {m.specular for m in scene.materials}
    assert kinds == {"conductor", "dielectric"}
    assert {light.spectrum.name for light in scene.lights} == {"illuminant:D65", "illuminant:A"}
