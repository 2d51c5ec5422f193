"""Recursion beyond direct light: mirrors, dielectrics, emitters, the background, and what each method does with them."""

import math
from dataclasses import replace

import numpy as np
import pytest
from spectral_phong.validation.glass_furnace import furnace, furnace_cases, furnace_radiance

import spectral_phong as sp
from spectral_phong.colorimetry import delta_e_2000
from spectral_phong.fresnel import normal_incidence_reflectance, refractive_index
from spectral_phong.geometry import trace
from spectral_phong.methods import METHODS
from spectral_phong.methods.strategies import FactorizedStrategy
from spectral_phong.pipeline import auto_method
from spectral_phong.scene import builtin_scene_path, load_scene

from .tolerances import INTEGRATION_REL, ZERO_ABS

D65 = sp.spectrum("illuminant:D65")
GRID = sp.REFERENCE_GRID.wavelengths
# A hero estimate's mean over seeds is compared with reference within this many of its standard errors.
STANDARD_ERRORS = 4.0


def xyz_of(values: np.ndarray) -> np.ndarray:
    """XYZ of a radiance spectrum on the 1 nm grid, the D65 white giving Y = 1 (colour-science's integration)."""
    return sp.spectral_to_xyz(values, GRID, white=D65.on_grid())


def scene_of(materials, objects, **sections):
    data = {"render": {"width": 8, "height": 8, "spectral_step": 0, "white": "illuminant:D65"}, "materials": materials,
            "objects": objects} | sections
    return sp.Scene.from_dict(data, source="test")


def prepare_transport(scene, method, spectral, hero_policy="refraction"):
    """The method's set-up of a recursive render (hero with its dispersion policy)."""
    chosen = METHODS[method]
    if method == "hero":
        chosen = replace(chosen, strategy=replace(chosen.strategy, policy=hero_policy))
    return chosen.prepare(scene, spectral)


def glass_scene(width, *changes):
    return load_scene(builtin_scene_path("glass"), [f"render.width={width}", f"render.height={width * 9 // 16}", *changes])


@pytest.mark.parametrize(
    "material, key",
    [
        ({"k_t": 1.0}, "materials[0].ior"),
        ({"k_t": 0.6, "k_r": 0.6, "ior": 1.5}, "materials[0].k_t"),
        ({"k_t": 1.0, "ior": 1.5, "absorption": {"wavelengths": [400, 700], "values": [0.5, -0.1]}}, "materials[0].absorption"),
        ({"k_t": 1.0, "ior": "metal:Au"}, "materials[0].ior"),
        ({"absorption": "constant:1"}, "materials[0].absorption"),
    ],
    ids=["k_t without ior", "k_r + k_t > 1", "negative absorption", "conducting ior", "absorption without k_t"],
)
def test_bad_recursive_materials_name_the_key(material, key):
    with pytest.raises(sp.SceneError) as error:
        scene_of([{"name": "glass"} | material], [{"type": "sphere", "center": [0, 0, 0], "radius": 1, "material": "glass"}])
    assert error.value.key == key


def test_an_open_mesh_cannot_be_a_dielectric():
    models = builtin_scene_path("glass").parent
    with pytest.raises(sp.SceneError, match="not closed") as error:
        sp.Scene.from_dict({"materials": [{"name": "glass", "k_t": 1.0, "ior": 1.5}],
                            "objects": [{"type": "mesh", "path": "models/chart.ply", "material": "glass"}],
                            "lights": [{"position": [0, 0, 5]}]}, source="test", base_dir=models)
    assert error.value.key == "objects[0].path"


def test_a_recursive_scene_refuses_gouraud_shading():
    models = builtin_scene_path("glass").parent
    with pytest.raises(sp.SceneError, match="gouraud"):
        sp.Scene.from_dict({"materials": [{"name": "mirror", "k_r": 1.0}],
                            "objects": [{"type": "mesh", "path": "models/icosahedron.ply", "material": "mirror",
                                         "shading": "gouraud"}],
                            "lights": [{"position": [0, 0, 5]}]}, source="test", base_dir=models)


def test_an_inward_wound_dielectric_mesh_is_turned_outwards():
    models = builtin_scene_path("glass").parent
    scene = sp.Scene.from_dict({"materials": [{"name": "glass", "k_t": 1.0, "ior": 1.5}],
                                "objects": [{"type": "mesh", "path": "models/prism.ply", "material": "glass", "rotate": [180, 0, 0],
                                             "smooth": False, "shading": "flat"}],
                                "lights": [{"position": [0, 0, 5]}]}, source="test", base_dir=models)
    mesh = scene.objects[0]
    a, b, c = (mesh.vertices[mesh.triangles[:, i]] for i in range(3))
    assert np.einsum("ij,ij->", a, np.cross(b, c)) > 0.0


