"""Bugs a review planted one at a time, each of which the rest of the suite let through, each caught here by physics or
a closed form from docs/equation.md, docs/methods.md, docs/scene.md and docs/colorimetry.md (never by a stored image):

- total internal reflection: F = 1 beyond the critical angle, so a lossless dielectric keeps R + T = 1 (a furnace);
- render.max_depth: exactly that many bounces (mirrors that emit: a finite geometric sum);
- adaptive's midpoint check at a dispersive split (its stated accuracy against reference);
- bilinear image lookup, direct and in the recursion's two lookups (a mirror of constant W, and gold);
- emission_intensity, for every method;
- F against 1 − F at a dielectric (normal incidence: F = ((n − 1)/(n + 1))²);
- dispersion: each λ refracted by its own n(λ) (Snell's law traced in numpy);
- the reports' mean and max columns (against a ΔE2000 map computed with colour-science);
- the transport kernels run as Python (NUMBA_DISABLE_JIT=1) against the compiled ones.
"""

import os
import re
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import colour
import numpy as np
import pytest
from PIL import Image

import spectral_phong as sp
from spectral_phong import report
from spectral_phong.fresnel import normal_incidence_reflectance, refractive_index
from spectral_phong.methods import METHODS
from spectral_phong.scene import builtin_scene_path
from spectral_phong.scene_report import run_scene_report
from spectral_phong.texture import image_texture

from .tolerances import (
    ADAPTIVE_DELTA_E,
    ADAPTIVE_MIDPOINT_REL,
    BOUND_ROUNDING_ABS,
    CHECKER_EDGE_SQUARES,
    CLOSED_FORM_REL,
    NO_JIT_REL,
    TABLE_DECIMALS_ABS,
    TABLE_DIGITS_REL,
)

D65 = sp.spectrum("illuminant:D65")
GRID = sp.REFERENCE_GRID.wavelengths
NO_DIRECT = {"k_a": 0.0, "k_d": 0.0, "k_s": 0.0}  # a material of no Phong term: only mirror, glass or emission


def xyz_of(values: np.ndarray) -> np.ndarray:
    """XYZ of a radiance spectrum on the 1 nm grid, normalised by the D65 white (docs/colorimetry.md: Y = 1 for D65)."""
    return sp.spectral_to_xyz(values, GRID, white=D65.on_grid())


def dielectric_fresnel(cos_i, eta):
    """(F, cos θ_t) of docs/equation.md at an interface of η = n₁/n₂: ½(r_s² + r_p²), 1 beyond the critical angle."""
    cos_i, eta = np.asarray(cos_i, float), np.asarray(eta, float)
    sin2_t = eta**2 * (1.0 - cos_i**2)
    total = sin2_t >= 1.0
    cos_t = np.sqrt(np.where(total, 0.0, 1.0 - sin2_t))
    r_s = (eta * cos_i - cos_t) / (eta * cos_i + cos_t)
    r_p = (cos_i - eta * cos_t) / (cos_i + eta * cos_t)
    return np.where(total, 1.0, 0.5 * (r_s**2 + r_p**2)), cos_t


def ior_on_grid(ior) -> np.ndarray:
    """n(λ) on the 1 nm grid of a number or a library name."""
    return np.full(GRID.size, float(ior)) if isinstance(ior, float) else refractive_index(ior).on_grid()[0]


def scene_of(materials, objects, render=None, base_dir=None, **sections):
    # light_samples 0: the emitting planes here are seen, and light nothing (an infinite plane has no area to draw from)
    settings = {"width": 1, "height": 1, "spectral_step": 0, "white": "illuminant:D65", "min_weight": 0.0,
                "light_samples": 0} | (render or {})
    return sp.Scene.from_dict({"render": settings, "materials": materials, "objects": objects} | sections, source="planted",
                              base_dir=base_dir)


def head_on_camera(z: float, towards: float = 0.0, x: float = 0.0, y: float = 0.0) -> dict:
    """An orthographic camera at (x, y, z) looking along z towards z = ``towards``, one pixel wide: its ray is the axis."""
    return {"type": "orthographic", "position": [x, y, z], "look_at": [x, y, towards], "height": 1e-6}


# 1. Total internal reflection ----------------------------------------------------------------------------------------

