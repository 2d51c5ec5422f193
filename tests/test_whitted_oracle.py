"""Every method's recursion (docs/equation.md, "Recursion") against a plain-numpy Whitted tracer (tests/reference/whitted.py),
written from the equations, not from the kernels: mirrors, glass (constant and dispersive), total internal reflection,
absorption, emitters, filtered shadows and the truncation rule, then each method on its own samples, then random scenes.

Pixels are compared where the oracle's path is stable (``stable_pixels``: the same surfaces, shadows and truncations when
the camera ray is tilted by 1e-7 rad; a checker, box-filtered over the ray cone's footprint, has no edge to
cross), and each test requires most of its pixels to be so.
"""

import warnings
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

import spectral_phong as sp
from spectral_phong.colorimetry import delta_e_2000
from spectral_phong.fresnel import RefractiveIndex
from spectral_phong.methods import METHODS, grid_for_step, scalar_path_weights, spectra_for

from .reference.raycast import camera_rays
from .reference.whitted import band_average, grid_samples, method_samples, stable_pixels, whitted
from .strategies import unit_vectors
from .tolerances import (
    ADAPTIVE_MIDPOINT_REL,
    FACTORIZED_REL,
    FLOAT32_REL,
    FRESNEL_TABLE_REL,
    HERO_STANDARD_ERRORS,
    INTEGRATION_REL,
    KERNEL_REL,
    ZERO_ABS,
)

GRID = sp.REFERENCE_GRID.wavelengths

# The renderer starts a shadow ray 1e-7 (1 + |p|∞) off its surface along N (_SHADOW_OFFSET of spectral_phong/_kernels/
# geometry.py): a parallel shift of the straight line, which moves the angles at which it crosses glass. Near total
# internal reflection where it leaves the glass, 1 − F is steep in that angle, so the oracle starts its shadow rays
# the same way; secondary rays keep their line in both.
SHADOW_LIFT = 1e-7

# Renderer against oracle on the same samples: the same products and 471-term sums in another order through a few
# bounces, float64 (a tree of ~100 nodes per pixel adds no more than a few ulps each): KERNEL_REL of the largest
# component of the pixel, which is what a per-λ sum's rounding scales with.
ORACLE_REL = KERNEL_REL

# The spectral image is accumulated in float32: each term a path node adds (ambient, each light, emission, background)
# rounds the running band value by up to 2^-24, so a pixel of up to ~100 terms errs by up to ~100 FLOAT32_REL of its
# largest band (one rounding of the oracle's float64 band is FLOAT32_REL / 2; the renderer's exceed it from depth 0).
BAND_REL = 100 * FLOAT32_REL

# A test of one scene needs most pixels comparable: silhouettes and shadow edges pass near few pixel
# centres, so fewer than this fraction stable means the scene, not the rounding, is at fault.
STABLE_FRACTION = 0.85


def scene_of(materials, objects, size=12, render=None, **sections):
    # light_samples 0: the oracle's emitters are seen and light nothing; their light is checked against closed forms
    # (tests/test_emitter_lights.py, validation/emitter_lights.py)
    data = {"render": {"width": size, "height": size, "white": "illuminant:D65", "max_depth": 8, "min_weight": 0.0,
                       "light_samples": 0}
            | (render or {}), "materials": materials, "objects": objects} | sections
    return sp.Scene.from_dict(data, source="test")


def oracle(scene, samples=None, **settings):
    """The oracle's image of ``scene`` and its stable pixels."""
    image = whitted(scene, samples, shadow_lift=SHADOW_LIFT, **settings)
    return image, stable_pixels(scene, samples, image=image, shadow_lift=SHADOW_LIFT, **settings)