def test_scenes_without_mirrors_glass_emitters_or_background_take_the_direct_path():
    for name in ("default", "materials", "meshes", "textured"):
        assert not load_scene(builtin_scene_path(name)).recursive, name
    result = sp.render(load_scene(builtin_scene_path("default"), ["render.width=16", "render.height=16"]), "reference")
    assert "recursion" not in result.reason and result.truncation_bound == 0.0


def test_the_background_is_a_key_the_command_line_can_set():
    scene = glass_scene(8, "background.intensity=0.5", "background.spectrum=illuminant:A")
    assert scene.background.intensity == 0.5 and scene.background.spectrum.name.endswith("A")
    with pytest.raises(sp.SceneError, match="intensity"):
        glass_scene(8, "background.intensity=-1")


def test_an_emitter_of_the_white_at_intensity_one_has_y_one():
    scene = scene_of([{"name": "lamp", "k_a": 0, "k_d": 0, "k_s": 0, "emission": "illuminant:D65"}],
                     [{"type": "sphere", "center": [0, 0, 0], "radius": 3, "material": "lamp"}],
                     camera={"position": [0, 0, 6], "look_at": [0, 0, 0], "fov": 20})
    xyz = sp.render(scene, "reference").xyz
    np.testing.assert_allclose(xyz, np.broadcast_to(xyz_of(D65.on_grid()), xyz.shape), rtol=INTEGRATION_REL)
    assert abs(xyz[..., 1].mean() - 1.0) < INTEGRATION_REL


def test_a_gold_mirror_reflects_a_gold_tinted_background():
    """Seen straight on, the mirror's weight is gold's normal-incidence reflectance |(n − 1)/(n + 1)|² per λ."""
    scene = scene_of([{"name": "gold", "k_a": 0, "k_d": 0, "k_s": 0, "k_r": 1.0,
                       "specular": {"fresnel": "conductor", "ior": "metal:Au"}}],
                     [{"type": "plane", "point": [0, 0, 0], "normal": [0, 0, 1], "material": "gold"}],
                     camera={"type": "orthographic", "position": [0, 0, 3], "look_at": [0, 0, 0], "height": 1.0},
                     background={"intensity": 1.0})
    n, k = refractive_index("metal:Au").on_grid()
    expected = xyz_of(D65.on_grid() * normal_incidence_reflectance(n, k))
    xyz = sp.render(scene, "reference").xyz
    np.testing.assert_allclose(xyz, np.broadcast_to(expected, xyz.shape), rtol=1e-6)  # the F table's sampling of n, k: none here
    assert expected[0] / expected[2] > 1.5  # gold: far more long-wave light than short


def test_a_shadow_through_glass_is_filtered_by_its_straight_line_transmittance():
    """A floor point under a glass ball, light straight above: k_d I_p O_d (1 − F(0°))² e^(−σ 2r)."""
    sigma, radius = 0.7, 0.5
    scene = scene_of([{"name": "floor", "diffuse": "constant:1", "k_a": 0, "k_d": 1.0, "k_s": 0},
                      {"name": "glass", "k_a": 0, "k_d": 0, "k_s": 0, "k_t": 1.0, "ior": 1.5, "absorption": f"constant:{sigma}"}],
                     [{"type": "plane", "point": [0, 0, 0], "normal": [0, 0, 1], "material": "floor"},
                      {"type": "sphere", "center": [0, 0, 2], "radius": radius, "material": "glass"}],
                     camera={"type": "orthographic", "position": [4, 0, 4], "look_at": [0, 0, 0], "up": [0, 0, 1], "height": 0.01},
                     lights=[{"type": "directional", "direction": [0, 0, 1]}])
    xyz = sp.render(replace(scene, render=replace(scene.render, width=1, height=1)), "reference").xyz[0, 0]
    f0 = ((1.5 - 1.0) / (1.5 + 1.0)) ** 2
    np.testing.assert_allclose(xyz, xyz_of(D65.on_grid()) * (1 - f0) ** 2 * np.exp(-2 * sigma * radius), rtol=1e-12)