@pytest.mark.parametrize("ior, method", [(1.5, "reference"), (1.5, "factorized"), ("glass:BK7", "reference")])
@pytest.mark.parametrize("degrees", [30.0, 41.2, 60.0, 80.0, 89.5])
def test_dielectric_total_internal_reflection_keeps_the_furnace_uniform(ior, method, degrees):
    """A camera inside a lossless glass half-space (z < 0) looking up at its surface at θ from the normal, in a uniform
    background B: the ray splits into F (reflected down into the glass, where it leaves the scene: B) and 1 − F
    (refracted out: B), so every pixel is B whatever F is (R + T = 1), beyond the critical angle too, where F = 1 (BK7's
    n 1.51–1.54 puts it at 40.6°–41.5°: at 41.2° the short wavelengths reflect totally, the long ones split)."""
    n = ior_on_grid(ior)
    theta = np.radians(degrees)
    total = n * np.sin(theta) > 1.0
    if degrees >= 60.0:
        assert total.all()  # every λ reflects totally: the reflected branch carries the whole weight
    elif degrees == 41.2 and ior == "glass:BK7":
        assert 0 < total.sum() < total.size  # the short wavelengths reflect totally, the long ones split
    direction = [np.sin(theta), 0.0, np.cos(theta)]
    scene = scene_of([{"name": "glass", "k_t": 1.0, "ior": ior} | NO_DIRECT],
                     [{"type": "plane", "point": [0, 0, 0], "normal": [0, 0, 1], "material": "glass"}],
                     render={"width": 2, "height": 2, "max_depth": 4},
                     camera={"type": "orthographic", "position": [0, 0, -1], "look_at": np.add([0, 0, -1], direction).tolist(),
                             "height": 1e-3},
                     background={"spectrum": "illuminant:D65", "intensity": 1.0})
    result = sp.render(scene, method)
    background = xyz_of(D65.on_grid())
    assert result.truncation_bound == 0.0  # a ray meets one surface and leaves the scene: max_depth 4 cuts nothing
    error = np.abs(result.xyz - background).max()
    assert error <= result.truncation_bound + BOUND_ROUNDING_ABS, (error, result.truncation_bound)


# 2. render.max_depth -------------------------------------------------------------------------------------------------

@pytest.mark.parametrize("method", ["reference", "grid", "adaptive", "quadrature", "rgb", "factorized"])
@pytest.mark.parametrize("max_depth", [0, 1, 4])
def test_max_depth_traces_exactly_that_many_mirror_bounces(method, max_depth):
    """Two parallel mirrors (k_r = ½, constant W) that also emit E, the camera's ray zigzagging between them at 45°:
    the camera ray (depth 0) sees E, its reflection (depth 1) k_r E, ..., and a path stops after max_depth bounces
    (docs/equation.md), so a pixel is E Σ_{j=0..max_depth} k_r^j, and what is cut, E k_r^(max_depth+1)/(1 − k_r), lies
    within the stated truncation bound. (Hero is left out: its estimate is noisy, not a closed form.)"""
    k_r = 0.5
    mirror = {"name": "mirror", "k_r": k_r, "emission": "illuminant:D65"} | NO_DIRECT
    scene = scene_of([mirror], [{"type": "plane", "point": [0, 0, 0], "normal": [0, 0, 1], "material": "mirror"},
                                {"type": "plane", "point": [0, 0, 1], "normal": [0, 0, -1], "material": "mirror"}],
                     render={"width": 2, "height": 2, "max_depth": max_depth},
                     camera={"type": "orthographic", "position": [0, 0, 0.5], "look_at": [1, 0, -0.5], "height": 0.01})
    result = sp.render(scene, method)
    emission = xyz_of(D65.on_grid())
    expected = emission * sum(k_r**j for j in range(max_depth + 1))
    np.testing.assert_allclose(result.xyz, np.broadcast_to(expected, result.xyz.shape), rtol=CLOSED_FORM_REL)
    cut = np.abs(emission / (1.0 - k_r) - result.xyz).max()
    assert cut <= result.truncation_bound + BOUND_ROUNDING_ABS


# 3. adaptive's midpoint split ----------------------------------------------------------------------------------------

def test_adaptive_midpoint_split_matches_reference_through_an_absorption_band():
    """A BK7 ball with a narrow absorption band (σ(λ) a 10 nm wide bump at 540 nm, like a didymium filter) before a
    uniform background: each 1 nm path of the dispersive split weighs e^(−σ_λ d), which bends sharply across the band,
    so the line between two traced paths 32 nm apart (auto's stride on the glass scene) misses the midpoint by 10% to
    100% across the band: adaptive must bisect there, down to where its midpoint check (2.5e-3) holds. render.step = 1
    makes the shared paths reference's own, so what remains is the split's interpolation alone."""
    wavelengths = np.arange(360.0, 831.0)
    sigma = 0.2 + 0.5 * np.exp(-(((wavelengths - 540.0) / 10.0) ** 2))
    glass = {"name": "didymium", "k_t": 1.0, "ior": "glass:BK7",
             "absorption": {"wavelengths": wavelengths.tolist(), "values": sigma.tolist()}} | NO_DIRECT
    scene = scene_of([glass], [{"type": "sphere", "center": [0, 0, 0], "radius": 1.0, "material": "didymium"}],
                     render={"width": 24, "height": 24, "max_depth": 6, "min_weight": 1e-4, "step": 1.0, "dispersion_step": 32},
                     camera={"position": [0, 0, 4], "look_at": [0, 0, 0], "fov": 32},
                     background={"spectrum": "illuminant:D65", "intensity": 1.0})
    reference, adaptive = sp.render(scene, "reference", spectral=False), sp.render(scene, "adaptive", spectral=False)
    assert adaptive.method == "adaptive"
    relative = np.abs(adaptive.xyz - reference.xyz).max(axis=-1) / reference.xyz[..., 1]
    white_xy = colour.XYZ_to_xy(scene.white_xyz())
    delta_e = colour.delta_E(colour.XYZ_to_Lab(adaptive.xyz, white_xy), colour.XYZ_to_Lab(reference.xyz, white_xy),
                             method="CIE 2000")
    assert relative.max() <= ADAPTIVE_MIDPOINT_REL and delta_e.max() <= ADAPTIVE_DELTA_E, (relative.max(), delta_e.max())