def assert_close(xyz, expected, stable, rel=ORACLE_REL, what="xyz"):
    """|Δ| ≤ rel × the pixel's largest |component| (+ ZERO_ABS) on the stable pixels, which must be most of them."""
    assert stable.mean() >= STABLE_FRACTION, f"only {stable.sum()} of {stable.size} pixels are away from edges"
    scale = np.abs(expected).max(axis=-1, keepdims=True)
    excess = (np.abs(np.asarray(xyz, dtype=float) - expected) - (rel * scale + ZERO_ABS))[stable]
    worst = np.unravel_index(int(np.argmax(excess)), excess.shape)
    assert excess.max() <= 0.0, (f"{what}: |Δ| exceeds {rel:g} × scale by {excess.max():.3e} at stable entry {worst}: "
                                 f"{np.asarray(xyz)[stable][worst[0]]} vs {expected[stable][worst[0]]}")


def assert_reference_matches(scene, **settings):
    """Reference against the oracle in XYZ and, where the render keeps one, in its spectral bands."""
    result = sp.render(scene, "reference")
    image, stable = oracle(scene, **settings)
    assert result.method == "reference"
    assert_close(result.xyz, image.xyz, stable)
    if scene.render.spectral_step_nm > 0:
        bands, centres = band_average(image.radiance, GRID, scene.render.spectral_step_nm, scene.render.spectral_range_nm)
        np.testing.assert_allclose(result.wavelengths, centres)
        assert_close(result.spectral, bands, stable, BAND_REL, "spectral")
    else:
        assert result.spectral is None
    return result, image, stable


def xyz_of(values):
    return sp.spectral_to_xyz(values, GRID, white=sp.spectrum("illuminant:D65").on_grid())


CHECKER = {"name": "checker", "diffuse": {"checker": ["colorchecker:red", "colorchecker:blue"], "scale": 0.5}, "k_s": 0.2, "n": 20}
NO_DIRECT = {"k_a": 0.0, "k_d": 0.0, "k_s": 0.0}
VIEW = {"position": [0, 0.5, 5], "look_at": [0, 0, 0], "fov": 40}
LAMP = [{"position": [2, 3, 4], "attenuation": {"model": "offset", "c": 1.0}}]


# ------------------------------------------------------------------------------------------------- deterministic ---


def test_a_mirror_sphere_reflects_coloured_planes():
    """k_r of a constant-W mirror with its own Phong terms, bounces between the sphere and two planes, a shadow."""
    scene = scene_of([{"name": "mirror", "k_r": 0.8, "k_d": 0.1, "k_s": 0.3, "n": 30},
                      {"name": "floor", "diffuse": "colorchecker:red", "k_s": 0.0},
                      {"name": "wall", "diffuse": "colorchecker:blue", "k_s": 0.1}],
                     [{"type": "sphere", "center": [0, 0, 0], "radius": 1.0, "material": "mirror"},
                      {"type": "plane", "point": [0, -1.2, 0], "normal": [0, 1, 0], "material": "floor"},
                      {"type": "plane", "point": [0, 0, -3], "normal": [0, 0, 1], "material": "wall"}],
                     size=16, lights=LAMP, ambient={"intensity": 0.1}, background={"intensity": 0.5},
                     camera={"position": [0, 0.8, 5], "look_at": [0, -0.2, 0], "fov": 45})
    _, image, _ = assert_reference_matches(scene)
    # The mirror's pixels carry the recursion: without it (max_depth 0) they change.
    direct = whitted(scene, max_depth=0, shadow_lift=SHADOW_LIFT)
    assert np.abs(image.xyz - direct.xyz).max() > 0.01


@pytest.mark.parametrize("ior", [1.5, "glass:BK7"], ids=["n 1.5", "BK7"])
def test_a_glass_sphere_in_front_of_a_checker(ior):
    """Refraction in and out (each λ its own way through BK7), the reflection off the ball, a filtered shadow."""
    scene = scene_of([{"name": "glass", "k_t": 1.0, "ior": ior} | NO_DIRECT, CHECKER],
                     [{"type": "sphere", "center": [0, 0, 0], "radius": 1.0, "material": "glass"},
                      {"type": "plane", "point": [0, 0, -2], "normal": [0, 0.2, 1], "material": "checker"}],
                     lights=LAMP, ambient={"intensity": 0.1}, background={"intensity": 0.4}, camera=VIEW)
    _, image, _ = assert_reference_matches(scene)
    if ior != 1.5:  # dispersion: the BK7 image is not that of a constant n near its own (1.52)
        constant = replace(scene, materials=(replace(scene.materials[0], refraction_ior=RefractiveIndex.constant(1.52)),
                                             *scene.materials[1:]))
        assert np.abs(image.xyz - whitted(constant, shadow_lift=SHADOW_LIFT).xyz).max() > 1e-3


