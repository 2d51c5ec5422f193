"""The evaluation methods against the reference: exactness, convergence, bias, known failure, auto."""

from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import spectral_phong as sp
from spectral_phong.colorimetry import delta_e_2000
from spectral_phong.fresnel import (
    FRESNEL_TABLE_ERROR,
    RefractiveIndex,
    fresnel_reflectance,
    fresnel_table,
    fresnel_table_intervals,
    refractive_index,
)
from spectral_phong.methods import choose_method, emitter_rule, factorized_terms, gauss_rule, grid_for_step, sampling_for
from spectral_phong.pipeline import _probe as auto_probe
from spectral_phong.pipeline import _render, auto_method
from spectral_phong.scene import builtin_scene_path

from .tolerances import (
    FACTORIZED_REL,
    FRESNEL_TABLE_REL,
    HERO_STANDARD_ERRORS,
    QUADRATURE_EXACT_REL,
    ZERO_ABS,
)

GRID = sp.REFERENCE_GRID
LIGHTS = ["illuminant:D65", "illuminant:A", "illuminant:FL11", "illuminant:LED-B1", "blackbody:3200", "monochromatic:589"]
PATCHES = ["colorchecker:red", "colorchecker:blue sky", "colorchecker:yellow green", "colorchecker:white", "constant:0.5"]


def with_render(scene, **changes):
    return replace(scene, render=replace(scene.render, **changes))


@st.composite
def random_scenes(draw, speculars=("constant", "schlick")):
    """Spheres over a plane, 1–3 point or directional lights, random Phong materials."""
    lights = []
    for _ in range(draw(st.integers(1, 3))):
        spectrum = draw(st.sampled_from(LIGHTS))
        if draw(st.booleans()):
            lights.append({"type": "directional", "direction": draw(st.sampled_from([[0.3, 1, 0.5], [-1, 0.6, 0.2], [0, 1, 0]])),
                           "spectrum": spectrum, "intensity": draw(st.floats(0.1, 2.0))})
        else:
            attenuation = draw(st.sampled_from(["none", "inverse_square", {"model": "offset", "c": 1.0},
                                                {"model": "foley", "c1": 1.0, "c2": 0.1, "c3": 0.01}]))
            lights.append({"type": "point", "position": [draw(st.floats(-4, 4)), draw(st.floats(2, 6)), draw(st.floats(-1, 5))],
                           "spectrum": spectrum, "attenuation": attenuation})
    materials = []
    for index in range(2):
        specular = draw(st.sampled_from(speculars))
        if specular == "conductor":
            specular = {"fresnel": "conductor", "ior": draw(st.sampled_from(["metal:Au", "metal:Cu", "metal:Al"]))}
        elif specular == "dielectric":
            specular = {"fresnel": "dielectric", "ior": "glass:BK7"}
        elif specular == "schlick" and draw(st.booleans()):
            specular = {"fresnel": "schlick", "ior": draw(st.sampled_from(["metal:Au", "glass:BK7"]))}
        k_d = draw(st.floats(0.0, 1.0))
        materials.append({"name": f"m{index}", "diffuse": draw(st.sampled_from(PATCHES)), "k_a": draw(st.floats(0, 1)),
                          "k_d": k_d, "k_s": draw(st.floats(0.0, 1.0 - k_d)), "n": draw(st.floats(0, 300)), "specular": specular,
                          "model": draw(st.sampled_from(["classic", "normalized"]))})
    return sp.Scene.from_dict({
        "render": {"width": 24, "height": 18, "spectral_step": 20},
        "camera": {"position": [0, 2, 6], "look_at": [0, 0.5, 0], "fov": 50},
        "ambient": {"spectrum": draw(st.sampled_from(LIGHTS[:5])), "intensity": draw(st.floats(0, 0.3))},
        "lights": lights,
        "materials": materials,
        "objects": [{"type": "sphere", "center": [-0.8, 0.7, 0], "radius": 0.7, "material": "m0"},
                    {"type": "sphere", "center": [0.9, 0.5, 0.5], "radius": 0.5, "material": "m1"},
                    {"type": "plane", "point": [0, 0, 0], "normal": [0, 1, 0], "material": "m1"}],
    })