# 4. bilinear image lookup --------------------------------------------------------------------------------------------

# A 2×2 sRGB image of four very different colours; row 0 is the top (v = 1), column 0 the left (u = 0).
TEXELS = np.array([[[230, 20, 10], [10, 40, 220]],
                   [[20, 200, 30], [245, 245, 240]]], dtype=np.uint8)
GOLD = {"fresnel": "conductor", "ior": "metal:Au"}


@pytest.fixture(scope="module")
def two_by_two(tmp_path_factory):
    folder = tmp_path_factory.mktemp("texture")
    Image.fromarray(TEXELS).save(folder / "four.png")
    return folder


def textured_floor(folder, x, y, mirror=None):
    """The image on the plane z = 0 (u = x, v = y: docs/scene.md, "Texture coordinates", û = x̂, v̂ = n × û = ŷ), lit
    head-on (N·L = 1, k_d = 1) by a directional D65 and seen along −z at (x, y) directly, or, with ``mirror`` (k_r,
    specular), in a mirror at z = 2 by a camera below it looking up (the light's shadow rays off: the mirror would block
    them)."""
    materials = [{"name": "floor", "diffuse": {"texture": "four.png"}, "k_a": 0.0, "k_d": 1.0, "k_s": 0.0}]
    objects = [{"type": "plane", "point": [0, 0, 0], "normal": [0, 0, 1], "u_axis": [1, 0, 0], "material": "floor"}]
    camera = head_on_camera(3.0, 0.0, x, y)
    if mirror is not None:
        materials.append({"name": "mirror", "k_r": mirror[0], "specular": mirror[1]} | NO_DIRECT)
        objects.append({"type": "plane", "point": [0, 0, 2], "normal": [0, 0, -1], "material": "mirror"})
        camera = head_on_camera(1.0, 2.0, x, y)
    return scene_of(materials, objects, base_dir=folder, camera=camera,
                    lights=[{"type": "directional", "direction": [0, 0, 1], "shadows": False}])


@pytest.mark.parametrize("view, method", [("directly", "reference"), ("directly", "factorized"), ("in a mirror", "reference"),
                                          ("in a mirror", "factorized"), ("in gold", "reference")])
def test_image_texture_lookup_is_bilinear_between_texel_centres(two_by_two, view, method):
    """Between the four texel centres (u, v = ¼ or ¾) the reflectance is the bilinear blend of the four texels'
    reflectances (docs/scene.md: "bilinear ... in reflectance"), so by linearity the pixel's XYZ is the blend of theirs:
    (1 − b)((1 − a) O₁₀ + a O₁₁) + b((1 − a) O₀₀ + a O₀₁) at u = ¼ + a/2, v = ¼ + b/2, times the mirror's weight
    (k_r, or gold's normal-incidence reflectance per λ, which the recursion's per-sample palette lookup serves)."""
    texture = image_texture(two_by_two / "four.png")
    texel = {(row, column): texture.reflectance(row, column, GRID) for row in (0, 1) for column in (0, 1)}
    mirror, weight = {"directly": (None, 1.0), "in a mirror": ((0.9, "constant"), 0.9),
                      "in gold": ((1.0, GOLD), normal_incidence_reflectance(*refractive_index("metal:Au").on_grid()))}[view]
    for a, b in [(0.0, 0.0), (0.3, 0.0), (0.5, 0.5), (0.8, 0.25), (0.1, 0.9)]:
        blend = (1 - b) * ((1 - a) * texel[1, 0] + a * texel[1, 1]) + b * ((1 - a) * texel[0, 0] + a * texel[0, 1])
        expected = xyz_of(D65.on_grid() * blend * weight)
        xyz = sp.render(textured_floor(two_by_two, 0.25 + a / 2, 0.25 + b / 2, mirror), method).xyz[0, 0]
        np.testing.assert_allclose(xyz, expected, rtol=CLOSED_FORM_REL, err_msg=f"{view}, a = {a}, b = {b}")


# 5. emission_intensity -----------------------------------------------------------------------------------------------

F_GLASS = ((1.5 - 1.0) / (1.5 + 1.0)) ** 2  # n = 1.5 at normal incidence
# How an emitting plane is seen along the camera's axis, and what weighs it: (the object between, the plane's z, weight).
EMITTER_VIEWS = {
    "directly": (None, -4.0, 1.0),
    "in a mirror": ({"name": "mirror", "k_r": 0.8}, 5.0, 0.8),  # the lamp behind the camera, a mirror ball before it
    # through a ball of n = 1.5 at normal incidence: (1 − F)² Σ F^2k over the inter-reflections max_depth 10 allows
    "through glass": ({"name": "glass", "k_t": 1.0, "ior": 1.5}, -4.0, (1 - F_GLASS) ** 2 * sum(F_GLASS ** (2 * k) for k in range(5))),
}