@pytest.mark.parametrize("ior", [1.5, "glass:BK7"], ids=["n 1.5", "BK7"])
def test_total_internal_reflection_seen_from_inside_glass(ior):
    """A camera inside a glass ball of radius 2, 1.6 off its centre: a ray of impact parameter b meets the wall at
    sin θ = b / 2, beyond the critical angle where b n > 2. There every bounce reflects at the same angle: the ray is
    trapped and black (F = 1), and BK7's critical angle varies with λ."""
    scene = scene_of([{"name": "glass", "k_t": 1.0, "ior": ior} | NO_DIRECT, {"name": "floor", "diffuse": "colorchecker:green"}],
                     [{"type": "sphere", "center": [0, 0, 0], "radius": 2.0, "material": "glass"},
                      {"type": "plane", "point": [0, -3, 0], "normal": [0, 1, 0], "material": "floor"}],
                     size=12, lights=LAMP, ambient={"intensity": 0.1}, background={"intensity": 0.4},
                     camera={"position": [1.6, 0, 0], "look_at": [0, 0, -2], "fov": 70})
    _, image, _ = assert_reference_matches(scene)
    position = np.asarray(scene.camera.position)
    _, directions = camera_rays(position, scene.camera.look_at, scene.camera.up, scene.camera.fov_deg, 12, 12)
    impact = np.linalg.norm(np.cross(position, directions), axis=-1)
    trapped = impact * 1.5 > 2.0  # for every λ: BK7's n exceeds 1.5 throughout 360–830 nm
    escapes = impact * 1.54 < 2.0 * 0.95  # for every λ, with a margin
    assert 0.1 < trapped.mean() < 0.9 and escapes.any()
    assert np.all(image.xyz[trapped] == 0.0) and np.all(image.xyz[escapes][:, 1] > 0.0)


def test_absorbing_glass_with_internal_reflections():
    """Beer–Lambert inside, on every segment: the transmitted one and the internally reflected ones after it."""
    absorption = {"wavelengths": [380, 500, 600, 780], "values": [2.0, 1.0, 0.2, 0.1]}
    glass = {"name": "glass", "k_t": 0.9, "k_r": 0.1, "ior": 1.5, "absorption": absorption} | NO_DIRECT
    scene = scene_of([glass, CHECKER],
                     [{"type": "sphere", "center": [0, 0, 0], "radius": 1.0, "material": "glass"},
                      {"type": "plane", "point": [0, 0, -2], "normal": [0, 0.2, 1], "material": "checker"}],
                     lights=LAMP, ambient={"intensity": 0.1}, background={"intensity": 0.4}, camera=VIEW)
    _, image, _ = assert_reference_matches(scene)
    clear = replace(scene, materials=(replace(scene.materials[0], absorption=None), *scene.materials[1:]))
    assert np.abs(image.xyz - whitted(clear, shadow_lift=SHADOW_LIFT).xyz).max() > 1e-3