def test_a_camera_inside_glass_sees_the_furnace_within_the_bound():
    scene = furnace({"k_t": 1.0, "ior": "glass:BK7"}, 12, {"position": [0.2, 0.1, 0.3], "look_at": [0, 0, -1]})
    result = sp.render(scene, "reference")
    background = xyz_of(D65.on_grid())
    assert np.all(np.isfinite(result.xyz))
    assert np.max(np.abs(result.xyz - background)) <= result.truncation_bound + 1e-12
    assert result.truncation_bound < 0.05


@pytest.mark.parametrize("case, scene", list(furnace_cases(12)), ids=lambda value: value if isinstance(value, str) else "")
def test_at_the_default_limits_lossless_spheres_vanish_in_the_furnace(case, scene):
    """A weak branch is traced to its next surface, so the long chains of internal reflections that a
    depth limit cut (rims darker by several percent) leave out under 1e-3 of the background's Y = 1."""
    result = sp.render(scene, "reference", spectral=False)
    error = np.max(np.abs(result.xyz - furnace_radiance()))
    assert error <= result.truncation_bound + 1e-12
    assert error < 1e-3


def test_glass_seen_from_inside_an_emitting_sphere_is_invisible():
    """Inside a sphere that emits E all round, a lossless glass ball weighs F + (1 − F) = 1: every pixel is E."""
    scene = scene_of([{"name": "room", "k_a": 0, "k_d": 0, "k_s": 0, "emission": "illuminant:D65"},
                      {"name": "glass", "k_a": 0, "k_d": 0, "k_s": 0, "k_t": 1.0, "ior": 1.6}],
                     [{"type": "sphere", "center": [0, 0, 0], "radius": 5, "material": "room"},
                      {"type": "sphere", "center": [0, 0, -1], "radius": 0.8, "material": "glass"}],
                     camera={"position": [0, 0, 2], "look_at": [0, 0, -1], "fov": 50}, render={"width": 12, "height": 12,
                     "spectral_step": 0, "white": "illuminant:D65", "max_depth": 10})
    result = sp.render(scene, "reference")
    assert np.max(np.abs(result.xyz - xyz_of(D65.on_grid()))) <= result.truncation_bound + 1e-12


def test_truncation_by_min_weight_stays_inside_its_bound():
    deep = sp.render(glass_scene(32, "render.max_depth=10", "render.min_weight=0"), "reference").xyz
    cut = sp.render(glass_scene(32, "render.max_depth=10", "render.min_weight=0.3"), "reference")
    difference = np.max(np.abs(cut.xyz - deep))
    assert 0.0 < difference <= cut.truncation_bound
    assert "truncation ≤" in cut.reason and "of the white's Y" in cut.reason


def test_a_visible_truncation_says_which_settings_trace_further():
    """A k_r = 1 mirror in a background of Y = 1 at max_depth 0 leaves its reflection out: a bound of the order of 1,
    which the reason calls visible, naming both limits; at the defaults the same scene's bound is 0 and says nothing."""
    def mirror(render):
        return scene_of([{"name": "mirror", "k_r": 1.0, "k_a": 0, "k_d": 0, "k_s": 0}],
                        [{"type": "sphere", "center": [0, 0, 0], "radius": 1, "material": "mirror"}],
                        background={"spectrum": "illuminant:D65", "intensity": 1.0},
                        render={"width": 8, "height": 8, "spectral_step": 0, "white": "illuminant:D65"} | render)
    cut = sp.render(mirror({"max_depth": 0}), "reference")
    assert cut.truncation_bound > 0.5
    assert "visible; raise render.max_depth (0) or lower render.min_weight (3e-05)" in cut.reason
    traced = sp.render(mirror({}), "reference")
    assert traced.truncation_bound == 0.0 and "visible" not in traced.reason


@pytest.mark.parametrize("attenuation, cause", [
    ("none", "material 'mirror' passes on all it receives (k_r + k_t = 1)"),
    ("inverse_square", "light 0 has inverse_square attenuation"),
])
def test_an_unbounded_truncation_names_its_own_cause(attenuation, cause):
    scene = scene_of([{"name": "mirror", "k_r": 1.0, "k_d": 0.2, "k_s": 0.0}],
                     [{"type": "sphere", "center": [0, 0, 0], "radius": 1, "material": "mirror"}],
                     lights=[{"position": [3, 3, 5], "attenuation": attenuation}],
                     render={"width": 8, "height": 8, "spectral_step": 0, "max_depth": 0})
    result = sp.render(scene, "reference")
    assert math.isinf(result.truncation_bound) and cause in result.reason
    assert ("attenuation" in result.reason) == (attenuation != "none")