@settings(max_examples=20)
@given(scene=random_scenes())
def test_factorized_equals_reference_for_constant_and_schlick(scene):
    reference, factorized = sp.render(scene, "reference"), sp.render(scene, "factorized")
    scale = max(reference.xyz.max(), ZERO_ABS)
    np.testing.assert_allclose(factorized.xyz, reference.xyz, rtol=FACTORIZED_REL, atol=FACTORIZED_REL * scale)
    np.testing.assert_allclose(factorized.spectral, reference.spectral, rtol=1e-5, atol=1e-6 * reference.spectral.max())


@settings(max_examples=10)
@given(scene=random_scenes(speculars=("conductor", "dielectric")))
def test_factorized_equals_reference_to_table_error_for_exact_fresnel(scene):
    reference, factorized = sp.render(scene, "reference"), sp.render(scene, "factorized")
    table_error = factorized_terms(scene, False).table_error
    assert table_error < FRESNEL_TABLE_REL
    # F is tabulated to table_error absolute; XYZ of the lobe scales with F ≤ 1.
    np.testing.assert_allclose(factorized.xyz, reference.xyz, atol=table_error * max(reference.xyz.max(), 1.0) * 2)


@settings(max_examples=10)
@given(scene=random_scenes(), candidate=st.sampled_from([("reference", {}), ("grid", {"step_nm": 40.0}), ("rgb", {}),
                                                         ("quadrature", {"samples": 6})]))
def test_auto_probe_through_factorized_terms_equals_the_sampled_kernel(scene, candidate):
    # auto's probe sums a sampled method's samples in the factorized kernel: the same sum, reordered.
    method, settings_ = candidate
    scene = with_render(scene, **settings_)
    probe = _render(scene, method, "probe", False, False, probe=True)
    assert probe.n_wavelengths == sampling_for(scene, method).wavelengths.size
    own = sp.render(scene, method, spectral=False)
    scale = max(own.xyz.max(), ZERO_ABS)
    np.testing.assert_allclose(probe.xyz, own.xyz, rtol=FACTORIZED_REL, atol=FACTORIZED_REL * scale)


@pytest.mark.parametrize("ior", ["metal:Au", "metal:Ag", "metal:Cu", "metal:Al", "glass:BK7", "glass:fused-silica",
                                 (1.0001, 0.0), (4.0, 0.0), (0.2, 3.5)])
def test_fresnel_tables_are_within_their_stated_error(ior):
    index = refractive_index(ior) if isinstance(ior, str) else RefractiveIndex.constant(*ior)
    n, k = index.on_grid(GRID)
    intervals = fresnel_table_intervals(n[None], k[None])
    table, stated = fresnel_table(n.tobytes(), k.tobytes(), intervals)
    assert table.shape == (intervals + 1, GRID.size) and stated <= FRESNEL_TABLE_ERROR
    # Against the exact F at 16 points per interval, the interpolant's error is what the table states, or less.
    dense = np.linspace(0.0, 1.0, 16 * intervals + 1)
    exact = fresnel_reflectance(dense[:, None], n[None, :], k[None, :])
    interpolated = np.stack([np.interp(dense, np.linspace(0.0, 1.0, intervals + 1), table[:, i]) for i in range(GRID.size)], 1)
    assert np.max(np.abs(interpolated - exact)) <= stated


@pytest.mark.parametrize("name", ["default", "materials"])
def test_factorized_spectral_image_equals_reference(name):
    scene = with_render(sp.load_scene(builtin_scene_path(name)), width=64, height=40)
    reference, factorized = sp.render(scene, "reference"), sp.render(scene, "factorized")
    np.testing.assert_allclose(factorized.spectral, reference.spectral, rtol=1e-4, atol=1e-6 * float(reference.spectral.max()))


def smooth_scene(light="illuminant:D65", diffuse="colorchecker:orange", size=32):
    return sp.Scene.from_dict({
        "render": {"width": size, "height": size, "spectral_step": 0},
        "camera": {"type": "orthographic", "position": [0, 0, 5], "height": 2.0},
        "lights": [{"type": "directional", "direction": [0.3, 0.2, 1], "spectrum": light}],
        "materials": [{"name": "m", "diffuse": diffuse, "k_d": 0.8, "k_s": 0.2, "n": 20}],
        "objects": [{"type": "sphere", "center": [0, 0, 0], "radius": 0.9, "material": "m"}],
    })