def test_an_emitter_seen_directly_in_a_mirror_and_through_glass():
    """E × emission_intensity (2.5) where a camera ray meets the lamp, k_r times it in a mirror, and through BK7."""
    intensity = 2.5
    scene = scene_of([{"name": "lamp", "emission": "illuminant:A", "emission_intensity": intensity} | NO_DIRECT,
                      {"name": "mirror", "k_r": 0.9} | NO_DIRECT,
                      {"name": "glass", "k_t": 1.0, "ior": "glass:BK7"} | NO_DIRECT,
                      {"name": "floor", "diffuse": "colorchecker:white"}],
                     [{"type": "sphere", "center": [-1.2, 0.3, 0], "radius": 0.5, "material": "lamp"},
                      {"type": "sphere", "center": [1.0, 0, 0], "radius": 0.7, "material": "mirror"},
                      {"type": "sphere", "center": [-1.0, 0.7, 2.4], "radius": 0.45, "material": "glass"},
                      {"type": "plane", "point": [0, -1, 0], "normal": [0, 1, 0], "material": "floor"}],
                     size=16, lights=[{"type": "directional", "direction": [0.3, 1, 0.5]}], ambient={"intensity": 0.05},
                     camera={"position": [0, 0.6, 6], "look_at": [0, 0, 0], "fov": 45})
    result, image, stable = assert_reference_matches(scene)
    lamp = intensity * xyz_of(sp.spectrum("illuminant:A").on_grid())
    seen = np.all(np.isclose(result.xyz, lamp, rtol=1e-12), axis=-1)
    in_mirror = np.all(np.isclose(result.xyz, 0.9 * lamp, rtol=1e-12), axis=-1)
    assert seen.sum() >= 2 and in_mirror.sum() >= 1  # E × emission_intensity directly, and k_r E in the mirror
    # and through the glass, in front of its top: dimmed by (1 − F) twice, no longer E itself
    through = (image.xyz[..., 1] > 0.3 * lamp[1]) & ~seen & ~in_mirror & stable
    assert through.any()


@pytest.mark.parametrize("absorption", [None, {"wavelengths": [380, 780], "values": [1.5, 0.2]}], ids=["clear", "absorbing"])
def test_the_filtered_shadow_of_a_glass_sphere(absorption):
    """k_t (1 − F) at both crossings of the straight shadow ray (total internal reflection where it leaves near the
    rim), and e^(−σ d) inside, under a Foley-attenuated point light, seen from above through an orthographic camera."""
    glass = {"name": "glass", "k_t": 0.95, "ior": "glass:BK7"} | NO_DIRECT | ({"absorption": absorption} if absorption else {})
    scene = scene_of([glass, {"name": "floor", "diffuse": "colorchecker:white", "k_s": 0.0}],
                     [{"type": "sphere", "center": [0, 1, 0], "radius": 0.8, "material": "glass"},
                      {"type": "plane", "point": [0, 0, 0], "normal": [0, 1, 0], "material": "floor"}],
                     size=14, lights=[{"position": [0.5, 4, 0.3], "attenuation": {"model": "foley", "c1": 0.5, "c3": 0.05},
                                       "intensity": 3.0}],
                     ambient={"intensity": 0.05},
                     camera={"type": "orthographic", "position": [1.5, 6, 0.01], "look_at": [1.5, 0, 0], "up": [0, 0, -1], "height": 5})
    result, image, _ = assert_reference_matches(scene)
    # The floor seen past the ball (what a camera ray meets first lit at depth 0), in the shadow: lit through the glass,
    # neither black nor fully lit.
    floor = whitted(scene, max_depth=0).xyz[..., 1] > 0.0
    unshadowed = whitted(replace(scene, lights=tuple(replace(light, shadows=False) for light in scene.lights)))
    ratio = (image.xyz[..., 1] / unshadowed.xyz[..., 1])[floor]
    assert np.any((ratio > 0.2) & (ratio < 0.95)) and np.any(ratio > 1 - 1e-12)