def test_factorized_is_refused_on_a_recursive_scene_and_auto_passes_it_over():
    scene = glass_scene(16)
    with pytest.raises(sp.SceneError, match="cannot describe this scene's paths .the dielectric 'BK7' disperses"):
        sp.render(scene, "factorized")
    chosen = sp.render(scene)
    assert chosen.method != "factorized" and "recursion" in chosen.reason


def test_auto_measures_adaptive_on_rows_through_dispersive_glass_and_the_others_where_it_does_not_disperse():
    _, method, reason = auto_method(glass_scene(16), spectral=False)
    assert method == "adaptive" and "full rows through its dispersive glass" in reason
    _, method, reason = auto_method(glass_scene(16, "render.tolerance=1e-9"), spectral=False)
    assert method == "reference" and "dispersive dielectric 'BK7'" in reason and "adaptive (step 2 nm" in reason
    _, method, reason = auto_method(glass_scene(16, "materials.BK7.ior=1.52"), spectral=False)
    assert method not in ("reference", "adaptive") and "measured ΔE2000" in reason


def test_adaptive_at_every_nm_is_reference():
    scene = glass_scene(40, "render.step=1", "render.dispersion_step=1", "render.spectral_step=5")
    adaptive, reference = sp.render(scene, "adaptive"), sp.render(scene, "reference")
    # The same 1 nm paths, the same arithmetic but for the balance of the coarse weights (1 to rounding).
    np.testing.assert_allclose(adaptive.xyz, reference.xyz, rtol=INTEGRATION_REL, atol=ZERO_ABS)
    np.testing.assert_allclose(adaptive.spectral, reference.spectral, rtol=1e-5, atol=1e-7)  # float32 bands


def test_adaptive_converges_through_the_prism_where_grid_does_not():
    scene = glass_scene(96, "render.spectral_step=0")
    reference, white = sp.render(scene, "reference").xyz, scene.white_xyz()
    dispersive = np.isin(scene_materials_hit(scene), [0])

    def largest_error(method, **settings):
        xyz = sp.render(replace(scene, render=replace(scene.render, **settings)), method).xyz
        return float(delta_e_2000(xyz, reference, white)[dispersive].max())

    grid = largest_error("grid", step_nm=2.0)
    adaptive = [largest_error("adaptive", step_nm=step, dispersion_step_nm=stride) for step, stride in ((5.0, 16), (2.0, 8))]
    # grid at 2 nm misplaces each fringe's edges by up to a nm; adaptive finds them on the 1 nm grid and interpolates
    # only where its midpoint check holds, so through the prism it stays under a tenth of auto's default tolerance.
    assert grid > 0.5 and max(adaptive) < 0.01


def _sampled_throughout(illumination):
    """``illumination`` with every path node shaded sample by sample, none through the precomputed sums."""
    return replace(illumination, paths=illumination.paths._replace(
        emission_outputs=np.empty((0, 0)), background_outputs=np.empty(0), cap_outputs=np.empty(0)))


def _rows(illumination, scene):
    settings = scene.render
    n_pixels = settings.width * settings.height
    xyz, bound = np.zeros((n_pixels, 3)), np.zeros(n_pixels)
    spectral = np.zeros((n_pixels, illumination.band_centres.size), np.float32)
    illumination.render_rows(scene, settings.width, settings.height, 0, settings.height, xyz, spectral, bound)
    return xyz, spectral, bound


@pytest.mark.parametrize("method", ["reference", "grid", "quadrature", "rgb"])
def test_a_path_of_scalar_weight_adds_the_sums_its_samples_would(method):
    # Each term of a path whose weight is one number over the samples is added as its precomputed sum over them: the
    # same sum in another order, so equal to float rounding (the bands are float32), on mirrors, clear glass, emitters,
    # a checker and Schlick's W, and on gold, absorbing glass and the prism, whose paths are partly sampled.
    for scene in (scalar_path_scene(size=16), glass_scene(32, "render.spectral_step=20")):
        illumination = prepare_transport(scene, method, spectral=True)
        summed, sampled = _rows(illumination, scene), _rows(_sampled_throughout(illumination), scene)
        np.testing.assert_allclose(summed[0], sampled[0], rtol=1e-12, atol=ZERO_ABS)
        np.testing.assert_allclose(summed[1], sampled[1], rtol=1e-5, atol=1e-7)
        np.testing.assert_allclose(summed[2], sampled[2], rtol=1e-12, atol=ZERO_ABS)


