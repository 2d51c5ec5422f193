"""Path mode (render.indirect = "path"): reproducible from its seed, the same however the image is split, honest
about its noise, and bad input refused before any work."""

import numpy as np
import pytest

import spectral_phong as sp
from spectral_phong import _jit
from spectral_phong._kernels import path as _path
from spectral_phong.pipeline import prepare_render, render, render_rows
from spectral_phong.scene import builtin_scene_path, load_scene

from .test_bad_input import _one_line_refusal
from .test_cli import SMALL_SCENE, run_cli

_SMALL_CORNELL = ["render.width=16", "render.height=12", "render.samples_per_pixel=4", "render.method=quadrature"]


def cornell(*changes):
    return load_scene(builtin_scene_path("cornell"), [*_SMALL_CORNELL, *changes])


def test_a_seed_gives_the_same_render_and_another_seed_another():
    first, again, other = render(cornell()), render(cornell()), render(cornell("render.seed=7"))
    np.testing.assert_array_equal(first.xyz, again.xyz)
    np.testing.assert_array_equal(first.standard_error, again.standard_error)
    assert not np.array_equal(first.xyz, other.xyz)


def test_one_or_two_worker_threads_and_any_bands_render_the_same_pixels():
    scene = cornell()
    previous = _jit.workers()
    try:
        _jit.set_workers(1)
        alone = render(scene)
        _jit.set_workers(2)
        shared = render(scene)
    finally:
        _jit.set_workers(previous)
    np.testing.assert_array_equal(alone.xyz, shared.xyz)
    prepared = prepare_render(scene, "quadrature", "test", True)
    parts = [render_rows(prepared, start, stop) for start, stop in ((0, 5), (5, 6), (6, 12))]
    np.testing.assert_array_equal(np.concatenate([p.xyz for p in parts]), alone.xyz)
    np.testing.assert_array_equal(np.concatenate([p.standard_error for p in parts]), alone.standard_error)
    np.testing.assert_array_equal(np.concatenate([p.spectral for p in parts]), alone.spectral)


def test_the_standard_error_is_stated_per_pixel_and_unknown_with_one_path():
    result = render(cornell())
    assert result.standard_error.shape == result.xyz.shape and np.all(np.isfinite(result.standard_error))
    assert "4 path(s) per pixel" in result.reason and "noise: one standard error is ΔE2000" in result.reason
    single = render(cornell("render.samples_per_pixel=1"))
    assert np.all(np.isinf(single.standard_error)) and "standard error unknown (one path per pixel)" in single.reason


def test_the_stated_standard_error_is_the_scatter_between_independent_renders():
    # Two seeds of the interreflection furnace: (a − b) / √(σ_a² + σ_b²) over 256 pixels has a standard deviation of 1
    # where σ is honest. Its estimate from 256 pixels scatters by 1/√512 ≈ 0.044, and each σ from 16 paths by ~18 %
    # (which averages out over the pixels): the window [0.8, 1.25] is about 4 of the former's spreads wide each side.
    from spectral_phong.validation.interreflection_furnace import furnace_scene

    a, b = (render(furnace_scene(16, 16, "quadrature", seed), spectral=False) for seed in (1, 2))
    z = (a.xyz - b.xyz) / np.hypot(a.standard_error, b.standard_error)
    assert 0.8 < float(np.std(z[..., 1])) < 1.25


def test_any_number_of_paths_per_pixel_in_path_mode_but_a_square_grid_otherwise():
    assert render(cornell("render.samples_per_pixel=3")).xyz.shape == (12, 16, 3)
    with pytest.raises(sp.SceneError, match=r"render\.samples_per_pixel: expected a perfect square .* got 3"):
        load_scene(builtin_scene_path("cornell_local"), ["render.samples_per_pixel=3"])


def test_factorized_says_why_it_cannot_trace_paths():
    with pytest.raises(sp.SceneError, match="sequence of materials"):
        render(cornell(), "factorized")


def test_auto_in_path_mode_picks_by_the_light_its_paths_carry():
    result = render(cornell("render.method=auto"))
    assert result.method != "hero" and "on the light its paths carry" in result.reason


def test_no_nan_at_grazing_angles_huge_exponents_and_zero_light():
    scene = sp.Scene.from_dict({
        "render": {"width": 12, "height": 12, "indirect": "path", "samples_per_pixel": 2, "white": "illuminant:D65",
                   "method": "rgb"},
        "camera": {"position": [0, 0.02, 8], "look_at": [0, 0, 0], "up": [0, 1, 0], "fov": 40},
        "ambient": {"intensity": 0.0},
        "lights": [{"type": "directional", "direction": [0, 1e-9, 1], "intensity": 0.0}],
        "materials": [{"name": "shiny", "diffuse": "constant:1", "k_d": 0.0, "k_s": 1.0, "n": 1e6, "model": "normalized"},
                      {"name": "lamp", "diffuse": "constant:0", "k_d": 0.0, "k_s": 0.0, "emission": "illuminant:D65"}],
        "objects": [{"type": "plane", "point": [0, 0, 0], "normal": [0, 1, 0], "material": "shiny"},
                    {"type": "sphere", "center": [0, 1e-3 + 0.5, -3], "radius": 0.5, "material": "lamp"}],
    }, source="test")
    result = render(scene)
    assert np.all(np.isfinite(result.xyz)) and np.all(np.isfinite(result.standard_error))


