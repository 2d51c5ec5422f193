"""Emitters light the scene in the local and Whitted modes (render.indirect = "ambient"): each of an emitter's
render.light_samples draws a light of its own, reproducible and split-invariant, spectrally exact for factorized, and
an emitting plane refused where it would have to light."""

import math
import tomllib

import numpy as np
import pytest
from spectral_phong.validation.emitter_lights import _floor_under_panel, _sigmas, polygon_irradiance
from spectral_phong.validation.global_illumination import _RADIUS, _plane_under_sphere

import spectral_phong as sp
from spectral_phong import _jit
from spectral_phong.pipeline import prepare_render, render, render_rows
from spectral_phong.scene import builtin_scene_path, load_scene

from .test_bad_input import _one_line_refusal
from .test_cli import SMALL_SCENE, run_cli


def sphere_lit(size=8, **render_settings):
    data = _plane_under_sphere(size, _RADIUS, 5.0)
    data["render"] |= render_settings
    return sp.Scene.from_dict(data, source="test")


def test_lamberts_formula_gives_a_small_square_the_inverse_square_law():
    # A square of side s far above a point (d ≫ s), facing it: irradiance L s²/d² with L = 1/π; off axis, cos⁴ θ.
    side, d = 1e-3, 2.0
    corners = np.array([[-side / 2, -side / 2, d], [side / 2, -side / 2, d], [side / 2, side / 2, d], [-side / 2, side / 2, d]])
    points = np.array([[0.0, 0.0, 0.0], [d, 0.0, 0.0]])
    irradiance = polygon_irradiance(points, np.array([0.0, 0.0, 1.0]), corners)
    np.testing.assert_allclose(irradiance, side**2 / d**2 / np.pi * np.array([1.0, 0.25]), rtol=1e-6)  # (s/d)² terms


def test_a_pixel_that_is_not_finite_fails_the_closed_form_checks():
    expected = np.ones((4, 4, 3))
    rendered = expected + np.random.default_rng(0).normal(0.0, 1e-3, expected.shape)
    assert _sigmas(rendered, expected)[0] < 4.0
    rendered[1, 2, 0] = np.nan
    assert _sigmas(rendered, expected)[0] == math.inf


def test_the_same_seed_draws_the_same_points_and_another_seed_others():
    first, again, other = render(sphere_lit()), render(sphere_lit()), render(sphere_lit(seed=3))
    np.testing.assert_array_equal(first.xyz, again.xyz)
    assert not np.array_equal(first.xyz, other.xyz)


def test_one_or_two_worker_threads_and_any_bands_render_the_same_pixels():
    scene = load_scene(builtin_scene_path("cornell_local"), ["render.width=16", "render.height=12", "render.light_samples=4"])
    previous = _jit.workers()
    try:
        _jit.set_workers(1)
        alone = render(scene, "quadrature")
        _jit.set_workers(2)
        shared = render(scene, "quadrature")
    finally:
        _jit.set_workers(previous)
    np.testing.assert_array_equal(alone.xyz, shared.xyz)
    for method in ("quadrature", "factorized"):
        whole = render(scene, method)
        prepared = prepare_render(scene, method, "test", True)
        parts = [render_rows(prepared, start, stop) for start, stop in ((0, 5), (5, 6), (6, 12))]
        np.testing.assert_array_equal(np.concatenate([p.xyz for p in parts]), whole.xyz, err_msg=method)


def test_factorized_estimates_only_the_geometric_factor():
    # The same draws weigh the same products of spectra: factorized's XYZ of E·O_d on the 1 nm grid is reference's sum
    # over the 471 samples in another order, so the two agree to float rounding (1e-12 relative).
    scene = sphere_lit(12)
    np.testing.assert_allclose(render(scene, "factorized").xyz, render(scene, "reference").xyz, rtol=1e-12, atol=0)


def test_light_samples_zero_keeps_an_emitter_seen_and_lighting_nothing():
    assert np.all(render(sphere_lit(light_samples=0)).xyz == 0.0)
    assert np.all(render(sphere_lit()).xyz > 0.0)


def test_the_glass_scenes_slit_lights_the_floor():
    changes = ["render.width=64", "render.height=36", "render.method=reference"]
    unlit = render(load_scene(builtin_scene_path("glass"), [*changes, "render.light_samples=0"]))
    lit = render(load_scene(builtin_scene_path("glass"), changes))
    added = lit.xyz - unlit.xyz
    assert np.all(np.isfinite(lit.xyz))
    assert added.min() >= -1e-12  # light only adds (float rounding aside)
    # A narrow slit 4.5 units behind the prisms: its light on the floor is faint (Y ~1e-3 at most against the white's
    # 1) but lands on much of the floor in view (469 of 2304 pixels above 1e-5 at this size, at the scene's 2 draws).
    assert (added[..., 1] > 1e-5).sum() >= 300


def test_a_path_traced_polygon_and_the_local_model_agree_under_the_panel_alone():
    # With nothing but the panel and the floor, nothing bounces twice: path mode's mean is the local model's, both
    # estimates of Lambert's formula; 6 σ of their combined standard error from the pixels' residual spread.
    local = render(sp.Scene.from_dict(_floor_under_panel(12, "ambient"), source="test"), "reference").xyz
    traced = render(sp.Scene.from_dict(_floor_under_panel(12, "path"), source="test"), "reference").xyz
    difference = (traced - local).reshape(-1, 3)
    assert np.all(np.abs(difference.mean(axis=0)) <= 6.0 * difference.std(axis=0, ddof=1) / np.sqrt(len(difference)))


PLANE_LAMP = SMALL_SCENE.replace("spectral_step = 10", "spectral_step = 10\nlight_samples = {light_samples}") + """
[[materials]]
name = "lamp"
emission = "illuminant:D65"

[[objects]]
type = "plane"
point = [0, -5, 0]
normal = [0, 1, 0]
material = "lamp"
"""


@pytest.mark.parametrize("light_samples", [16, 1])
def test_an_emitting_plane_is_refused_where_emitters_light(tmp_path, light_samples):
    (tmp_path / "scene.toml").write_text(PLANE_LAMP.format(light_samples=light_samples))
    completed = run_cli("render", "scene.toml", "-o", "images", cwd=tmp_path)
    _one_line_refusal(completed, "scene.toml", "objects[1].material", "infinite plane", "render.light_samples = 0")
    assert not (tmp_path / "images").exists()


def test_an_emitting_plane_is_seen_where_emitters_light_nothing():
    scene = sp.Scene.from_dict(tomllib.loads(PLANE_LAMP.format(light_samples=0)), source="test")
    assert np.all(np.isfinite(render(scene, "rgb").xyz))