def test_adaptive_sums_a_scalar_weighted_path_on_the_1_nm_grid():
    # Unshadowed (and unlit by the slit, whose shadow rays cross glass), the floor seen directly is lit along paths of
    # scalar weight: adaptive adds their terms' 1 nm sums,
    # reference's to rounding, where its coarse nodes alone (the sampled evaluation at 5 nm) err by far more.
    scene = glass_scene(32, "render.spectral_step=0", "lights.0.shadows=false", "render.light_samples=0")
    floor = (scene_materials_hit(scene) == [m.name for m in scene.materials].index("floor")).reshape(-1)
    reference = sp.render(scene, "reference", spectral=False).xyz.reshape(-1, 3)[floor]
    illumination = prepare_transport(scene, "adaptive", spectral=False)
    summed, sampled = _rows(illumination, scene)[0][floor], _rows(_sampled_throughout(illumination), scene)[0][floor]
    np.testing.assert_allclose(summed, reference, rtol=1e-12, atol=ZERO_ABS)
    assert np.abs(sampled - reference).max() > 1e-6 * np.abs(reference).max()


def test_adaptive_is_grid_where_nothing_disperses():
    for scene in (scalar_path_scene(), load_scene(builtin_scene_path("default"), ["render.width=16", "render.height=16"])):
        scene = replace(scene, render=replace(scene.render, step_nm=10.0))
        assert not scene.recursive or not any(m.dispersive for m in scene.materials)
        np.testing.assert_array_equal(sp.render(scene, "adaptive").xyz, sp.render(scene, "grid").xyz)
        assert "adaptive" not in auto_method(scene, spectral=False)[1]


def scene_materials_hit(scene):
    """The material each camera ray meets first (-1: none), as an image."""
    settings = scene.render
    buffer = trace(scene.camera, scene.objects, scene.lights, settings.width, settings.height, soup=scene.triangle_soup,
                   uv_repeat=scene.uv_repeat)
    return buffer.material_id.reshape(settings.height, settings.width)


def scalar_path_scene(max_depth=6, size=24):
    """Mirrors of constant W, clear glass of constant n, an emitter and a background over a checker floor, two lights."""
    return sp.Scene.from_dict({
        "render": {"width": size, "height": size, "spectral_step": 20, "white": "illuminant:D65", "max_depth": max_depth,
                   "min_weight": 0.0},
        "camera": {"position": [0.5, 1.6, 5.0], "look_at": [0, 0.3, 0], "fov": 45},
        "ambient": {"intensity": 0.1},
        "background": {"spectrum": "illuminant:A", "intensity": 0.3},
        "lights": [{"type": "directional", "direction": [0.3, 1.0, 0.4]},
                   {"position": [-2, 3, 1], "spectrum": "illuminant:FL11", "attenuation": {"model": "offset", "c": 1.0}}],
        "materials": [
            {"name": "mirror", "k_a": 0.0, "k_d": 0.1, "k_s": 0.0, "k_r": 0.8},
            {"name": "glass", "k_a": 0.0, "k_d": 0.0, "k_s": 0.0, "k_t": 1.0, "ior": 1.5},
            {"name": "glossy", "diffuse": "colorchecker:red", "k_s": 0.5, "n": 30, "specular": "schlick"},
            {"name": "lamp", "k_a": 0.0, "k_d": 0.0, "k_s": 0.0, "emission": "illuminant:D65", "emission_intensity": 2.0},
            {"name": "floor", "diffuse": {"checker": ["colorchecker:white", "colorchecker:blue"], "scale": 0.5}, "k_s": 0.0},
        ],
        "objects": [
            {"type": "sphere", "center": [-0.6, 0.7, 0], "radius": 0.6, "material": "glossy"},
            {"type": "sphere", "center": [0.8, 0.5, 0.5], "radius": 0.5, "material": "glass"},
            {"type": "sphere", "center": [0.0, 2.5, -2], "radius": 0.3, "material": "lamp"},
            {"type": "plane", "point": [0, 0, -2.5], "normal": [0, 0, 1], "material": "mirror"},
            {"type": "plane", "point": [0, 0, 0], "normal": [0, 1, 0], "material": "floor"},
        ],
    }, source="test")