@pytest.mark.parametrize("ior", [1.5, "glass:BK7"], ids=["n 1.5", "BK7"])
@pytest.mark.parametrize("max_depth, min_weight", [(0, 0.0), (1, 0.0), (2, 0.0), (5, 1e-4), (5, 0.05), (3, 0.3)])
def test_the_truncation_rule(max_depth, min_weight, ior):
    """max_depth bounces after the camera ray, and a branch whose largest weight over λ is below min_weight traced to its
    next surface and no further: the weights
    of a gold mirror and of absorbing glass vary with λ, on paths shared by all λ (n 1.5) or one per λ (BK7)."""
    scene = scene_of([{"name": "glass", "k_t": 0.9, "k_r": 0.1, "ior": ior,
                       "absorption": {"wavelengths": [380, 780], "values": [3.0, 0.3]}} | NO_DIRECT,
                      {"name": "mirror", "k_r": 0.9, "k_d": 0.2, "k_s": 0.2, "specular": {"fresnel": "conductor", "ior": "metal:Au"}},
                      CHECKER],
                     [{"type": "sphere", "center": [-0.6, 0, 0], "radius": 0.7, "material": "glass"},
                      {"type": "sphere", "center": [0.9, 0.1, -0.5], "radius": 0.6, "material": "mirror"},
                      {"type": "plane", "point": [0, 0, -2], "normal": [0, 0.2, 1], "material": "checker"}],
                     size=10, render={"max_depth": max_depth, "min_weight": min_weight, "spectral_step": 0},
                     lights=LAMP, ambient={"intensity": 0.1}, background={"intensity": 0.4}, camera=VIEW)
    result, image, stable = assert_reference_matches(scene)
    deep = whitted(scene, max_depth=30, min_weight=0.0, shadow_lift=SHADOW_LIFT)
    # and what the truncation left out is within the bound the render states
    assert np.abs(deep.xyz - result.xyz).max() <= result.truncation_bound + 1e-12
    if max_depth == 0 or min_weight >= 0.05:
        assert np.abs(deep.xyz - result.xyz).max() > 1e-6  # the rule is exercised: far above rounding


@pytest.mark.parametrize("material", [
    {"k_r": 0.9, "specular": {"fresnel": "conductor", "ior": "metal:Au"}, "k_s": 0.3, "n": 50},
    {"k_r": 0.7, "specular": "schlick", "k_s": 0.5, "n": 20, "diffuse_fresnel": True},
    {"k_r": 0.5, "specular": {"fresnel": "dielectric", "ior": "glass:BK7"}, "k_s": 0.4, "n": 10, "model": "normalized"},
    {"k_r": 0.3, "k_t": 0.6, "ior": 1.7, "k_s": 0.0, "k_d": 0.0, "k_a": 0.0},
], ids=["gold", "schlick, diffuse Fresnel", "dielectric W, normalized lobe", "mirror and glass"])
def test_mirror_weights_and_lobes(material):
    """W_r = F(θ_v, λ) of gold, Schlick and a dielectric, Phong lobes of each W, diffuse Fresnel, the normalised lobe,
    and a material both mirror and glass, under a point and a directional light of other spectra."""
    scene = scene_of([{"name": "ball", "diffuse": "colorchecker:orange"} | material, CHECKER,
                      {"name": "wall", "diffuse": "colorchecker:cyan", "k_s": 0.0}],
                     [{"type": "sphere", "center": [0, 0, 0], "radius": 1.0, "material": "ball"},
                      {"type": "plane", "point": [0, -1.1, 0], "normal": [0, 1, 0], "material": "checker"},
                      {"type": "plane", "point": [0, 0, -2.5], "normal": [0, 0, 1], "material": "wall"}],
                     render={"spectral_step": 20},
                     lights=[{"position": [2, 3, 4], "attenuation": "none", "spectrum": "illuminant:FL11"},
                             {"type": "directional", "direction": [-1, 0.6, 0.3], "spectrum": "illuminant:A", "intensity": 0.5}],
                     ambient={"intensity": 0.1}, background={"spectrum": "blackbody:9000", "intensity": 0.3},
                     camera={"position": [0, 0.6, 5], "look_at": [0, -0.1, 0], "fov": 45})
    assert_reference_matches(scene)


# ------------------------------------------------------------------------------------------------- every method ---