def test_the_normalised_brdf_is_reciprocal():
    # f(l, v) = f(v, l) for the constant-W lobe (R_l·V = R_v·L), evaluated by the kernel's own BRDF stage.
    rng = np.random.default_rng(3)
    coefficients = np.zeros((1, 8))
    coefficients[0, [1, 2, 3]] = 0.4, 0.6, 30.0  # k_d, k_s, n
    channels = _path.Channels(np.array([[0.2, 0.9]]), np.zeros((1, 2)), np.ones((1, 2)), np.zeros((1, 2)), np.zeros((0, 2)),
                              np.zeros(2), np.zeros((1, 2)), np.zeros(2), np.zeros((1, 2)))
    scratch = _path.PathScratch(np.zeros(256, np.int64), np.arange(2, dtype=np.int64), np.zeros((2, 3)), np.ones(2),
                                np.zeros(2), np.zeros(2), np.ones(2), np.zeros(2), np.zeros((2, 3)), np.zeros((1, 3)))
    for _ in range(20):
        l, v = (d / np.linalg.norm(d) for d in rng.normal(size=(2, 3)) + [0, 0, 1.5])
        _path._brdf((coefficients, np.zeros((0, 4))), channels, scratch, 0, 2, 0.0, 0.0, 1.0, *v, *l)
        forward = scratch.brdf.copy()
        _path._brdf((coefficients, np.zeros((0, 4))), channels, scratch, 0, 2, 0.0, 0.0, 1.0, *l, *v)
        np.testing.assert_allclose(scratch.brdf, forward, rtol=1e-12)  # float rounding of the two R·V


_PATH = '[render]\nindirect = "path"\n'
_NORMALIZED = 'name = "plastic"\nmodel = "normalized"'
BAD_PATH_INPUT = {
    "negative light samples": (SMALL_SCENE.replace("[render]", _PATH + "light_samples = -1"),
                               ["render.light_samples", "[0, 4096]", "-1"]),
    "indirect misspelt": (SMALL_SCENE.replace("[render]", '[render]\nindirect = "paths"'),
                          ["render.indirect", "did you mean 'path'?"]),
    "min above max bounces": (SMALL_SCENE.replace("[render]", _PATH + "min_bounces = 5\nmax_bounces = 2"),
                              ["render.min_bounces", "at most render.max_bounces (2), got 5"]),
    "infinite plane emitter": (SMALL_SCENE.replace("[render]", _PATH).replace('name = "plastic"', _NORMALIZED)
                               + '\n[[materials]]\nname = "glow"\nk_s = 0\nemission = "illuminant:D65"\n\n[[objects]]\ntype = '
                                 '"plane"\npoint = [0, -2, 0]\nnormal = [0, 1, 0]\nmaterial = "glow"\n',
                               ["objects[1].material", "infinite plane", "a sphere or a mesh"]),
    "classic specular": (SMALL_SCENE.replace("[render]", _PATH), ["materials[0].model", "not energy-conserving",
                                                                  'model = "normalized"']),
    "dispersive glass": (SMALL_SCENE.replace("[render]", _PATH).replace(
        'name = "plastic"', 'name = "plastic"\nk_d = 0\nk_s = 0\nk_t = 1\nior = "glass:BK7"'), ["materials[0].ior", "disperses"]),
}


@pytest.mark.parametrize("case", BAD_PATH_INPUT)
def test_bad_path_mode_input_is_one_line_exit_2_and_no_file(tmp_path, case):
    text, expected = BAD_PATH_INPUT[case]
    (tmp_path / "scene.toml").write_text(text)
    _one_line_refusal(run_cli("render", "scene.toml", "-o", "images", cwd=tmp_path), "scene.toml", *expected)
    assert not (tmp_path / "images").exists()


def _ball_under_ambient(indirect):
    return sp.Scene.from_dict({
        "render": {"width": 16, "height": 16, "indirect": indirect, "white": "illuminant:D65"},
        "camera": {"position": [0, 0, 6], "look_at": [0, 0, 0], "up": [0, 1, 0], "fov": 25},
        "ambient": {"spectrum": "illuminant:D65", "intensity": 0.8},
        "background": {"spectrum": "illuminant:D65", "intensity": 0.0},
        "materials": [{"name": "ball", "diffuse": "colorchecker:red", "k_a": 1.0, "k_d": 1.0, "k_s": 0.0}],
        "objects": [{"type": "sphere", "center": [0, 0, 0], "radius": 1.0, "material": "ball"}],
    }, source="test")