def emitter_scene(view: str, intensity: float) -> sp.Scene:
    between, z, _ = EMITTER_VIEWS[view]
    lamp = {"name": "lamp", "emission": "illuminant:D65", "emission_intensity": intensity} | NO_DIRECT
    objects = [{"type": "plane", "point": [0, 0, z], "normal": [0, 0, 1], "material": "lamp"}]
    materials = [lamp]
    if between is not None:
        materials.append(between | NO_DIRECT)
        objects.append({"type": "sphere", "center": [0, 0, 0], "radius": 1.0, "material": between["name"]})
    return scene_of(materials, objects, render={"max_depth": 10}, camera=head_on_camera(3.0))


@pytest.mark.parametrize("method", list(METHODS))
@pytest.mark.parametrize("view", list(EMITTER_VIEWS))
def test_emission_intensity_scales_the_emitter_for_every_method(view, method):
    """An emitter of D65 at emission_intensity 2.5 is 2.5 times the same render at 1 (radiance is linear in E; the same
    samples, so to rounding for hero too), and for every method but hero's noisy estimate the closed form: Y = 2.5 × the
    path's weight, D65 being the white (docs/colorimetry.md: a library emitter at intensity 1 has Y = 1)."""
    one, brighter = sp.render(emitter_scene(view, 1.0), method), sp.render(emitter_scene(view, 2.5), method)
    np.testing.assert_allclose(brighter.xyz, 2.5 * one.xyz, rtol=CLOSED_FORM_REL)
    if method != "hero":
        expected = 2.5 * EMITTER_VIEWS[view][2] * xyz_of(D65.on_grid())
        np.testing.assert_allclose(brighter.xyz[0, 0], expected, rtol=CLOSED_FORM_REL)


# 6. F and 1 − F at a dielectric ---------------------------------------------------------------------------------------

def through_and_back(n: np.ndarray, max_depth: int) -> tuple[np.ndarray, np.ndarray]:
    """(T, R) per λ of a glass ball seen along a diameter, at normal incidence, F = ((n − 1)/(n + 1))²: what reaches a
    lamp behind it, (1 − F)² Σ F^2k, the k-th inter-reflection arriving at depth 2 + 2k; and what comes back towards
    the camera, F + (1 − F)² Σ F^(2k+1), arriving at depth 1 and 3 + 2k; both over the depths max_depth allows."""
    f = ((n - 1.0) / (n + 1.0)) ** 2
    through = (1 - f) ** 2 * sum(f ** (2 * k) for k in range(max_depth) if 2 + 2 * k <= max_depth)
    back = f + (1 - f) ** 2 * sum(f ** (2 * k + 1) for k in range(max_depth) if 3 + 2 * k <= max_depth)
    return through, back


@pytest.mark.parametrize("ior, method", [(1.5, "reference"), (1.5, "factorized"), ("glass:BK7", "reference")])
@pytest.mark.parametrize("max_depth", [2, 3, 12])
def test_dielectric_at_normal_incidence_transmits_and_reflects_its_fresnel_fractions(ior, method, max_depth):
    """A glass ball between two lamps, seen along its diameter: lit from behind (a lamp at z = −4) the pixel is
    T E, lit from the camera's side (a lamp at z = 5, behind the camera) it is R E, with F = 0.04 for n = 1.5
    (docs/equation.md: F reflected, 1 − F transmitted at each interface); and the infinite sums, T + R = 1, lie
    within the stated bound."""
    n = ior_on_grid(ior)
    through, back = through_and_back(n, max_depth)
    deep_through, deep_back = through_and_back(n, 400)
    np.testing.assert_allclose(deep_through + deep_back, 1.0, rtol=CLOSED_FORM_REL)  # lossless: R + T = 1
    for behind, front, weight, limit in ((1.0, 0.0, through, deep_through), (0.0, 1.0, back, deep_back)):
        lamps = [{"name": name, "emission": "illuminant:D65", "emission_intensity": intensity} | NO_DIRECT
                 for name, intensity in (("behind", behind), ("front", front))]
        scene = scene_of([{"name": "glass", "k_t": 1.0, "ior": ior} | NO_DIRECT] + lamps,
                         [{"type": "sphere", "center": [0, 0, 0], "radius": 1.0, "material": "glass"},
                          {"type": "plane", "point": [0, 0, -4], "normal": [0, 0, 1], "material": "behind"},
                          {"type": "plane", "point": [0, 0, 5], "normal": [0, 0, -1], "material": "front"}],
                         render={"max_depth": max_depth}, camera=head_on_camera(3.0))
        result = sp.render(scene, method)
        np.testing.assert_allclose(result.xyz[0, 0], xyz_of(D65.on_grid() * weight), rtol=CLOSED_FORM_REL)
        cut = np.abs(xyz_of(D65.on_grid() * limit) - result.xyz[0, 0]).max()
        assert cut <= result.truncation_bound + BOUND_ROUNDING_ABS