def method_scene(spectral, size=8):
    """A mirror, a glass ball, a lamp and a checker floor under two lights; ``spectral``: the mirror is gold (W_r = F),
    the glass BK7 (dispersive) and absorbing, so that path weights vary with λ."""
    mirror = {"name": "mirror", "k_a": 0.0, "k_d": 0.1, "k_s": 0.2, "k_r": 0.8}
    glass = {"name": "glass", "k_t": 0.95, "ior": 1.5} | NO_DIRECT
    if spectral:
        mirror |= {"specular": {"fresnel": "conductor", "ior": "metal:Au"}}
        glass |= {"ior": "glass:BK7", "absorption": {"wavelengths": [380, 780], "values": [1.2, 0.1]}}
    return scene_of([mirror, glass, {"name": "lamp", "emission": "illuminant:A", "emission_intensity": 2.5} | NO_DIRECT,
                     {"name": "floor", "diffuse": {"checker": ["colorchecker:white", "colorchecker:blue"], "scale": 0.5}, "k_s": 0.1}],
                    [{"type": "sphere", "center": [-0.7, 0.6, 0], "radius": 0.55, "material": "mirror"},
                     {"type": "sphere", "center": [0.8, 0.55, 0.6], "radius": 0.5, "material": "glass"},
                     {"type": "sphere", "center": [0, 2.0, -1.5], "radius": 0.35, "material": "lamp"},
                     {"type": "plane", "point": [0, 0, 0], "normal": [0, 1, 0], "material": "floor"}],
                    size=size, render={"max_depth": 6, "spectral_step": 0},
                    camera={"position": [0.5, 1.6, 5], "look_at": [0, 0.4, 0], "fov": 45}, ambient={"intensity": 0.1},
                    background={"intensity": 0.3},
                    lights=[{"type": "directional", "direction": [0.3, 1, 0.4]},
                            {"position": [-2, 3, 1], "spectrum": "illuminant:FL11", "attenuation": {"model": "offset", "c": 1.0}}])


def _hero(scene, seeds):
    return np.array([sp.render(replace(scene, render=replace(scene.render, seed=seed, samples=4)), "hero").xyz
                     for seed in range(seeds)])


@pytest.mark.parametrize("spectral", [False, True], ids=["scalar weights", "spectral weights"])
@pytest.mark.parametrize("method", list(METHODS))
def test_every_method_against_the_oracle(method, spectral):
    """Each method as it claims to be (docs/methods.md): reference, grid, quadrature and rgb are the recursion on their
    own samples and weights, to rounding; adaptive is grid where nothing disperses and within its interpolation's
    error of the 1 nm oracle where glass does; hero is unbiased; factorized is exact where every path weight is a scalar
    and refuses the scene elsewhere."""
    scene = method_scene(spectral)
    reference, stable = oracle(scene)
    if method == "factorized":
        if spectral:
            with pytest.raises(sp.SceneError, match="cannot describe this scene's paths"):
                sp.render(scene, method)
            assert scalar_path_weights(scene)
            return
        assert_close(sp.render(scene, method, spectral=False).xyz, reference.xyz, stable, FACTORIZED_REL)
        return
    if method == "hero":
        images = _hero(scene, 48)
        mean, error = images.mean(axis=0), images.std(axis=0, ddof=1) / np.sqrt(len(images))
        # each pixel's mean over the seeds, within HERO_STANDARD_ERRORS of its standard error (of 8 × 8 × 3: nearly all)
        inside = np.abs(mean - reference.xyz) <= HERO_STANDARD_ERRORS * error + ORACLE_REL * np.abs(reference.xyz) + ZERO_ABS
        assert inside[stable].mean() > 0.99
        # the image's mean: one estimate per seed, independent
        means = images.reshape(len(images), -1, 3)[:, stable.ravel()].mean(axis=1)
        spread = means.std(axis=0, ddof=1) / np.sqrt(len(means))
        assert np.all(np.abs(means.mean(axis=0) - reference.xyz[stable].mean(axis=0)) <= HERO_STANDARD_ERRORS * spread)
        return
    result = sp.render(scene, method, spectral=False)
    if method == "adaptive" and spectral:
        # at its defaults (shared paths at 5 nm nodes) within the tolerance auto holds it to before choosing it
        assert delta_e_2000(result.xyz, reference.xyz, scene.white_xyz())[stable].max() <= scene.render.tolerance
        for stride, rel in ((1, INTEGRATION_REL), (8, ADAPTIVE_MIDPOINT_REL), (32, ADAPTIVE_MIDPOINT_REL)):
            fine = replace(scene, render=replace(scene.render, step_nm=1.0, dispersion_step_nm=stride))
            assert_close(sp.render(fine, method, spectral=False).xyz, reference.xyz, stable, rel, f"dispersion every {stride} nm")
        return
    if method in ("grid", "adaptive"):
        samples = grid_samples(scene, grid_for_step(scene.render.step_nm))
        assert samples.wavelengths.size < GRID.size
    elif method == "reference":
        samples = None
    elif method in ("quadrature", "rgb"):
        samples = method_samples(scene, *spectra_for(scene, method, False))
    else:
        pytest.fail(f"no oracle comparison for method '{method}': add one")
    own, own_stable = oracle(scene, samples)
    assert_close(result.xyz, own.xyz, own_stable)