def test_indirect_auto_keeps_ambient_where_it_is_the_same_light():
    # A convex ball under the ambient alone: the environment reaches every point whole, so the local model is exact.
    result = render(_ball_under_ambient("auto"))
    assert result.reason.startswith("indirect auto: ambient") and result.standard_error is None


def test_indirect_auto_traces_paths_where_the_ambient_stand_in_is_wrong():
    result = render(cornell("render.indirect=auto", "render.samples_per_pixel=4"))
    assert result.reason.startswith("indirect auto: path, ambient's ΔE2000 against path")
    assert result.standard_error is not None


def _ball(material, lights, ambient=0.0):
    return {"render": {"width": 20, "height": 20, "white": "illuminant:D65", "spectral_step": 0},
            "camera": {"position": [0, 1, 6], "look_at": [0, 0, 0], "up": [0, 1, 0], "fov": 24},
            "ambient": {"spectrum": "illuminant:D65", "intensity": ambient},
            "background": {"spectrum": "illuminant:D65", "intensity": 0.0}, "lights": lights,
            "materials": [{"name": "ball", "diffuse": "colorchecker:orange", "model": "normalized"} | material],
            "objects": [{"type": "sphere", "center": [0, 0, 0], "radius": 1.0, "material": "ball"}]}


@pytest.mark.parametrize("material", [
    {"k_d": 0.8, "k_s": 0.0},
    {"k_d": 0.8, "k_s": 0.0, "diffuse_fresnel": True, "specular": {"fresnel": "dielectric", "ior": 3.0}},
    {"k_d": 0.5, "k_s": 0.5, "n": 40, "diffuse_fresnel": True, "specular": {"fresnel": "schlick", "ior": 1.5}},
    {"k_d": 0.1, "k_s": 0.9, "n": 30, "specular": {"fresnel": "conductor", "ior": "metal:Au"}},
], ids=["lambert", "fresnel body, no lobe", "schlick", "gold"])
def test_a_plane_under_directional_lights_alone_is_the_local_model_in_path_mode(material):
    # Nothing but the lights reaches a plane that sees a black world, so each path's only light is its first vertex's
    # shadow rays: the local model's sum, per λ. Directional lights and an orthographic camera make every point of the
    # plane alike, so the paths' jitter within a pixel changes nothing (float rounding: the sums run in other orders).
    lights = [{"type": "directional", "direction": [0.3, 0.4, 1], "intensity": 1.2},
              {"type": "directional", "direction": [-1, 0.5, 1], "spectrum": "illuminant:A", "intensity": 0.7}]
    scene = {"render": {"width": 6, "height": 6, "white": "illuminant:D65", "spectral_step": 0},
             "camera": {"type": "orthographic", "position": [1, -0.5, 4], "look_at": [0, 0, 0], "up": [0, 1, 0],
                        "height": 1.0},
             "ambient": {"spectrum": "illuminant:D65", "intensity": 0.0},
             "background": {"spectrum": "illuminant:D65", "intensity": 0.0}, "lights": lights,
             "materials": [{"name": "patch", "diffuse": "colorchecker:orange", "model": "normalized"} | material],
             "objects": [{"type": "plane", "point": [0, 0, 0], "normal": [0, 0, 1], "material": "patch"}]}
    local = render(sp.Scene.from_dict(scene, source="test"), "reference").xyz
    scene["render"] |= {"indirect": "path", "samples_per_pixel": 2}
    traced = render(sp.Scene.from_dict(scene, source="test"), "reference").xyz
    assert local[..., 1].min() > 0.0
    np.testing.assert_allclose(traced, local, rtol=1e-12)


def test_a_constant_lobe_of_exponent_0_reflects_the_whole_environment():
    # n = 0: (n + 2)/(2π) cos⁰ α = 1/π on the hemisphere, the albedo k_s exactly; sampled cosine-weighted, every path
    # returns k_s × the environment (float rounding).
    scene = _ball({"k_d": 0.0, "k_s": 0.9, "n": 0}, [], ambient=0.6)
    scene["render"] |= {"indirect": "path", "samples_per_pixel": 4}
    result = render(sp.Scene.from_dict(scene, source="test"), "reference")
    environment = 0.6 * sp.spectral_to_xyz(sp.spectrum("illuminant:D65").on_grid(), sp.REFERENCE_GRID.wavelengths,
                                           white=sp.spectrum("illuminant:D65").on_grid())
    covered = result.xyz[..., 1] > 0.0
    inside = covered & np.roll(covered, 1, 0) & np.roll(covered, -1, 0) & np.roll(covered, 1, 1) & np.roll(covered, -1, 1)
    np.testing.assert_allclose(result.xyz[inside], np.broadcast_to(0.9 * environment, result.xyz[inside].shape), rtol=1e-12)