def max_delta_e(scene, method):
    reference = sp.render(scene, "reference").xyz
    return float(np.max(delta_e_2000(sp.render(scene, method).xyz, reference, scene.white_xyz())))


@pytest.mark.parametrize("light", ["illuminant:D65", "blackbody:4000", "illuminant:A"])
def test_grid_converges_to_reference_as_the_step_falls(light):
    scene = smooth_scene(light)
    errors = [max_delta_e(with_render(scene, step_nm=step), "grid") for step in (40.0, 20.0, 10.0, 2.0)]
    assert errors == sorted(errors, reverse=True), errors
    assert max_delta_e(with_render(scene, step_nm=1.0), "grid") == 0.0
    assert grid_for_step(1.0) == GRID


@pytest.mark.parametrize("light", ["illuminant:D65", "blackbody:4000"])
def test_quadrature_converges_to_reference_as_nodes_rise(light):
    scene = smooth_scene(light)
    coarse, medium, fine = (max_delta_e(with_render(scene, samples=n), "quadrature") for n in (3, 24, 96))
    assert fine < medium < coarse and fine < 0.3


@pytest.mark.parametrize("count", [1, 3, 5, 12])
def test_gauss_rule_integrates_polynomials_of_degree_2n_minus_1_exactly(count):
    measure = sp.colorimetry.cmfs_at(GRID.wavelengths).sum(axis=1) * sp.spectrum("illuminant:FL11").at(GRID.wavelengths)
    nodes, weights, _, _ = gauss_rule(measure, count)
    t = (GRID.wavelengths - 600.0) / 200.0
    for degree in range(2 * count):
        exact = float(measure @ t**degree)
        assert float(weights @ ((nodes - 600.0) / 200.0) ** degree) == pytest.approx(exact, rel=QUADRATURE_EXACT_REL, abs=1e-9)
    assert np.all((nodes > 360.0) & (nodes < 830.0)) and np.all(weights > 0)


@pytest.mark.parametrize("light", ["illuminant:D65", "illuminant:A", "illuminant:FL11"])
@pytest.mark.parametrize("count", [1, 2, 5, 12, 24])
def test_emitter_rule_is_exact_per_channel_for_polynomial_reflectances(light, count):
    # Every channel sees all nodes: Σ_i w_ci R(λ_i) = Σ_j S k c̄_c R on the 1 nm grid for R of degree < n.
    emitter = sp.spectrum(light).at(GRID.wavelengths)
    channel_weights = sp.colorimetry.integration_weights(GRID, white=emitter)
    nodes, weights = emitter_rule(emitter, channel_weights, count)
    assert nodes.size == count and weights.shape == (count, 3)
    t_grid, t_nodes = (GRID.wavelengths - 595.0) / 235.0, (nodes - 595.0) / 235.0
    for degree in range(count):
        exact = (emitter * t_grid**degree) @ channel_weights
        np.testing.assert_allclose(t_nodes**degree @ weights, exact, rtol=1e-12, atol=1e-12 * np.abs(exact).max())


@pytest.mark.parametrize("count", [1, 2, 3, 8, 32])
def test_quadrature_white_is_exact_for_every_node_count(count):
    scene = colorchecker_plane("illuminant:FL11")
    scene = with_render(scene, samples=count)
    sampling = sampling_for(scene, "quadrature")
    # The white diffuser (R = 1) under the light that is the scene white: light 0's row against the weights.
    np.testing.assert_allclose(sampling.light_spd[0] @ sampling.cmf_weights, scene.white_xyz(), rtol=1e-12)


@pytest.mark.parametrize("light", ["illuminant:D65", "illuminant:A", "illuminant:FL11"])
def test_quadrature_errors_fall_as_nodes_rise_on_the_colorchecker(light):
    errors = [colorchecker_errors(light, count).max() for count in (4, 8, 16, 32)]
    assert errors[0] > errors[1] > errors[2] > errors[3], errors


def test_quadrature_sees_monochromatic_lines_exactly():
    scene = smooth_scene("monochromatic:532.4", diffuse="colorchecker:green")
    assert max_delta_e(with_render(scene, samples=3), "quadrature") < 1e-6