def test_factorized_keeps_spectral_bands_on_a_recursive_scene():
    scene = scene_of([{"name": "lamp", "emission": "illuminant:D65"} | NO_DIRECT],
                     [{"type": "sphere", "center": [0, 0, 0], "radius": 1.0, "material": "lamp"}],
                     size=4, render={"spectral_step": 10}, lights=[{"type": "directional", "direction": [0, 1, 1]}])
    result = sp.render(scene, "factorized")
    image, stable = oracle(scene)
    assert_close(result.xyz, image.xyz, stable, FACTORIZED_REL)


def _inverse_square_shadow_scene(absorption):
    glass = {"name": "glass", "k_t": 0.95, "ior": 1.5} | NO_DIRECT | ({"absorption": absorption} if absorption else {})
    return scene_of([glass, {"name": "floor", "k_s": 0.0}],
                    [{"type": "sphere", "center": [0, 1, 0], "radius": 0.8, "material": "glass"},
                     {"type": "plane", "point": [0, 0, 0], "normal": [0, 1, 0], "material": "floor"}],
                    size=4, render={"spectral_step": 0}, lights=[{"position": [0.5, 4, 0.3], "attenuation": "inverse_square"}],
                    camera={"type": "orthographic", "position": [0, 6, 0.01], "look_at": [0, 0, 0], "up": [0, 0, -1], "height": 4})


def test_an_unbounded_light_renders_a_recursive_scene_without_warnings():
    scene = _inverse_square_shadow_scene(None)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        result = sp.render(scene, "reference")
    image, stable = oracle(scene)
    assert_close(result.xyz, image.xyz, stable)


def test_the_truncation_bound_is_infinite_under_an_unbounded_light():
    scene = _inverse_square_shadow_scene({"wavelengths": [380, 780], "values": [1.5, 0.2]})
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        result = sp.render(scene, "reference")
    image, stable = oracle(scene)
    assert_close(result.xyz, image.xyz, stable)
    assert result.truncation_bound == np.inf


# ----------------------------------------------------------------------------------------------------- random scenes ---

PATCHES = ["colorchecker:red", "colorchecker:green", "colorchecker:blue", "colorchecker:yellow", "colorchecker:white",
           "colorchecker:orange", "constant:0.5"]


@st.composite
def sphere_materials(draw, name):
    kind = draw(st.sampled_from(["diffuse", "mirror", "glass", "lamp"]))
    unit = st.floats(0.0, 1.0)
    if kind == "glass":
        k_t = draw(st.floats(0.3, 1.0))
        material = {"k_t": k_t, "k_r": draw(st.floats(0.0, 1.0 - k_t)), "ior": draw(st.one_of(st.floats(1.2, 1.9), st.just("glass:BK7")))}
        if draw(st.booleans()):
            low, high = draw(st.floats(0.0, 2.0)), draw(st.floats(0.0, 2.0))
            material["absorption"] = {"wavelengths": [380, 780], "values": [low, high]}
        return {"name": name} | NO_DIRECT | material
    material = {"diffuse": draw(st.sampled_from(PATCHES)), "k_a": draw(unit), "k_d": draw(unit), "k_s": draw(unit),
                "n": draw(st.floats(1.0, 80.0)), "model": draw(st.sampled_from(["classic", "normalized"])),
                "specular": draw(st.sampled_from(["constant", "schlick", {"fresnel": "conductor", "ior": "metal:Au"}]))}
    if kind == "mirror":
        material["k_r"] = draw(st.floats(0.2, 1.0))
    if kind == "lamp":
        material |= {"emission": draw(st.sampled_from(["illuminant:D65", "illuminant:A"])),
                     "emission_intensity": draw(st.floats(0.5, 3.0))}
    return {"name": name} | material