def test_factorized_is_the_reference_where_every_path_weight_is_a_scalar():
    """The same sum of spectral products in another order: float rounding, and the checker's rank-2 basis is exact."""
    scene = scalar_path_scene()
    reference, factorized = sp.render(scene, "reference"), sp.render(scene, "factorized")
    np.testing.assert_allclose(factorized.xyz, reference.xyz, rtol=1e-9, atol=ZERO_ABS)
    np.testing.assert_allclose(factorized.spectral, reference.spectral, rtol=1e-5, atol=1e-6)  # float32 bands
    assert factorized.truncation_bound == pytest.approx(reference.truncation_bound, rel=0.05)
    _, method, reason = auto_method(replace(scene, render=replace(scene.render, width=512, height=512)), spectral=False)
    assert method == "factorized" and "exact" in reason


def test_factorized_truncation_bound_holds():
    deep = sp.render(scalar_path_scene(max_depth=12), "reference").xyz
    shallow = sp.render(scalar_path_scene(max_depth=1), "factorized")
    assert 0.0 < np.max(np.abs(shallow.xyz - deep)) <= shallow.truncation_bound


@pytest.mark.parametrize("method, coarse, fine", [("grid", {"step_nm": 20.0}, {"step_nm": 2.0}),
                                                  ("quadrature", {"samples": 4}, {"samples": 24})])
def test_the_approximate_methods_converge_on_a_recursive_scene(method, coarse, fine):
    scene = scalar_path_scene()
    reference = sp.render(scene, "reference", spectral=False).xyz
    white = scene.white_xyz()
    errors = [float(np.max(delta_e_2000(sp.render(replace(scene, render=replace(scene.render, **changes)), method,
                                                     spectral=False).xyz, reference, white))) for changes in (coarse, fine)]
    # Measured 16 → 0.10 (grid) and 8.8 → 0.05 (quadrature); 0.5 is half a just-noticeable difference.
    assert errors[1] < errors[0] and errors[1] < 0.5, errors


def test_grid_at_1_nm_is_the_reference_on_a_recursive_scene():
    scene = glass_scene(24)
    reference = sp.render(scene, "reference").xyz
    grid = sp.render(replace(scene, render=replace(scene.render, step_nm=1.0)), "grid").xyz
    np.testing.assert_allclose(grid, reference, rtol=1e-12, atol=ZERO_ABS)


@pytest.mark.parametrize("method", [name for name, m in METHODS.items() if not isinstance(m.strategy, FactorizedStrategy)])
def test_every_sampled_method_renders_the_glass_scene_finite(method):
    result = sp.render(glass_scene(24), method)
    assert np.all(np.isfinite(result.xyz)) and np.all(result.xyz[..., 1] >= -ZERO_ABS)


def _hero_seeds(scene, seeds, policy):
    """(seeds, H, W, 3) hero renders of ``scene`` with the dispersion policy ``policy``."""
    width, height = scene.render.width, scene.render.height
    images = []
    for seed in range(seeds):
        seeded = replace(scene, render=replace(scene.render, seed=seed, samples=4))
        illumination = prepare_transport(seeded, "hero", False, hero_policy=policy)
        xyz, bound = np.empty((width * height, 3)), np.empty(width * height)
        illumination.render_rows(seeded, width, height, 0, height, xyz, np.empty((width * height, 0), np.float32), bound)
        images.append(xyz.reshape(height, width, 3))
    return np.array(images)