# 7. Dispersion: n(λ) per wavelength ----------------------------------------------------------------------------------

WALL_DISTANCE, SQUARE, VIEW_HEIGHT, VIEW_PIXELS = 20.0, 0.5, 2.2, 96


def ball_lens_scene(nm: int) -> sp.Scene:
    """A BK7 ball of radius 1 at the origin seen by an orthographic camera along −z, a black-and-white checker wall
    (squares of SQUARE) far behind at z = −WALL_DISTANCE, lit by a monochromatic ambient at ``nm``; max_depth 2 keeps
    the straight-through path and the front reflection (the internal reflections are cut)."""
    wall = {"name": "wall", "diffuse": {"checker": ["constant:1", "constant:0"], "scale": SQUARE}, "k_a": 1.0, "k_d": 0.0, "k_s": 0.0}
    return scene_of([{"name": "BK7", "k_t": 1.0, "ior": "glass:BK7"} | NO_DIRECT, wall],
                    [{"type": "sphere", "center": [0, 0, 0], "radius": 1.0, "material": "BK7"},
                     {"type": "plane", "point": [0, 0, -WALL_DISTANCE], "normal": [0, 0, 1], "u_axis": [1, 0, 0], "material": "wall"}],
                    render={"width": VIEW_PIXELS, "height": VIEW_PIXELS, "max_depth": 2},
                    camera={"type": "orthographic", "position": [0, 0, 3], "look_at": [0, 0, 0], "height": VIEW_HEIGHT},
                    ambient={"spectrum": f"monochromatic:{nm}", "intensity": 1.0})