def test_hero_is_unbiased_and_its_error_falls_like_one_over_root_samples():
    # A Lambertian plane lit head-on: every pixel has the same expectation, so the
    # pixels are independent hero estimates (different hashes of one seed).
    scene = sp.Scene.from_dict({
        "render": {"width": 64, "height": 64, "spectral_step": 0, "seed": 7},
        "camera": {"type": "orthographic", "position": [0, 0, 5], "height": 2.0},
        "lights": [{"type": "directional", "direction": [0, 0, 1], "spectrum": "illuminant:FL11"}],
        "materials": [{"name": "m", "diffuse": "colorchecker:purple", "k_d": 1.0, "k_s": 0.0}],
        "objects": [{"type": "plane", "point": [0, 0, 0], "normal": [0, 0, 1], "material": "m"}],
    })
    expected = sp.render(scene, "reference").xyz[0, 0]
    rms = {}
    for samples in (2, 8, 32):
        pixels = sp.render(with_render(scene, samples=samples), "hero").xyz.reshape(-1, 3)
        mean, standard_error = pixels.mean(axis=0), pixels.std(axis=0, ddof=1) / np.sqrt(pixels.shape[0])
        assert np.all(np.abs(mean - expected) <= HERO_STANDARD_ERRORS * standard_error), (samples, mean, expected)
        rms[samples] = float(np.sqrt(np.mean((pixels[:, 1] - expected[1]) ** 2)))
    # 1/√samples: ×4 samples → ÷2 error; stratified rotation may do better, never worse.
    assert rms[8] < rms[2] / 1.6 and rms[32] < rms[8] / 1.6


def test_hero_by_the_visible_response_errs_less_than_uniform_hero_at_equal_samples():
    # The ColorChecker under D65 at 16 samples: the render's mean ΔE2000 over the patches' pixels
    # against that of the uniform hero (the same stratified rotation, uniform on the 1 nm grid),
    # simulated on the same spectra with 400 draws per patch.
    scene = with_render(colorchecker_plane("illuminant:D65"), samples=16)
    reference = sp.render(scene, "reference").xyz
    covered = reference[..., 1] > 0
    ours = float(delta_e_2000(sp.render(scene, "hero").xyz[covered], reference[covered], scene.white_xyz()).mean())
    sampling = sampling_for(scene, "reference")
    values = (sampling.diffuse * sampling.light_spd[0])[:, :, None] * sampling.cmf_weights[None]  # (24, L, 3)

    def uniform_hero(samples):  # mean ΔE2000 of the uniform hero with ``samples`` wavelengths
        u = (np.random.default_rng(3).random(400)[:, None] + np.arange(samples) / samples) % 1.0
        estimates = values[:, (u * GRID.size).astype(int)].sum(axis=2) * GRID.size / samples  # (24, 400, 3)
        return float(delta_e_2000(estimates, values.sum(axis=1)[:, None, :], scene.white_xyz()).mean())

    # At equal points (16: measured 0.16 against 0.42) and at equal spectral evaluations (ours
    # blends two samples per point: against 32 uniform wavelengths).
    assert ours < 0.8 * uniform_hero(16) and ours < uniform_hero(32), (ours, uniform_hero(16), uniform_hero(32))
    assert ours <= 0.21  # at most half the uniform hero's 0.42


def test_hero_is_reproducible_with_its_seed():
    scene = smooth_scene("illuminant:FL2", size=16)
    a, b = sp.render(scene, "hero").xyz, sp.render(scene, "hero").xyz
    c = sp.render(with_render(scene, seed=1), "hero").xyz
    np.testing.assert_array_equal(a, b)
    assert np.any(a != c)


def tabulated_patch(name, form):
    """A ColorChecker patch by its library name, or as an inline table of its 5 nm data, every other
    sample of it (10 nm), or its values on the 1 nm grid (360–830 nm, 0 outside the data)."""
    if form == "library":
        return f"colorchecker:{name}"
    data = sp.spectrum(f"colorchecker:{name}")
    wavelengths, values = {"5 nm": (data.wavelengths, data.values), "10 nm": (data.wavelengths[::2], data.values[::2]),
                           "1 nm": (GRID.wavelengths, data.on_grid())}[form]
    return {"wavelengths": wavelengths.tolist(), "values": values.tolist()}