def test_hero_is_unbiased_on_the_glass_scene_and_quieter_than_dropping_at_every_dispersive_hit():
    scene = glass_scene(48)
    reference = sp.render(scene, "reference").xyz
    hero = _hero_seeds(scene, 24, "refraction")
    # The image mean of each seed is an independent estimate; its spread over seeds gives the standard error.
    means = hero[..., 1].mean(axis=(1, 2))
    error = abs(means.mean() - reference[..., 1].mean())
    assert error <= STANDARD_ERRORS * means.std(ddof=1) / np.sqrt(len(means))
    # Per pixel too, over the brighter pixels (the rainbow, the slit, the lit floor).
    bright = reference[..., 1] > 0.2
    pixel_error = np.abs(hero[..., 1].mean(axis=0) - reference[..., 1])[bright]
    pixel_standard_error = hero[..., 1].std(axis=0, ddof=1)[bright] / np.sqrt(len(hero))
    assert np.mean(pixel_error <= STANDARD_ERRORS * pixel_standard_error + ZERO_ABS) > 0.95
    dropped_at_hit = _hero_seeds(scene, 24, "hit")
    prisms = slice(None), slice(None), slice(scene.render.width // 5, scene.render.width * 9 // 20)  # the prisms' columns
    assert hero[prisms].var(axis=0).sum() < dropped_at_hit[prisms].var(axis=0).sum()


@pytest.mark.parametrize(
    "glass",
    [
        {"k_t": 1.0, "ior": 40.0},                                    # F near 1 everywhere
        {"k_t": 1.0, "ior": 0.6},                                     # n < 1: total reflection entering at grazing
        {"k_t": 0.5, "k_r": 0.5, "ior": "glass:BK7", "absorption": "constant:1e6"},  # opaque by absorption
        {"k_t": 0.9, "ior": {"cauchy": [1.5, 0.5]}, "k_s": 0.1, "n": 1e6},  # strong dispersion, a needle lobe
    ],
    ids=["n 40", "n 0.6", "absorption 1e6", "strong dispersion"],
)
def test_extreme_dielectrics_stay_finite_at_grazing_views(glass):
    """A half-space of glass seen at grazing incidence, and a glass ball sitting on it, lit at grazing."""
    scene = scene_of([{"name": "glass", "k_a": 0.0, "k_d": 0.0, "k_s": 0.0} | glass, {"name": "floor", "diffuse": "constant:0.5"}],
                     [{"type": "plane", "point": [0, 0, 0], "normal": [0, 1, 0], "material": "glass"},
                      {"type": "sphere", "center": [0, 0.5, 0], "radius": 0.5, "material": "glass"},
                      {"type": "plane", "point": [0, 0, -3], "normal": [0, 0, 1], "material": "floor"}],
                     camera={"position": [0, 1e-6, 4], "look_at": [0, 0, 0], "fov": 60},
                     lights=[{"type": "directional", "direction": [1, 1e-9, 0]}], background={"intensity": 1.0},
                     render={"width": 16, "height": 16, "spectral_step": 10, "white": "illuminant:D65", "max_depth": 8})
    for method in ("reference", "hero", "quadrature"):
        result = sp.render(scene, method)
        assert np.all(np.isfinite(result.xyz)), method
        assert result.spectral is None or np.all(np.isfinite(result.spectral))
        assert np.isfinite(result.truncation_bound) and result.truncation_bound >= 0.0


def test_adaptive_looks_a_texture_up_where_the_interpolated_path_lands():
    from spectral_phong._kernels.texture import TEXTURE_COLUMNS, TEXTURE_HEIGHT, TEXTURE_LEVELS, TEXTURE_RANK, TEXTURE_WIDTH
    from spectral_phong._kernels.transport import _AMBIENT, _CHORD_TEXELS, _LEAVES, _interpolated, _on_chord

    layout = np.zeros((1, TEXTURE_COLUMNS))
    layout[0, TEXTURE_WIDTH], layout[0, TEXTURE_HEIGHT], layout[0, TEXTURE_RANK], layout[0, TEXTURE_LEVELS] = 8, 8, 1, 1
    reflects = np.arange(64) % 8 < 4  # the left half of every row reflects, the right does not
    texels = np.where(reflects, 1.0, 0.0)[:, None]
    n_samples = 17
    basis, ambient = np.full((1, 1, n_samples), 0.5), np.linspace(1.0, 2.0, n_samples)
    # One ambient term on the texture, recorded by the paths at samples 0, 8 and 16, landing at u = 0.1, 0.5, 0.9.
    leaves = (np.full((n_samples, _LEAVES), _AMBIENT), np.zeros((n_samples, _LEAVES)), np.zeros((n_samples, _LEAVES)),
              np.zeros((n_samples, _LEAVES), dtype=np.int64), np.zeros((n_samples, _LEAVES), dtype=np.int64),
              np.zeros((n_samples, _LEAVES, 3)))  # landings (u, v, footprint): footprint 0, unfiltered
    for sample, u in ((0, 0.1), (8, 0.5), (16, 0.9)):
        leaves[2][sample, 0], leaves[5][sample, 0] = 2.0, (u, 0.5, 0.0)
    spectra = (np.zeros((1, n_samples)), np.zeros(n_samples), ambient, np.zeros((1, n_samples)), np.zeros((1, n_samples)),
               layout, texels, basis, np.zeros((1, 1)))
    # through the coefficients, and through a palette of the two distinct texels' reflectances (0 and 0.5)
    palettes = ((np.empty(0, dtype=np.int64), np.empty((0, 0))),
                (np.where(reflects, 1, 0).astype(np.int64), np.stack([np.zeros(n_samples), np.full(n_samples, 0.5)])))
    for texel_palette, palette in palettes:
        out = np.zeros(n_samples)
        _interpolated(leaves, 1, 0, 8, 16, 1, 16, *spectra, texel_palette, palette, out, 0)
        # Where the path between lands on the left half the term is 2 × 0.5 × ambient, on the right 0: the texture is
        # read at the interpolated landing, not blended between the endpoints' reflectances (0.875 and 0.125 of it).
        assert out[2] == pytest.approx(ambient[2]) and out[14] == 0.0
        assert out[8] == 0.0  # the middle path's own sample is left to it
    assert _on_chord(leaves, 1, 0, 8, 16, layout)
    leaves[5][8, 0, 0] = 0.5 + 0.5 * _CHORD_TEXELS / 8  # the middle landing half the allowed bend off the chord
    assert _on_chord(leaves, 1, 0, 8, 16, layout)
    leaves[5][8, 0, 0] = 0.5 + 2.0 * _CHORD_TEXELS / 8  # twice the allowed bend: not interpolated
    assert not _on_chord(leaves, 1, 0, 8, 16, layout)


def test_a_textures_palette_holds_each_texels_reflectance_at_the_methods_samples(monkeypatch):
    # The ColorChecker floor (an EXR of 25 distinct texels) and a checker: each texel's palette row is its
    # reflectance (Texture.reflectance: its coefficients times its basis read at the wavelengths) to rounding.
    from spectral_phong import texture as textures

    for scene in (glass_scene(16), scalar_path_scene(size=8)):
        sampling = METHODS["reference"].spectra(scene)[0]
        texel_palette, palette = textures.texture_palette(scene.textures, sampling.texture_basis)
        offset = 0
        for texture in scene.textures:
            height, width = texture.shape
            rows = texel_palette[offset:offset + height * width]
            assert np.unique(rows).size == texture.distinct.size < height * width
            for flat in range(0, height * width, 7):
                np.testing.assert_allclose(palette[rows[flat]], texture.reflectance(*divmod(flat, width), sampling.wavelengths),
                                           rtol=1e-12, atol=ZERO_ABS)
            offset += height * width
        monkeypatch.setattr(textures, "_PALETTE_TEXELS", 1)  # too many distinct texels: none
        texel_palette, palette = textures.texture_palette(scene.textures, sampling.texture_basis)
        assert np.all(texel_palette == -1) and palette.shape == (0, sampling.wavelengths.size)
        monkeypatch.undo()


@pytest.mark.parametrize("method", ["reference", "adaptive", "hero"])
def test_a_render_through_the_palette_is_one_through_the_coefficients(method):
    # The palette blends the four texels' reflectances where the coefficients path blends their coefficients and then
    # sums the basis: the same products in another order, equal to rounding (the bands are float32).
    scene = glass_scene(32, "render.spectral_step=20", "render.samples=4")
    illumination = prepare_transport(scene, method, spectral=True)
    assert illumination.paths.palette.shape[0] > 0
    without = replace(illumination, paths=illumination.paths._replace(texel_palette=np.empty(0, dtype=np.int64),
                                                                      palette=np.empty((0, 0))))
    paletted, coefficients = _rows(illumination, scene), _rows(without, scene)
    np.testing.assert_allclose(paletted[0], coefficients[0], rtol=1e-12, atol=ZERO_ABS)
    np.testing.assert_allclose(paletted[1], coefficients[1], rtol=1e-5, atol=1e-7)
    np.testing.assert_allclose(paletted[2], coefficients[2], rtol=1e-12, atol=ZERO_ABS)


@pytest.mark.parametrize("method", ["adaptive", "hero"])
def test_a_single_row_shared_out_over_the_threads_is_that_row_of_the_whole_render(method):
    # A range of fewer bands than threads (auto's rows through the glass) shares each band's pixels out instead of
    # giving each thread whole bands: the same arithmetic per pixel, so the same bits.
    from spectral_phong.pipeline import prepare_render, render_rows

    scene = glass_scene(48, "render.spectral_step=20")
    prepared = prepare_render(scene, method, "test", True)
    whole = render_rows(prepared, 0, scene.render.height)
    for row in (0, scene.render.height // 2, scene.render.height - 1):
        alone = render_rows(prepared, row, row + 1)
        np.testing.assert_array_equal(alone.xyz[0], whole.xyz[row])
        np.testing.assert_array_equal(alone.spectral[0], whole.spectral[row])