@st.composite
def random_scenes(draw):
    count = draw(st.integers(1, 3))
    spheres = []
    for _ in range(count):
        radius = draw(st.floats(0.3, 0.8))
        centre = [draw(st.floats(-1.5, 1.5)), draw(st.floats(radius + 0.05, 2.0)), draw(st.floats(-1.5, 1.5))]
        spheres.append((centre, radius))
    # no sphere inside or touching another (a dielectric holds nothing: docs/scene.md)
    assume(all(np.linalg.norm(np.subtract(a, b)) > ra + rb + 0.05 for i, (a, ra) in enumerate(spheres) for b, rb in spheres[:i]))
    materials = [draw(sphere_materials(f"sphere {i}")) for i in range(count)]
    materials.append({"name": "floor", "diffuse": draw(st.sampled_from(PATCHES)), "k_s": draw(st.floats(0.0, 0.5)), "n": 10})
    lights = []
    for _ in range(draw(st.integers(1, 2))):
        if draw(st.booleans()):
            direction = draw(unit_vectors())
            lights.append({"type": "directional", "direction": [direction[0], abs(direction[1]) + 0.2, direction[2]]})
        else:
            lights.append({"position": [draw(st.floats(-3, 3)), draw(st.floats(3.2, 5)), draw(st.floats(-2, 4))],  # above the spheres
                           "attenuation": draw(st.sampled_from(["none", {"model": "offset", "c": 1.0},
                                                                {"model": "foley", "c1": 0.5, "c2": 0.1, "c3": 0.05}])),
                           "spectrum": draw(st.sampled_from(["illuminant:D65", "illuminant:FL11"]))})
    render = {"max_depth": draw(st.integers(1, 5)), "min_weight": draw(st.sampled_from([0.0, 1e-4, 1e-2])), "spectral_step": 0}
    return scene_of(materials, [{"type": "sphere", "center": c, "radius": r, "material": f"sphere {i}"}
                                for i, (c, r) in enumerate(spheres)]
                    + [{"type": "plane", "point": [0, 0, 0], "normal": [0, 1, 0], "material": "floor"}],
                    size=6, render=render, lights=lights, ambient={"intensity": draw(st.floats(0.0, 0.2))},
                    background={"intensity": draw(st.sampled_from([0.0, 0.3, 1.0]))},
                    camera={"position": [0, 1.5, 6], "look_at": [0, 0.7, 0], "fov": 50})


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
@given(random_scenes())
def test_random_scenes_against_the_oracle(scene):
    """reference, and factorized where it accepts the scene, against the oracle on the pixels whose path is stable: a
    ray that passes within the perturbation of a silhouette, a shadow edge or a truncation threshold may take another
    path in the renderer's arithmetic than in the oracle's, so only those whose path is the same under it are compared
    (the example is skipped where fewer than half are)."""
    image, stable = oracle(scene)
    assume(stable.mean() >= 0.5)
    reference = sp.render(scene, "reference", spectral=False)
    scale = np.abs(image.xyz).max(axis=-1, keepdims=True)
    assert np.all((np.abs(reference.xyz - image.xyz) <= ORACLE_REL * scale + ZERO_ABS)[stable])
    if scalar_path_weights(scene):
        with pytest.raises(sp.SceneError, match="cannot describe this scene's paths"):
            sp.render(scene, "factorized", spectral=False)
        return
    exact_fresnel = any(m.exact_fresnel for m in scene.materials)
    factorized = sp.render(scene, "factorized", spectral=False)
    tolerance = FRESNEL_TABLE_REL if exact_fresnel else FACTORIZED_REL
    assert np.all((np.abs(factorized.xyz - image.xyz) <= tolerance * scale + ZERO_ABS)[stable])