def colorchecker_plane(light, form="library"):
    """The 24 ColorChecker patches (``tabulated_patch``'s ``form``) as a Lambertian strip under ``light``, one patch
    per 2 columns."""
    import colour

    patches = list(colour.SDS_COLOURCHECKERS["ColorChecker N Ohta"])
    materials = [{"name": p, "diffuse": tabulated_patch(p, form), "k_d": 1.0, "k_s": 0.0} for p in patches]
    objects = [{"type": "sphere", "center": [-23 + 2 * i, 0, 0], "radius": 0.9, "material": p} for i, p in enumerate(patches)]
    return sp.Scene.from_dict({
        "render": {"width": 240, "height": 10, "spectral_step": 0},
        "camera": {"type": "orthographic", "position": [0, 0, 5], "height": 2.0},
        "lights": [{"type": "directional", "direction": [0, 0, 1], "spectrum": light}],
        "materials": materials, "objects": objects,
    })


def patch_xyz(scene, method):
    """XYZ of each patch of a colorchecker_plane (Lambertian, head-on) by ``method``'s sampling."""
    sampling = sampling_for(scene, method)
    return (sampling.diffuse * sampling.light_spd[0]) @ sampling.cmf_weights


def colorchecker_errors(light, count, method="quadrature", form="library"):
    """ΔE2000 of each ColorChecker patch (Lambertian, head-on) by ``method``'s sampling against the 1 nm reference."""
    scene = with_render(colorchecker_plane(light, form), samples=count, step_nm=float(count))
    return delta_e_2000(patch_xyz(scene, method), patch_xyz(scene, "reference"), scene.white_xyz())


_LAMPS = ["illuminant:D65", "illuminant:A", "illuminant:FL2", "illuminant:FL11", "illuminant:LED-B1"]


@pytest.mark.parametrize("light", _LAMPS)
@pytest.mark.parametrize("form", ["5 nm", "1 nm"])
def test_quadrature_depends_on_a_reflectances_values_not_on_how_it_is_tabulated(light, form):
    # The same piecewise-linear functions: the rule (its breakpoints where a reflectance drops to 0, read off the
    # 1 nm grid) and so the result are the library's, to float rounding.
    library = patch_xyz(with_render(colorchecker_plane(light), samples=32), "quadrature")
    np.testing.assert_allclose(patch_xyz(with_render(colorchecker_plane(light, form), samples=32), "quadrature"), library,
                               rtol=1e-12)


@pytest.mark.parametrize("light", _LAMPS)
@pytest.mark.parametrize("form", ["library", "10 nm", "1 nm"])
def test_quadrature_keeps_every_colorchecker_patch_within_0_1_at_32_nodes(light, form):
    assert colorchecker_errors(light, 32, form=form).max() <= 0.1


def test_rgb_fails_under_fl11_where_spectral_methods_do_not():
    scene = colorchecker_plane("illuminant:FL11")
    rgb, factorized, grid = (max_delta_e(scene if m != "grid" else with_render(scene, step_nm=5.0), m)
                             for m in ("rgb", "factorized", "grid"))
    # Measured: rgb 10.4 ΔE2000 at worst over the 24 patches, 5 nm grid 0.19, factorized 5e-13.
    assert rgb > 20 * grid and rgb > 5.0 and factorized < 1e-6


@pytest.mark.parametrize("name", ["default", "materials"])
def test_auto_picks_factorized_for_builtin_scenes(name):
    scene, method, reason = auto_method(sp.load_scene(builtin_scene_path(name)))
    assert method == "factorized", reason


@pytest.mark.parametrize("name", ["default", "meshes", "textured"])
def test_auto_renders_no_probe_where_an_exact_method_wins_and_the_cheaper_ones_fail_on_their_terms(name):
    # Each cheaper candidate's pure terms (a few XYZ) already exceed the tolerance: no 24×24 render is needed to
    # rule it out, so choosing costs no render at all.
    probes = []

    def counting_probe(scene, method, rows):
        probes.append(method)
        return auto_probe(scene, method, rows)

    scene = sp.load_scene(builtin_scene_path(name))
    chosen, method, reason = choose_method(scene, True, counting_probe)
    assert method == "factorized" and "exact" in reason and probes == [], (reason, probes)
    assert "on its pure terms" in reason