def snell_landing(n: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Per pixel (docs/scene.md, "Pixels": an orthographic camera's parallel rays through the pixel centres), traced in
    numpy by Snell's law T = η d + (η cos θ − cos θ_t) N (docs/equation.md) through the ball of index n: the checker's
    reflectance where the straight-through ray lands (1 where ⌊u/s⌋ + ⌊v/s⌋ is even), its weight (1 − F₁)(1 − F₂) (1
    for a ray that misses the ball), the landing's distance to the nearest edge, and how far apart neighbouring pixels'
    landings are (what a pixel's ray cone spans there, which the texture lookup filters over), both in squares."""
    half = VIEW_HEIGHT / 2.0
    centres = (np.arange(VIEW_PIXELS) + 0.5) / VIEW_PIXELS
    x, y = np.meshgrid((2.0 * centres - 1.0) * half, (1.0 - 2.0 * centres) * half)  # rows top to bottom
    down = np.array([0.0, 0.0, -1.0])
    hit = x**2 + y**2 < 1.0
    entry = np.stack([x, y, np.sqrt(np.where(hit, 1.0 - x**2 - y**2, 0.0))], axis=-1)  # the outward normal, too
    f_in, cos_t = dielectric_fresnel(entry[..., 2], 1.0 / n)
    inside = down / n + ((entry[..., 2] / n - cos_t)[..., None]) * entry
    exit_point = entry - 2.0 * np.einsum("...i,...i", entry, inside)[..., None] * inside
    cos_out = np.einsum("...i,...i", inside, exit_point)
    f_out, cos_t = dielectric_fresnel(cos_out, n)
    out = n * inside - ((n * cos_out - cos_t)[..., None]) * exit_point
    start = np.where(hit[..., None], exit_point, np.stack([x, y, np.full_like(x, 3.0)], axis=-1))
    direction = np.where(hit[..., None], out, down)
    landing = start + ((-WALL_DISTANCE - start[..., 2]) / direction[..., 2])[..., None] * direction
    u, v = landing[..., 0] / SQUARE, landing[..., 1] / SQUARE
    white = (np.floor(u) + np.floor(v)) % 2 == 0
    edge = np.minimum(np.abs(u - np.round(u)), np.abs(v - np.round(v)))
    spacing = np.max(np.abs(np.stack(np.gradient(u) + np.gradient(v))), axis=0)
    return white.astype(float), np.where(hit, (1.0 - f_in) * (1.0 - f_out), 1.0), edge, spacing


@pytest.mark.parametrize("method, settings", [("reference", {}), ("adaptive", {"step_nm": 1.0, "dispersion_step_nm": 1})],
                         ids=["reference", "adaptive at every nm"])
def test_dispersion_images_each_wavelength_through_its_own_index(method, settings):
    """A ball lens images the far checker differently at 450 and 650 nm (BK7: n 1.525 against 1.515): at each λ a
    pixel whose cone lands inside one square is T ρ(landing) of the numpy Snell trace at n(λ), plus what the other
    paths (the front reflection) carry, which weigh 1 − T in all and see at most Y = 1; and the two images differ in
    many pixels (their prediction does)."""
    n = refractive_index("glass:BK7").on_grid()[0]
    predicted, rendered = {}, {}
    for nm in (450, 650):
        white, through, edge, spacing = predicted[nm] = snell_landing(n[nm - 360])
        scene = ball_lens_scene(nm)
        y = rendered[nm] = sp.render(replace(scene, render=replace(scene.render, **settings)), method, spectral=False).xyz[..., 1]
        # Where a pixel's cone lies inside one square the filtered checker reads that square exactly; the cone's width
        # is about the neighbours' landing spacing (its half is what must fit): pixels nearer an edge are left out.
        classified = edge > np.maximum(spacing, CHECKER_EDGE_SQUARES)
        assert classified.sum() >= VIEW_PIXELS**2 // 8, classified.sum()  # enough pixels left to test
        excess = np.where(classified, np.abs(y - through * white) - (1.0 - through), 0.0)
        assert excess.max() <= BOUND_ROUNDING_ABS, f"{nm} nm: {np.sum(excess > BOUND_ROUNDING_ABS)} pixels off the n(λ) image"
    # Pixels whose straight-through path carries most of the weight at both λ and lands on the other colour at 650 nm:
    # one n for both would image them alike, T ρ off by T, past the 1 − T the test allows.
    changed = (predicted[450][0] != predicted[650][0]) & (predicted[450][1] > 0.5) & (predicted[650][1] > 0.5)
    assert changed.sum() >= VIEW_PIXELS
    # One n for both λ would render them alike bit for bit (the ambient is the white at each, and n is all that
    # depends on λ); n(λ) moves the filtered landings and the Fresnel weights in many pixels.
    assert np.sum(np.abs(rendered[450] - rendered[650]) > BOUND_ROUNDING_ABS) >= VIEW_PIXELS


# 8. The reports' mean and max columns --------------------------------------------------------------------------------

def markdown_rows(lines, header: str) -> dict[str, list[str]]:
    """{first cell → the other cells} of the Markdown table whose header row starts with ``header``."""
    start = next(i for i, line in enumerate(lines) if line.startswith(header))
    rows = {}
    for line in lines[start + 2:]:
        if not line.startswith("|"):
            break
        cells = [cell.strip() for cell in line.strip("|").split("|")]
        rows[cells[0]] = cells[1:]
    return rows


def delta_e_map(xyz, reference, white_xyz):
    """ΔE2000 of xyz against reference in CIELAB of the white, by colour-science (not the project's own)."""
    white_xy = colour.XYZ_to_xy(white_xyz)
    return colour.delta_E(colour.XYZ_to_Lab(xyz, white_xy), colour.XYZ_to_Lab(reference, white_xy), method="CIE 2000")


def test_scene_report_table_mean_and_max_summarise_the_delta_e_map(tmp_path):
    """spectral-phong report SCENE: each method's row gives the mean, 95th percentile and max of its ΔE2000 map against
    reference over the pixels that see a surface, and (render.adapt set) the sentence on the Bradford adaptation the
    mean and max of its map; each recomputed here from the renders, with colour-science."""
    scene = scene_of([{"name": "red", "diffuse": "colorchecker:red", "k_s": 0.2}, {"name": "blue", "diffuse": "colorchecker:blue"}],
                     [{"type": "sphere", "center": [-0.6, 0, 0], "radius": 0.6, "material": "red"},
                      {"type": "sphere", "center": [0.7, 0, 0], "radius": 0.5, "material": "blue"}],
                     render={"width": 12, "height": 8, "adapt": True, "white": "illuminant:FL11"},
                     camera={"position": [0, 0, 4], "look_at": [0, 0, 0], "fov": 40}, ambient={"intensity": 0.1},
                     lights=[{"type": "directional", "direction": [0.3, 0.5, 1], "spectrum": "illuminant:FL11"}])
    methods = [("rgb", {}), ("grid", {"step_nm": 20.0})]
    run_scene_report(tmp_path, scene, "two balls", [], methods, progress=False)
    markdown = (tmp_path / "report.md").read_text()
    rows = markdown_rows(markdown.splitlines(), "| method | mean | p95 | max |")
    reference = sp.render(scene, "reference", spectral=False).xyz
    covered = reference[..., 1] > 0.0  # the ambient lights every surface: a pixel sees one where its Y > 0
    white = scene.white_xyz()
    for (method, changes), label in zip(methods, rows):
        xyz = sp.render(replace(scene, render=replace(scene.render, **changes)), method, spectral=False).xyz
        errors = delta_e_map(xyz[covered], reference[covered], white)
        assert errors.max() > (1 + 10 * TABLE_DIGITS_REL) * errors.mean()  # a max column holding the mean would show
        mean, p95, top = (float(cell) for cell in rows[label][:3])
        assert mean == pytest.approx(errors.mean(), rel=TABLE_DIGITS_REL), label
        assert p95 == pytest.approx(np.percentile(errors, 95), rel=TABLE_DIGITS_REL), label
        assert top == pytest.approx(errors.max(), rel=TABLE_DIGITS_REL), label
    d65 = colour.xy_to_XYZ(colour.CCS_ILLUMINANTS["CIE 1931 2 Degree Standard Observer"]["D65"])
    adapted = colour.chromatic_adaptation(reference[covered], white, d65, method="Von Kries", transform="Bradford")
    shift = delta_e_map(adapted, reference[covered], d65)
    assert shift.max() > (1 + 10 * TABLE_DIGITS_REL) * shift.mean()
    mean, top = (float(value) for value in re.search(r"in CIELAB of D65: mean ([^,]+), max ([^ ]+)\.", markdown).groups())
    assert mean == pytest.approx(shift.mean(), rel=TABLE_DIGITS_REL)
    assert top == pytest.approx(shift.max(), rel=TABLE_DIGITS_REL)


def test_lamp_accuracy_table_mean_and_max_summarise_the_patch_errors():
    """The ColorChecker table of a lamp (report.lamp_accuracy_table): per method the mean and max over the 24 patches of
    each patch's ΔE2000 against reference, and the worst patch; recomputed from the patch renders with colour-science."""
    lamp = "FL11"
    table = markdown_rows(report.lamp_accuracy_table(report.lamp_accuracy(lamp, [("rgb", {})], adaptations=())),
                          "| method | mean | max |")
    xyz, reference = report.patch_xyz(lamp, "rgb"), report.patch_xyz(lamp, "reference")
    spd = sp.spectrum(f"illuminant:{lamp}").on_grid()
    per_patch = delta_e_map(xyz, np.broadcast_to(reference, xyz.shape), sp.spectral_to_xyz(spd, GRID, white=spd)).mean(axis=1)
    assert per_patch.max() > (1 + 10 * TABLE_DIGITS_REL) * per_patch.mean()
    mean, top, worst = table["rgb"]
    assert float(mean) == pytest.approx(per_patch.mean(), rel=TABLE_DIGITS_REL)
    assert float(top) == pytest.approx(per_patch.max(), rel=TABLE_DIGITS_REL)
    assert worst == report.PATCHES[int(np.argmax(per_patch))]


def test_textures_table_mean_and_max_rows_summarise_the_patches():
    """The textures section of the colour-accuracy report: per patch the ΔE2000 of the sRGB-image chart against the
    measured-spectra chart under the lamp, then **mean** and **max** rows over the 24 (printed to 2 decimals);
    recomputed from the two charts' patch renders with colour-science."""
    lamp = "FL11"
    lines = report._textures_markdown({lamp: report.texture_accuracy(lamp)})
    spd = sp.spectrum(f"illuminant:{lamp}").on_grid()
    errors = delta_e_map(report.chart_patches("png", lamp), report.chart_patches("exr", lamp),
                         sp.spectral_to_xyz(spd, GRID, white=spd))
    bold = {re.sub(r"\*", "", line.split("|")[1]).strip(): float(re.sub(r"\*", "", line.split("|")[2]))
            for line in lines if line.startswith("| **")}
    assert errors.max() > errors.mean() + 10 * TABLE_DECIMALS_ABS
    assert bold["mean"] == pytest.approx(errors.mean(), abs=TABLE_DECIMALS_ABS)
    assert bold["max"] == pytest.approx(errors.max(), abs=TABLE_DECIMALS_ABS)


def test_hero_few_samples_table_summarises_its_errors():
    """The stability report's hero table (ColorChecker under FL11, seed 3): per sample count the mean, 95th percentile
    and max over every pixel of every patch of ΔE2000 against reference, printed to 2 decimals."""
    rows = markdown_rows(report._hero_few_samples(), "| samples |")
    reference = report.patch_xyz("FL11", "reference")
    spd = sp.spectrum("illuminant:FL11").on_grid()
    for samples in (1, 2, 3, 4):
        xyz = report.patch_xyz("FL11", "hero", {"samples": samples}, seed=3)
        errors = delta_e_map(xyz, np.broadcast_to(reference, xyz.shape), sp.spectral_to_xyz(spd, GRID, white=spd)).ravel()
        assert errors.max() > errors.mean() + 10 * TABLE_DECIMALS_ABS
        mean, p95, top = (float(cell) for cell in rows[str(samples)])
        assert mean == pytest.approx(errors.mean(), abs=TABLE_DECIMALS_ABS)
        assert p95 == pytest.approx(np.percentile(errors, 95), abs=TABLE_DECIMALS_ABS)
        assert top == pytest.approx(errors.max(), abs=TABLE_DECIMALS_ABS)


# 9. The transport kernels as Python ----------------------------------------------------------------------------------

NO_JIT_METHODS = ["reference", "grid", "adaptive", "quadrature", "hero", "rgb", "factorized"]


def no_jit_scene(ior) -> sp.Scene:
    """3×2 pixels of a glass ball (n = ``ior``), a mirror behind, a lamp seen directly, a ColorChecker image on the floor
    (bilinear lookup) under a directional light with shadows, an ambient and a background."""
    return sp.Scene.from_dict({
        "render": {"width": 3, "height": 2, "spectral_step": 20, "white": "illuminant:D65", "max_depth": 4, "samples": 4},
        "camera": {"position": [0.3, 1.2, 4.0], "look_at": [0, 0.6, 0], "fov": 50},
        "ambient": {"intensity": 0.1},
        "background": {"spectrum": "illuminant:A", "intensity": 0.3},
        "lights": [{"type": "directional", "direction": [0.3, 1.0, 0.4]}],
        "materials": [
            {"name": "glass", "k_t": 1.0, "ior": ior} | NO_DIRECT,
            {"name": "mirror", "k_a": 0.0, "k_d": 0.1, "k_s": 0.0, "k_r": 0.8},
            {"name": "lamp", "emission": "illuminant:D65", "emission_intensity": 2.0} | NO_DIRECT,
            {"name": "floor", "diffuse": {"texture": "textures/colorchecker.png"}, "k_s": 0.2},
        ],
        "objects": [
            {"type": "sphere", "center": [0.0, 0.8, 0.5], "radius": 0.7, "material": "glass"},
            {"type": "sphere", "center": [2.2, 1.6, -1.1], "radius": 0.5, "material": "lamp"},
            {"type": "plane", "point": [0, 0, -2.5], "normal": [0, 0, 1], "material": "mirror"},
            {"type": "plane", "point": [0, 0, 0], "normal": [0, 1, 0], "material": "floor", "texture_scale": 2.0},
        ],
    }, source="no-jit", base_dir=builtin_scene_path("glass").parent)


NO_JIT_SCENES = {"n 1.5": 1.5, "BK7": "glass:BK7"}  # factorized accepts the first (scalar path weights) alone


def no_jit_renders(path: str) -> None:
    """Renders every scene with every method that accepts it into the .npz ``path`` (run with NUMBA_DISABLE_JIT=1)."""
    import numba

    arrays = {"disable_jit": np.array(bool(numba.config.DISABLE_JIT))}
    for label, ior in NO_JIT_SCENES.items():
        for method in NO_JIT_METHODS:
            key = f"{label}/{method}"
            try:
                result = sp.render(no_jit_scene(ior), method)
            except sp.SceneError as error:  # refused, as factorized refuses dispersion: the same refusal is expected
                arrays[key + "/refused"] = np.array(str(error))
                continue
            except Exception as error:  # reported to the parent test, which fails on it
                arrays[key + "/error"] = np.array(f"{type(error).__name__}: {error}")
                continue
            arrays[key + "/xyz"], arrays[key + "/bound"] = result.xyz, np.array(result.truncation_bound)
            arrays[key + "/spectral"] = result.spectral if result.spectral is not None else np.empty(0, np.float32)
    np.savez(path, **arrays)


@pytest.fixture(scope="module")
def python_kernels(tmp_path_factory):
    """The no-JIT renders, from one subprocess (numba reads NUMBA_DISABLE_JIT once, at import)."""
    path = tmp_path_factory.mktemp("no_jit") / "renders.npz"
    root = Path(__file__).resolve().parents[1]
    # Numba's error model is numpy's (0/0 is NaN, silently) and its int64 arithmetic wraps; as Python the same
    # operations on numpy scalars warn (RuntimeWarning: invalid value, overflow), so those warnings are not errors here.
    completed = subprocess.run([sys.executable, "-W", "ignore::RuntimeWarning", "-c",
                                f"from tests.test_planted_bugs import no_jit_renders; no_jit_renders({str(path)!r})"],
                               cwd=root, env=os.environ | {"NUMBA_DISABLE_JIT": "1"}, capture_output=True, text=True, timeout=300)
    assert completed.returncode == 0, completed.stderr[-3000:]
    with np.load(path) as renders:
        renders = dict(renders)
    assert renders.pop("disable_jit"), "the subprocess ran the compiled kernels"
    return renders


@pytest.mark.parametrize("method", NO_JIT_METHODS)
def test_transport_kernels_as_python_equal_the_compiled_kernels(python_kernels, method):
    """Tiny recursive scenes rendered by the kernels run as Python (NUMBA_DISABLE_JIT=1, the coverage and debugging run)
    equal the compiled render: the same arithmetic, so rounding at most."""
    for label, ior in NO_JIT_SCENES.items():
        key = f"{label}/{method}"
        assert key + "/error" not in python_kernels, str(python_kernels.get(key + "/error"))
        try:
            compiled = sp.render(no_jit_scene(ior), method)
        except sp.SceneError:
            assert key + "/refused" in python_kernels
            continue
        np.testing.assert_allclose(python_kernels[key + "/xyz"], compiled.xyz, rtol=NO_JIT_REL, atol=0.0, err_msg=key)
        assert float(python_kernels[key + "/bound"]) == pytest.approx(compiled.truncation_bound, rel=NO_JIT_REL, abs=0.0)
        if compiled.spectral is not None:
            np.testing.assert_allclose(python_kernels[key + "/spectral"], compiled.spectral, rtol=NO_JIT_REL, atol=0.0, err_msg=key)