@pytest.mark.parametrize("light", ["illuminant:D65", "illuminant:FL11", "monochromatic:532.4", "illuminant:LED-RGB1"])
@pytest.mark.parametrize("tolerance", [0.1, 1.0, 3.0])
def test_auto_never_exceeds_the_tolerance(light, tolerance):
    scene = with_render(colorchecker_plane(light), width=96, height=6, tolerance=tolerance)
    chosen, method, reason = auto_method(scene, spectral=False)
    error = float(np.max(delta_e_2000(sp.render(chosen, method).xyz, sp.render(scene, "reference").xyz, scene.white_xyz())))
    assert error <= tolerance, (method, reason, error)


@pytest.mark.parametrize("spectral_step", [0.0, 10.0])
def test_auto_does_not_hand_a_monochromatic_light_to_a_method_that_misses_it(spectral_step):
    # A 589 nm line falls between the samples of any grid coarser than 1 nm and is
    # seen by hero with probability samples/471; quadrature adds a node at the line.
    scene = with_render(colorchecker_plane("monochromatic:589"), width=96, height=6, tolerance=0.1,
                        spectral_step_nm=spectral_step)
    chosen, method, reason = auto_method(scene)
    assert method in ("factorized", "reference", "quadrature"), reason
    error = float(np.max(delta_e_2000(sp.render(chosen, method).xyz, sp.render(scene, "reference").xyz, scene.white_xyz())))
    assert error <= 0.1


@pytest.mark.parametrize("light", ["illuminant:D65", "illuminant:FL11", "illuminant:LED-B1", "blackbody:3200"])
@pytest.mark.parametrize("step", [1.0, 2.0, 5.0, 10.0, 20.0, 40.0, 100.0])
def test_grid_white_is_exact_in_x_y_and_z_on_every_step(light, step):
    scene = with_render(colorchecker_plane(light), step_nm=step)
    sampling = sampling_for(scene, "grid")
    np.testing.assert_allclose(sampling.light_spd[0] @ sampling.cmf_weights, scene.white_xyz(), rtol=1e-12)


def test_grid_balance_brings_fl11_at_10_nm_under_a_mean_of_1_5():
    errors = colorchecker_errors("illuminant:FL11", 10, method="grid")
    assert errors.mean() <= 1.5  # 5.0 with Y alone balanced


@pytest.mark.parametrize("method", ["quadrature", "hero", "grid", "reference", "rgb", "factorized"])
@pytest.mark.parametrize("samples", [1, 2])
def test_every_method_renders_finite_images_at_one_or_two_samples(method, samples):
    scene = with_render(smooth_scene("illuminant:FL11", size=12), samples=samples)
    scene = replace(scene, ambient=replace(scene.ambient, intensity=0.2))
    result = sp.render(scene, method)
    assert np.all(np.isfinite(result.xyz)) and result.xyz[6, 6, 1] > 0.0


@pytest.mark.parametrize("samples", [0, -3, 2.5, "8"])
def test_sample_counts_that_no_method_can_honour_are_refused_with_the_key(samples):
    with pytest.raises(sp.SceneError, match="render.samples"):
        sp.Scene.from_dict({"render": {"samples": samples}, "lights": [{"type": "point", "position": [0, 0, 5]}],
                            "materials": [{"name": "m"}],
                            "objects": [{"type": "sphere", "center": [0, 0, 0], "radius": 1, "material": "m"}]})


@pytest.mark.parametrize("light, count", [("illuminant:D65", 28), ("illuminant:A", 28), ("illuminant:FL2", 24),
                                          ("illuminant:FL11", 24), ("illuminant:LED-B1", 24)])
def test_quadrature_reaches_a_largest_delta_e_of_0_1_on_the_colorchecker_within_32_nodes(light, count):
    # The node count each lamp needs (measured; reports/colour_accuracy.md, "Convergence"), and 32.
    # The patches' data end at 380 and 780 nm: one rule across those jumps reached 0.19 at 32 under D65.
    assert colorchecker_errors(light, count).max() <= 0.1
    assert colorchecker_errors(light, 32).max() <= 0.1
