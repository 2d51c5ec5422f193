"""Bounded Whitted recursion per spectral sample: mirrors, dielectrics with dispersion and absorption, emitters.

Notation as in _kernels/phong.py and _kernels/geometry.py, and:
k_r, k_t   mirror and transmission coefficients; W_r the mirror's weight, 1 or F(θ_v, λ)
n_λ, η     a dielectric's refractive index at a sample; η = n₁/n₂ across an interface
σ_λ        absorption per scene unit inside a dielectric; E_λ emission; B_λ background
w          a path's weight per sample: the product of the weights above along it

    I_λ = E_λ + [Phong terms] + k_r W_r I_λ(R_v) + k_t [F I_λ(R_v) + (1 − F) e^(−σ_λ d) I_λ(T_v(λ))]

A path entry carries a ray cone [AkenineMoller2019]: its width at the surface it leaves and its spread per unit
of t; width += spread t along a segment, and at a surface of signed curvature κ (1/r on a sphere seen from
outside, −1/r from inside, 0 on planes and triangles) a mirror adds 2κ × width to the spread and a refraction of
η = n₁/n₂ makes it η spread − (1 − η) κ width (the paraxial vergence of a refracting surface). A texture is read
over the cone's footprint where the path lands (_kernels/texture.py).

The kernel runs in named stages, each a function below: camera ray (_shade_task) → nearest hit (nearest_hit)
→ hit frame (hit_frame) → shade the hit (_add_emitted, _shade_local: ambient and each light with its filtered
shadow, shadow_transmittance) → split (_split: mirror, Fresnel reflect and transmit, the method's wavelength policy
at a dispersive dielectric) → push and pop the path stack (_push, _follow_entry) → accumulate the pixel
(_accumulate_pixel). Methods are strategies over these stages, chosen by their inputs (TransportSetup): the samples a
path carries (all of a SpectralSampling's, or hero's), adaptive's bisection of a dispersive split
(_next_fine_path), and scalar-weight paths summed through precomputed output functionals.

A pixel's K spectral samples (all of a SpectralSampling's, or hero's 2H blended ones) start as one
path entry whose samples share its geometry: the camera ray, mirror rays and rays through
non-dispersive glass are traced once for all of them. A refraction through a dispersive
dielectric splits the entry into one entry per sample, each refracted by its own n_λ (hero:
into its hero's two samples alone, see ``transport_pixels``; adaptive: into the 1 nm paths that its
bisection traces one at a time, see ``_next_fine_path``). Entries sit on a stack and are
followed depth first; a child whose depth would pass max_depth is not traced, and its weight
times the largest radiance any ray can carry (``radiance_cap``) bounds what it would have added.
A child whose largest weight is under min_weight is traced to the surface it meets (what it sees
there counts) and its own children go to the bound: a long chain of internal reflections sheds
many weak branches, and what they carry straight to the background or an emitter is kept.

Inputs as the other kernels' (documented on the Python side): ``scene`` a
spectral_phong.geometry.TraceScene, ``mesh`` its MeshArrays, ``constants`` the
ShadingConstants, ``sampling`` a spectral_phong.methods.SpectralSampling, ``maps`` the
TextureMaps, ``paths`` a spectral_phong.methods.transport.PathConstants (material rows with the
columns PATH_* below, the recursion limits and the hero policy), ``terms`` the methods.FactorizedTerms of the
sampling (with which a path whose weight is one scalar over its samples shades its nodes: the same sums, precomputed).
"""

import math
from typing import NamedTuple

import numpy as np

from .._jit import PARALLEL_TASKS, borrowed, jit
from .bvh import _STACK, nearest_triangle
from .emitters import EMITTER_SHRINK, sample_emitter
from .geometry import (
    _PLANE,
    _SPHERE,
    _TRIANGLE,
    CAMERA_ASPECT,
    CAMERA_HALF_HEIGHT,
    MISS,
    PLANE_NORMAL,
    PLANE_POINT,
    PLANE_U,
    PLANE_V,
    SHADING_FLAT,
    SPHERE_CENTRE,
    SPHERE_RADIUS,
    SPHERE_REPEAT,
    _plane_t,
    _ray,
    _shadow_lift,
    _sphere_t,
    camera_cone,
    cone_footprint,
    plane_density,
    sphere_uv,
    triangle_density,
    winding_normal,
)
from .phong import (
    ATTENUATION_C1,
    ATTENUATION_C2,
    ATTENUATION_C3,
    ATTENUATION_MODEL,
    DIFFUSE_FRESNEL,
    K_A,
    K_D,
    K_S,
    LOBE_MODEL,
    MODEL_NORMALIZED,
    SHININESS,
    SPECULAR_CONSTANT,
    SPECULAR_EXACT,
    SPECULAR_MODE,
    SPECULAR_SCHLICK,
    TEXTURE,
    _uniform,
    attenuation_factor,
    fresnel_weight,
    hero_point,
)
from .texture import (
    TEXTURE_HEIGHT,
    TEXTURE_OFFSET,
    TEXTURE_RANK,
    TEXTURE_WIDTH,
    bilinear,
    level_column,
    level_corners,
    texel_coefficients,
    texture_level,
)

# Columns of a material's path row: k_r, k_t, and flags for a dispersive dielectric (n varies with λ),
# absorption inside, emission, and any direct Phong term (k_a, k_d or k_s > 0).
PATH_K_R, PATH_K_T, PATH_DISPERSIVE, PATH_ABSORBING, PATH_EMISSIVE, PATH_LOCAL = range(6)
PATH_COLUMNS = 6
# Hero policies at a dispersive dielectric: drop the secondary wavelengths only on the refracted
# ray (the renderer's), or as soon as the material is hit (pbrt-v4's, for comparison).
HERO_DROP_ON_REFRACTION, HERO_DROP_ON_HIT = 0, 1
# A path entry on the stack: its ray (origin, unit direction, how far past its surface it was started: that length
# counts towards absorption and the cone, and its cone's width at that surface and spread), and its entries
# first ≤ k < stop, uniform when its weights are all weights[first].
RAY_OX, RAY_OY, RAY_OZ, RAY_DX, RAY_DY, RAY_DZ, RAY_STARTED, RAY_WIDTH, RAY_SPREAD = range(9)
RAY_COLUMNS = 9
RANGE_FIRST, RANGE_STOP, RANGE_UNIFORM = range(3)
RANGE_COLUMNS = 3
MARKER_DEPTH = -1  # the depth of adaptive's marker entry, which starts the next 1 nm path when it is popped
# A pixel's flags and adaptive's bisection (TransportScratch.pixel): whether its shared entries hold per-sample
# radiance (else scalar_out alone), whether a split used the 1 nm entries; the 1 nm path being traced (-1: none), the
# next sample of the first pass, the last it traced, the intervals waiting, and the traced path's signature, terms
# and whether it can still be interpolated; the split's material, its depth, whether its paths leave the material;
# the key of the pixel's emitter draws (_draw_emitter).
(PIXEL_PER_SAMPLE, PIXEL_SPLIT_USED, FINE_CURRENT, FINE_NEXT, FINE_PREVIOUS, FINE_INTERVALS, FINE_SIGNATURE, FINE_LEAVES,
 FINE_INTERPOLABLE, SPLIT_MATERIAL, SPLIT_DEPTH, SPLIT_LEAVING, PIXEL_DRAWS) = range(13)
PIXEL_COLUMNS = 13
# A pixel's sums (TransportScratch.pixel_sums): the weight truncated on scalar-weight paths, the traced 1 nm path's
# truncated weight and radiance when it started; the split's point, ray direction, shading and geometric normals
# facing the ray, cos θ_v, lift off the surface and k_t, and the cone's width, spread and the surface's curvature there.
(SUM_TRUNCATED_SCALAR, SUM_TRUNCATED_BEFORE, SUM_RADIANCE_BEFORE, SPLIT_PX, SPLIT_PY, SPLIT_PZ, SPLIT_DX, SPLIT_DY, SPLIT_DZ,
 SPLIT_NX, SPLIT_NY, SPLIT_NZ, SPLIT_GX, SPLIT_GY, SPLIT_GZ, SPLIT_COS, SPLIT_LIFT, SPLIT_K_T, SPLIT_WIDTH, SPLIT_SPREAD,
 SPLIT_CURVATURE) = range(21)
SUM_COLUMNS = 21
# What shadow_transmittance found between a point and a light.
SHADOW_BLOCKED, SHADOW_CLEAR, SHADOW_FILTERED = 0, 1, 2
# A 1 nm path's signature hashes the surfaces it met and the shadows it saw (_mix), so that two paths are alike
# when theirs are equal. Paths that end at the split have fixed ones.
SIGNATURE_START = 17  # a traced path before its first event
SIGNATURE_TOTAL_REFLECTION = 1  # not traced: reflected whole at its λ
_SIGNATURE_PRIME = 1000003
_SIGNATURE_KIND = 65537  # mixes a hit's kind with its index
_SIGNATURE_MASK = (1 << 63) - 1  # the hash wraps in 63 bits, alike compiled and under NUMBA_DISABLE_JIT
_MAX_CROSSINGS = 64  # surfaces a filtered shadow ray passes before it counts as blocked
_LEAVES = 24  # terms a 1 nm path of an adaptive split records for interpolation
# What a recorded term's weights multiply: emission[m] (m ≥ 0), the background, the ambient or light p's spectrum.
_BACKGROUND, _AMBIENT, _LIGHT = -1, -2, -3
# An interval of an adaptive split: not yet checked, its midpoint traced for the check, or interpolated.
_UNCHECKED, _CHECKED, _VERIFIED = 0, 1, 2
# The midpoint check: how far (relative) the ends' terms interpolated linearly may miss the midpoint's traced radiance,
# and how far (texels) the midpoint's landing on a texture may lie off the chord of the ends' landings. Both bound the
# bend that the parabola through the three then takes up, so the interpolated paths err by a fraction of them (a
# bilinear lookup by that fraction of a texel step); what they cost and save on the glass scene is charted in
# reports/benchmark.md (its adaptive rows).
_MIDPOINT_TOLERANCE = 2.5e-3
_CHORD_TEXELS = 0.25
_KEY_SCALE = 9007199254740992.0  # 2⁵³: a uniform double as an integer key of further draws
_PIXEL_BLOCK = 16  # pixels dealt to a task at a time: heavy work in round-robin blocks balances the threads


@jit(inline=True)
def dielectric_fresnel(cos_i, eta):
    """(F, cos θ_t) of unpolarised light meeting a lossless interface at cos θ_i ∈ [0, 1] with η = n₁/n₂:
    ½(r_s² + r_p²) [Hecht2017] §4.6; F = 1 (and cos θ_t = 0) beyond the critical angle."""
    sin2_t = eta * eta * max(1.0 - cos_i * cos_i, 0.0)
    if sin2_t >= 1.0:
        return 1.0, 0.0
    cos_t = math.sqrt(1.0 - sin2_t)
    r_s = (eta * cos_i - cos_t) / (eta * cos_i + cos_t)
    r_p = (cos_i - eta * cos_t) / (cos_i + eta * cos_t)
    return 0.5 * (r_s * r_s + r_p * r_p), cos_t


@jit(inline=True)
def refracted(dx, dy, dz, nx, ny, nz, cos_i, eta):
    """Unit refracted direction of unit d at the unit normal n facing it (cos θ_i = −d·n), η = n₁/n₂, by Snell's
    law T = η d + (η cos θ_i − cos θ_t) n [Hecht2017] §4.4; called below the critical angle."""
    _, cos_t = dielectric_fresnel(cos_i, eta)
    ex = eta * dx + (eta * cos_i - cos_t) * nx
    ey = eta * dy + (eta * cos_i - cos_t) * ny
    ez = eta * dz + (eta * cos_i - cos_t) * nz
    length = math.sqrt(ex * ex + ey * ey + ez * ez)
    return ex / length, ey / length, ez / length


@jit(inline=True)
def nearest_hit(ox, oy, oz, dx, dy, dz, t_max, scene, mesh, stack):
    """(t, kind, index, u, v) of the nearest surface of ``scene`` the ray meets before t_max (kind MISS: none)."""
    (camera, width, height, spheres, sphere_material, planes, plane_material, mesh_normals, mesh_material, mesh_shading,
     mesh_uv, light_vectors, light_directional, light_shadows) = scene
    vertices, triangles, order, node_min, node_max, child, leaf, edges = mesh
    t, kind, index, u, v = t_max, MISS, MISS, 0.0, 0.0
    for s in range(spheres.shape[0]):
        candidate = _sphere_t(ox, oy, oz, dx, dy, dz, spheres[s, SPHERE_CENTRE], spheres[s, SPHERE_CENTRE + 1],
                              spheres[s, SPHERE_CENTRE + 2], spheres[s, SPHERE_RADIUS], 0.0)
        if candidate < t:
            t, kind, index = candidate, _SPHERE, s
    for s in range(planes.shape[0]):
        candidate = _plane_t(ox, oy, oz, dx, dy, dz, planes, s, 0.0)
        if candidate < t:
            t, kind, index = candidate, _PLANE, s
    if child.shape[0] > 0:
        candidate, hit, hit_u, hit_v = nearest_triangle(ox, oy, oz, dx, dy, dz, t, edges, order, node_min,
                                                        node_max, child, leaf, stack)
        if hit >= 0:
            t, kind, index, u, v = candidate, _TRIANGLE, hit, hit_u, hit_v
    return t, kind, index, u, v


@jit(inline=True)
def hit_frame(kind, index, u, v, px, py, pz, scene, mesh, uv):
    """Outward unit geometric normal g, unit shading normal, material and texture coordinates (written to
    uv[0, :2], their density per scene unit to uv[0, 2]) of the hit at p (a triangle's g follows its winding, which
    the scene makes outward for dielectrics)."""
    (camera, width, height, spheres, sphere_material, planes, plane_material, mesh_normals, mesh_material, mesh_shading,
     mesh_uv, light_vectors, light_directional, light_shadows) = scene
    vertices, triangles, order, node_min, node_max, child, leaf, edges = mesh
    if kind == _SPHERE:
        r = spheres[index, SPHERE_RADIUS]
        gx = (px - spheres[index, SPHERE_CENTRE]) / r
        gy = (py - spheres[index, SPHERE_CENTRE + 1]) / r
        gz = (pz - spheres[index, SPHERE_CENTRE + 2]) / r
        length = math.sqrt(gx * gx + gy * gy + gz * gz)
        gx, gy, gz = gx / length, gy / length, gz / length
        if spheres[index, SPHERE_REPEAT] > 0.0:
            uv[0, 2] = sphere_uv(spheres, index, gx, gy, gz, uv, 0)
        return gx, gy, gz, gx, gy, gz, sphere_material[index]
    if kind == _PLANE:
        gx, gy, gz = planes[index, PLANE_NORMAL], planes[index, PLANE_NORMAL + 1], planes[index, PLANE_NORMAL + 2]
        qx, qy, qz = px - planes[index, PLANE_POINT], py - planes[index, PLANE_POINT + 1], pz - planes[index, PLANE_POINT + 2]
        uv[0, 0] = qx * planes[index, PLANE_U] + qy * planes[index, PLANE_U + 1] + qz * planes[index, PLANE_U + 2]
        uv[0, 1] = qx * planes[index, PLANE_V] + qy * planes[index, PLANE_V + 1] + qz * planes[index, PLANE_V + 2]
        uv[0, 2] = plane_density(planes, index)
        return gx, gy, gz, gx, gy, gz, plane_material[index]
    a, b, c = triangles[index, 0], triangles[index, 1], triangles[index, 2]
    gx, gy, gz, doubled_area = winding_normal(vertices, a, b, c)
    uv[0, 2] = triangle_density(mesh_uv, a, b, c, doubled_area)
    w = 1.0 - u - v
    uv[0, 0] = w * mesh_uv[a, 0] + u * mesh_uv[b, 0] + v * mesh_uv[c, 0]
    uv[0, 1] = w * mesh_uv[a, 1] + u * mesh_uv[b, 1] + v * mesh_uv[c, 1]
    nx, ny, nz = gx, gy, gz
    if mesh_shading[index] != SHADING_FLAT:
        sx = w * mesh_normals[a, 0] + u * mesh_normals[b, 0] + v * mesh_normals[c, 0]
        sy = w * mesh_normals[a, 1] + u * mesh_normals[b, 1] + v * mesh_normals[c, 1]
        sz = w * mesh_normals[a, 2] + u * mesh_normals[b, 2] + v * mesh_normals[c, 2]
        length = math.sqrt(sx * sx + sy * sy + sz * sz)
        if length > 0.0:
            nx, ny, nz = sx / length, sy / length, sz / length
    return gx, gy, gz, nx, ny, nz, mesh_material[index]


@jit(inline=True)
def _crossing_cosine(kind, index, hx, hy, hz, lx, ly, lz, scene, mesh):
    """(material, cos between l and the outward geometric normal) of the surface the shadow ray crosses at h."""
    (camera, width, height, spheres, sphere_material, planes, plane_material, mesh_normals, mesh_material, mesh_shading,
     mesh_uv, light_vectors, light_directional, light_shadows) = scene
    vertices, triangles, order, node_min, node_max, child, leaf, edges = mesh
    if kind == _SPHERE:
        r = spheres[index, SPHERE_RADIUS]
        return sphere_material[index], ((hx - spheres[index, SPHERE_CENTRE]) * lx + (hy - spheres[index, SPHERE_CENTRE + 1]) * ly
                                        + (hz - spheres[index, SPHERE_CENTRE + 2]) * lz) / r
    if kind == _PLANE:
        return plane_material[index], (planes[index, PLANE_NORMAL] * lx + planes[index, PLANE_NORMAL + 1] * ly
                                       + planes[index, PLANE_NORMAL + 2] * lz)
    gx, gy, gz, _ = winding_normal(vertices, triangles[index, 0], triangles[index, 1], triangles[index, 2])
    return mesh_material[index], gx * lx + gy * ly + gz * lz


@jit(inline=True)
def shadow_transmittance(px, py, pz, lx, ly, lz, reach, first, stop, scene, mesh, paths, scratch):
    """Straight-line transmittance of the shadow ray from p (already lifted off its surface) along unit l to
    distance ``reach``: 0 if an opaque surface blocks it, 1 if nothing does, else 2 with the product of
    k_t (1 − F) at every crossing and e^(−σ_λ d) through every dielectric written to scratch.transmittance[k],
    first ≤ k < stop (entries scratch.sample[k]). A filtered shadow, without refraction: no caustics."""
    (materials, refraction_n, absorption, emission, background, radiance_cap, max_depth, min_weight, hero_policy,
     dispersion_stride, coarse_sample, coarse_cmf, emission_outputs, background_outputs, cap_outputs, texel_palette,
     palette, emitters) = paths
    sample, transmittance = scratch.sample, scratch.transmittance
    status = SHADOW_CLEAR
    travelled, entered = 0.0, 0.0
    ox, oy, oz = px, py, pz
    for _ in range(_MAX_CROSSINGS):
        t, kind, index, _, _ = nearest_hit(ox, oy, oz, lx, ly, lz, reach - travelled, scene, mesh, scratch.bvh)
        if kind == MISS:
            return status
        hx, hy, hz = ox + t * lx, oy + t * ly, oz + t * lz
        m, cosine = _crossing_cosine(kind, index, hx, hy, hz, lx, ly, lz, scene, mesh)
        k_t = materials[m, PATH_K_T]
        if k_t == 0.0:
            return SHADOW_BLOCKED
        if status == SHADOW_CLEAR:
            for k in range(first, stop):
                transmittance[k] = 1.0
            status = SHADOW_FILTERED
        leaving = cosine > 0.0  # l along the outward normal: the ray leaves the dielectric here
        cos_i = min(abs(cosine), 1.0)
        absorbing = leaving and materials[m, PATH_ABSORBING] > 0.0
        inside = travelled + t - entered
        dispersive = materials[m, PATH_DISPERSIVE] > 0.0
        through = 0.0
        if not dispersive:  # one F for every sample
            n = refraction_n[m, sample[first]]
            f, _ = dielectric_fresnel(cos_i, n if leaving else 1.0 / n)
            through = k_t * (1.0 - f)
        for k in range(first, stop):
            if dispersive:
                n = refraction_n[m, sample[k]]
                f, _ = dielectric_fresnel(cos_i, n if leaving else 1.0 / n)
                through = k_t * (1.0 - f)
            transmittance[k] *= through
            if absorbing:
                transmittance[k] *= math.exp(-absorption[m, sample[k]] * inside)
        travelled += t
        if not leaving:
            entered = travelled
        lift = _shadow_lift(hx, hy, hz)
        ox, oy, oz = hx + lift * lx, hy + lift * ly, hz + lift * lz
        travelled += lift
    return SHADOW_BLOCKED


@jit
def follow_refraction(scene, mesh, paths, ray, sample, most_surfaces, out):
    """The transmitted branch alone of the ray (origin, unit direction) at sample ``sample``, through at most
    ``most_surfaces`` surfaces: writes out[i] = (hit point, direction after it) per surface passed and
    returns their count (a surface that is not a dielectric, or total internal reflection, ends it)."""
    scene, mesh, paths = borrowed(scene), borrowed(mesh), borrowed(paths)
    (materials, refraction_n, absorption, emission, background, radiance_cap, max_depth, min_weight, hero_policy,
     dispersion_stride, coarse_sample, coarse_cmf, emission_outputs, background_outputs, cap_outputs, texel_palette,
     palette, emitters) = paths
    stack = np.empty(_STACK, dtype=np.int64)
    uv = np.zeros((1, 3))
    ox, oy, oz, dx, dy, dz = ray[0], ray[1], ray[2], ray[3], ray[4], ray[5]
    for i in range(most_surfaces):
        t, kind, index, u, v = nearest_hit(ox, oy, oz, dx, dy, dz, math.inf, scene, mesh, stack)
        if kind == MISS:
            return i
        px, py, pz = ox + t * dx, oy + t * dy, oz + t * dz
        gx, gy, gz, nx, ny, nz, m = hit_frame(kind, index, u, v, px, py, pz, scene, mesh, uv)
        leaving = gx * dx + gy * dy + gz * dz > 0.0
        if leaving:
            gx, gy, gz, nx, ny, nz = -gx, -gy, -gz, -nx, -ny, -nz
        n = refraction_n[m, sample]
        eta = n if leaving else 1.0 / n
        cos_v = min(max(-(nx * dx + ny * dy + nz * dz), 0.0), 1.0)
        f, _ = dielectric_fresnel(cos_v, eta)
        if materials[m, PATH_K_T] == 0.0 or f == 1.0:
            return i
        dx, dy, dz = refracted(dx, dy, dz, nx, ny, nz, cos_v, eta)
        step = _leave(dx, dy, dz, gx, gy, gz, _shadow_lift(px, py, pz))
        ox, oy, oz = px + step * dx, py + step * dy, pz + step * dz
        out[i, 0], out[i, 1], out[i, 2], out[i, 3], out[i, 4], out[i, 5] = px, py, pz, dx, dy, dz
    return most_surfaces


class FineLeaves(NamedTuple):
    """The terms each 1 nm path of an adaptive split records (_leaf), (n_fine, _LEAVES) each: what a term's weights
    multiply (leaf_source: emission[m] for m ≥ 0, _BACKGROUND, _AMBIENT, _LIGHT − p), its weight and its weight times
    O_dλ (leaf_reflected), the material and texture (-1: none) whose O_dλ that is, and where it landed on the texture
    (u, v and the footprint)."""

    leaf_source: np.ndarray
    leaf_weight: np.ndarray
    leaf_reflected: np.ndarray
    leaf_material: np.ndarray
    leaf_texture: np.ndarray
    leaf_uv: np.ndarray


class TransportScratch(NamedTuple):
    """A worker's scratch arrays (each pixel resets what it reads). The path stack, depth first: entry_ray (capacity,
    RAY_COLUMNS), entry_depth (capacity,) (MARKER_DEPTH: adaptive's marker), entry_range (capacity, RANGE_COLUMNS),
    entry_weights (capacity, K); per entry k of a pixel: weights, reflected, transmitted, radiance, truncated,
    sample (its spectral sample), share (its pdf-weighted share: hero), transmittance (a filtered shadow's),
    reflectance (O_dλ); scalar_out (C,) the output functionals of the scalar-weight paths; pixel (PIXEL_COLUMNS,)
    int64 and pixel_sums (SUM_COLUMNS,) a pixel's flags, adaptive's bisection and its split; pixel_xyz (6,) its XYZ
    and their bounds; bvh (_STACK,) the BVH walk's stack; uv (1, 3) a hit's texture coordinates and footprint; texel
    (1, rank) a texel's coefficients; and
    adaptive's 1 nm paths (n_fine,): their signature, whether they must be traced (exact), truncated weight,
    radiance and starting weight (parent), the intervals (n_fine + 16, 3) of the bisection and prediction (1,);
    their terms are a FineLeaves beside it."""

    bvh: np.ndarray
    entry_ray: np.ndarray
    entry_depth: np.ndarray
    entry_range: np.ndarray
    entry_weights: np.ndarray
    weights: np.ndarray
    reflected: np.ndarray
    transmitted: np.ndarray
    radiance: np.ndarray
    truncated: np.ndarray
    sample: np.ndarray
    share: np.ndarray
    transmittance: np.ndarray
    reflectance: np.ndarray
    scalar_out: np.ndarray
    pixel: np.ndarray
    pixel_sums: np.ndarray
    pixel_xyz: np.ndarray
    uv: np.ndarray
    texel: np.ndarray
    fine_signature: np.ndarray
    fine_exact: np.ndarray
    fine_leaves: np.ndarray
    fine_truncated: np.ndarray
    fine_value: np.ndarray
    fine_parent: np.ndarray
    intervals: np.ndarray
    prediction: np.ndarray


class TransportSetup(NamedTuple):
    """What a call of transport_pixels or transport_nodes derives once from its inputs: the strategy (hero's samples
    per pixel, adaptive, scalar_nodes: scalar-weight paths summed through the FactorizedTerms, emit_nodes: the
    path nodes written out for factorized), the entries per pixel (n_entries; the first ``shared`` start the
    camera path; adaptive's n_coarse coarse nodes then its n_fine 1 nm paths), and the rows' pixels and steps."""

    hero_samples: int
    seed: int
    pixel_offset: int
    row_start: int
    n_samples: int
    n_lights: int
    hero: bool
    adaptive: bool
    emit_nodes: bool
    scalar_nodes: bool
    n_coarse: int
    n_fine: int
    n_entries: int
    shared: int
    n_outputs: int
    hero_scale: float
    keep_spectral: bool
    n_pixels: int
    half_height: float
    aspect: float
    x_step: float
    y_step: float
    cone_width: float
    cone_spread: float
    blocks: int


class TransportImages(NamedTuple):
    """What transport_pixels writes for its N pixels: xyz (N, 3), spectral (N, B) bands (B = 0: none kept) and
    bound (N,) the truncation bound."""

    xyz: np.ndarray
    spectral: np.ndarray
    bound: np.ndarray


class Hit(NamedTuple):
    """Where a path entry's ray meets a surface: the point p, the unit geometric and shading normals g and n facing
    the ray, the ray's unit direction d, the material m, whether the ray leaves m's inside, the entry's depth and its
    entries [first, stop), fine: it is one of an adaptive split's 1 nm paths; and its ray cone's width there and
    spread, and the surface's curvature κ seen from the ray."""

    px: float
    py: float
    pz: float
    gx: float
    gy: float
    gz: float
    nx: float
    ny: float
    nz: float
    dx: float
    dy: float
    dz: float
    material: int
    leaving: bool
    depth: int
    first: int
    stop: int
    fine: bool
    width: float
    spread: float
    curvature: float


@jit(inline=True)
def _to_light(light_vectors, light_directional, p, px, py, pz):
    """Unit vector from p towards light p and its distance (inf for a directional light)."""
    qx, qy, qz = light_vectors[p, 0], light_vectors[p, 1], light_vectors[p, 2]
    if light_directional[p]:
        return qx, qy, qz, math.inf
    lx, ly, lz = qx - px, qy - py, qz - pz
    distance = math.sqrt(lx * lx + ly * ly + lz * lz)
    inverse = 1.0 / distance if distance > 0.0 else 0.0
    return lx * inverse, ly * inverse, lz * inverse, distance


@jit(inline=True)
def _leave(dx, dy, dz, gx, gy, gz, lift):
    """How far along the secondary ray d to start it so that it clears its surface (unit normal g) by ``lift``:
    along d, not along g, so that it stays on the line a mirror or an interface puts it on."""
    return lift / max(abs(dx * gx + dy * gy + dz * gz), 0.01)


@jit(inline=True)
def _mix(signature, event):
    """The signature of a 1 nm path after one more event (wrapping in 64 bits, as the kernel's integers do)."""
    return (signature * _SIGNATURE_PRIME + event) & _SIGNATURE_MASK


@jit(internal=True)
def _leaf(pixel, leaves, source, weight, reflected, material, texture, u, v, footprint):
    """Records on the 1 nm path being traced (pixel[FINE_CURRENT]) a term (``weight`` + ``reflected`` × O_dλ) × (the
    spectrum of ``source``), O_dλ the diffuse colour of ``material`` (-1: none) or of ``texture`` at (u, v) over
    ``footprint`` where it is textured; a path with more than _LEAVES terms, or landing on a texture where its coordinates are not finite,
    can no longer be interpolated. A term of the same source, material and landing as the last one (an emitter's
    draws at one hit) adds to it. Out of line: only adaptive's 1 nm paths record terms."""
    n_leaves = pixel[FINE_LEAVES]
    path = pixel[FINE_CURRENT]
    last = n_leaves - 1
    if (n_leaves > 0 and leaves.leaf_source[path, last] == source and leaves.leaf_material[path, last] == material
            and leaves.leaf_texture[path, last] == texture and leaves.leaf_uv[path, last, 0] == u
            and leaves.leaf_uv[path, last, 1] == v and leaves.leaf_uv[path, last, 2] == footprint):
        leaves.leaf_weight[path, last] += weight
        leaves.leaf_reflected[path, last] += reflected
        return
    if n_leaves == _LEAVES or (texture >= 0 and not (math.isfinite(u) and math.isfinite(v))):
        pixel[FINE_INTERPOLABLE] = 0
        return
    leaves.leaf_source[path, n_leaves], leaves.leaf_weight[path, n_leaves] = source, weight
    leaves.leaf_reflected[path, n_leaves] = reflected
    leaves.leaf_material[path, n_leaves], leaves.leaf_texture[path, n_leaves] = material, texture
    leaves.leaf_uv[path, n_leaves, 0], leaves.leaf_uv[path, n_leaves, 1], leaves.leaf_uv[path, n_leaves, 2] = u, v, footprint
    pixel[FINE_LEAVES] = n_leaves + 1


@jit
def _on_chord(leaves, n_leaves, low, middle, high, layout):
    """Whether every texture landing of the path at sample ``middle`` lies within _CHORD_TEXELS of the line between
    the landings of the paths at ``low`` and ``high`` (alike) at its place along it."""
    leaf_source, leaf_weight, leaf_reflected, leaf_material, leaf_texture, leaf_uv = leaves
    t = (middle - low) / (high - low)
    for e in range(n_leaves):
        texture = leaf_texture[low, e]
        if texture >= 0:
            du = leaf_uv[middle, e, 0] - (leaf_uv[low, e, 0] + t * (leaf_uv[high, e, 0] - leaf_uv[low, e, 0]))
            dv = leaf_uv[middle, e, 1] - (leaf_uv[low, e, 1] + t * (leaf_uv[high, e, 1] - leaf_uv[low, e, 1]))
            if max(abs(du) * layout[texture, TEXTURE_WIDTH], abs(dv) * layout[texture, TEXTURE_HEIGHT]) > _CHORD_TEXELS:
                return False
    return True


@jit(inline=True)
def _lagrange(low, middle, high, j):
    """Weights at j of the values at low, middle and high: the parabola through the three, or with middle < 0 the
    line through low and high (its middle weight 0)."""
    if middle < 0:
        t = (j - low) / (high - low)
        return 1.0 - t, 0.0, t
    return ((j - middle) * (j - high) / ((low - middle) * (low - high)), (j - low) * (j - high) / ((middle - low) * (middle - high)),
            (j - low) * (j - middle) / ((high - low) * (high - middle)))


@jit(inline=True)
def _interpolated(leaves, n_leaves, low, middle, high, j_first, j_stop, emission, background, ambient_spd, light_spd, diffuse,
                  layout, texels, texture_basis, texel, texel_palette, palette, out, offset):
    """Adds to out[offset + j], j_first ≤ j < j_stop but j ≠ middle, the radiance at 1 nm sample j of the terms recorded
    on the paths at samples low, middle and high (alike; middle < 0: none): their weights and texture coordinates
    interpolated (_lagrange), each term times its spectrum and its O_dλ at j, the texture looked up where the
    interpolated path lands over its interpolated footprint, from its palette where it has one (texel_palette ≥ 0) and
    the lookup reads level 0 alone. The loop over j is inside and its
    helpers take no arrays: an inlined call's array arguments cost a reference count each."""
    leaf_source, leaf_weight, leaf_reflected, leaf_material, leaf_texture, leaf_uv = leaves
    mid = max(middle, low)
    for j in range(j_first, j_stop):
        if j == middle:
            continue
        a, b, c = _lagrange(low, middle, high, j)
        value = 0.0
        looked_up, looked_u, looked_v, looked_o_d = -1, 0.0, 0.0, 0.0  # a hit's ambient and light terms land alike
        looked_footprint = 0.0
        for e in range(n_leaves):
            weight = a * leaf_weight[low, e] + b * leaf_weight[mid, e] + c * leaf_weight[high, e]
            material = leaf_material[low, e]
            if material >= 0:
                o_d = diffuse[material, j]
                texture = leaf_texture[low, e]
                if texture >= 0:
                    u = a * leaf_uv[low, e, 0] + b * leaf_uv[mid, e, 0] + c * leaf_uv[high, e, 0]
                    v = a * leaf_uv[low, e, 1] + b * leaf_uv[mid, e, 1] + c * leaf_uv[high, e, 1]
                    footprint = max(a * leaf_uv[low, e, 2] + b * leaf_uv[mid, e, 2] + c * leaf_uv[high, e, 2], 0.0)
                    if texture != looked_up or u != looked_u or v != looked_v or footprint != looked_footprint:
                        if _reads_palette(layout, texel_palette, texture, footprint):
                            p00, p01, p10, p11, tx, ty, q00, q01, q10, q11, sx, sy, blend = _palette_corners(
                                layout, texel_palette, texture, footprint, u, v)
                            looked_o_d = _trilinear(palette[p00, j], palette[p01, j], palette[p10, j], palette[p11, j], tx,
                                                    ty, palette[q00, j], palette[q01, j], palette[q10, j], palette[q11, j],
                                                    sx, sy, blend)
                        else:
                            texel_coefficients(layout, texels, texture, u, v, footprint, texel, 0)
                            looked_o_d = 0.0
                            for r in range(int(layout[texture, TEXTURE_RANK])):
                                looked_o_d += texel[0, r] * texture_basis[texture, r, j]
                        looked_up, looked_u, looked_v, looked_footprint = texture, u, v, footprint
                    o_d = looked_o_d
                weight += (a * leaf_reflected[low, e] + b * leaf_reflected[mid, e] + c * leaf_reflected[high, e]) * o_d
            source = leaf_source[low, e]
            if source >= 0:
                value += weight * emission[source, j]
            elif source == _BACKGROUND:
                value += weight * background[j]
            elif source == _AMBIENT:
                value += weight * ambient_spd[j]
            else:
                value += weight * light_spd[_LIGHT - source, j]
        out[offset + j] += value


@jit(internal=True)
def _interpolate_interval(leaves, n_leaves, low, middle, high, radiance, truncated, offset, fine_truncated, emission,
                          background, ambient_spd, light_spd, diffuse, layout, texels, texture_basis, texel, texel_palette,
                          palette):
    """Adds to radiance[offset + j] and truncated[offset + j], low < j < high, j ≠ middle, the parabola through the
    paths at low, middle and high (alike): _interpolated, and the truncated weights alike. Not inlined: the kernel's
    size sets its compile time."""
    _interpolated(leaves, n_leaves, low, middle, high, low + 1, high, emission, background, ambient_spd, light_spd, diffuse,
                  layout, texels, texture_basis, texel, texel_palette, palette, radiance, offset)
    for j in range(low + 1, high):
        if j != middle:
            a, b, c = _lagrange(low, middle, high, j)
            truncated[offset + j] += a * fine_truncated[low] + b * fine_truncated[middle] + c * fine_truncated[high]


@jit(internal=True)
def _linear_prediction(leaves, n_leaves, low, high, j, emission, background, ambient_spd, light_spd, diffuse, layout, texels,
                       texture_basis, texel, texel_palette, palette, prediction):
    """_interpolated at j on the line through the paths at low and high alone (in ``prediction``, (1,) scratch): the
    midpoint check's prediction."""
    prediction[0] = 0.0
    _interpolated(leaves, n_leaves, low, -1, high, j, j + 1, emission, background, ambient_spd, light_spd, diffuse, layout,
                  texels, texture_basis, texel, texel_palette, palette, prediction, -j)
    return prediction[0]


@jit(internal=True)
def _single_weight(weights, first, stop):
    """Whether weights[first:stop] are one number: a path whose weight is a scalar over its samples."""
    for k in range(first + 1, stop):
        if weights[k] != weights[first]:
            return False
    return True


@jit(inline=True)
def _has_palette(layout, texel_palette, texture):
    """Whether ``texture`` has a palette (PathConstants.texel_palette)."""
    return texel_palette.shape[0] > 0 and texel_palette[int(layout[texture, TEXTURE_OFFSET])] >= 0


@jit(inline=True)
def _reads_palette(layout, texel_palette, texture, footprint):
    """Whether a lookup of ``texture`` over ``footprint`` reads its palette: the palette holds the mip level it
    reads first (and so the coarser one it blends with: a palette holds a texture's coarsest levels)."""
    level, blend = texture_level(layout, texture, footprint)
    return texel_palette.shape[0] > 0 and texel_palette[int(layout[texture, level_column(level)])] >= 0


@jit(inline=True)
def _palette_corners(layout, texel_palette, texture, footprint, u, v):
    """The palette rows p00 … p11 and q00 … q11 of the texels that a lookup of ``texture`` at (u, v) over
    ``footprint`` blends on its two mip levels, their bilinear weights (tx, ty) and (sx, sy), and the trilinear
    blend towards the second (0: the first alone, whose rows the second repeats)."""
    level, blend = texture_level(layout, texture, footprint)
    i00, i01, i10, i11, tx, ty = level_corners(layout, texture, level, u, v, footprint)
    j00, j01, j10, j11, sx, sy = i00, i01, i10, i11, tx, ty
    if blend > 0.0:
        j00, j01, j10, j11, sx, sy = level_corners(layout, texture, level + 1, u, v, footprint)
    return (texel_palette[i00], texel_palette[i01], texel_palette[i10], texel_palette[i11], tx, ty, texel_palette[j00],
            texel_palette[j01], texel_palette[j10], texel_palette[j11], sx, sy, blend)


@jit(inline=True)
def _trilinear(p00, p01, p10, p11, tx, ty, q00, q01, q10, q11, sx, sy, blend):
    """The bilinear blend of p00 … p11, blended by ``blend`` with that of q00 … q11 (one level's alone at 0)."""
    value = bilinear(p00, p01, p10, p11, tx, ty)
    if blend > 0.0:
        value = (1.0 - blend) * value + blend * bilinear(q00, q01, q10, q11, sx, sy)
    return value


@jit(internal=True)
def _sample_reflectance(m, texture, rank, texel, texture_basis, diffuse, sample, first, stop, reflectance, layout,
                        texel_palette, palette, u, v, footprint):
    """O_dλ of material m at entries first ≤ k < stop (samples sample[k]) into reflectance: where ``texture`` ≥ 0 its
    palette's reflectances blended at (u, v) over ``footprint`` (_reads_palette), or its basis spectra weighted by the
    coefficients texel[0] (texel_coefficients there); else its diffuse spectrum."""
    if texture >= 0 and _reads_palette(layout, texel_palette, texture, footprint):
        p00, p01, p10, p11, tx, ty, q00, q01, q10, q11, sx, sy, blend = _palette_corners(layout, texel_palette, texture,
                                                                                         footprint, u, v)
        for k in range(first, stop):
            s = sample[k]
            reflectance[k] = _trilinear(palette[p00, s], palette[p01, s], palette[p10, s], palette[p11, s], tx, ty,
                                        palette[q00, s], palette[q01, s], palette[q10, s], palette[q11, s], sx, sy, blend)
    elif texture >= 0:
        for k in range(first, stop):
            reflectance[k] = 0.0
        for j in range(rank):  # basis function by basis function: each one's samples lie together
            for k in range(first, stop):
                reflectance[k] += texel[0, j] * texture_basis[texture, j, sample[k]]
    else:
        for k in range(first, stop):
            reflectance[k] = diffuse[m, sample[k]]


@jit(internal=True)
def _scalar_ambient(terms, m, texture, rank, texel, weight, out):
    """Adds ``weight`` × the C output functionals of I_a O_d of material m (of its texture at the coefficients
    texel[0] where ``texture`` ≥ 0) to out (C,): the sum over the samples that the sampled loop would make."""
    (ambient, diffuse, diffuse_schlick, specular, specular_schlick, diffuse_fresnel_table, specular_fresnel_table,
     band_centres, table_error, texture_ambient, texture_diffuse, texture_diffuse_schlick,
     texture_diffuse_fresnel_table) = terms
    for c in range(out.shape[0]):
        value = ambient[m, c]
        for j in range(rank):
            value += texel[0, j] * texture_ambient[texture, j, c]
        out[c] += weight * value


@jit(internal=True)
def _scalar_light(terms, m, p, texture, rank, texel, body_weight, lobe_weight, n_dot_l, schlick, body_fresnel, out):
    """Adds body_weight × I_p O_d B + lobe_weight × I_p W of light p at a node of material m to out (C,) through the
    output functionals, as shade_factorized sums them: W = 1, or Schlick's F0 + (1 − F0) q⁵ with q = 1 − N·L, and
    B = 1 − W where ``body_fresnel`` (else 1); both linear in F0, so exact. Exact Fresnel is the caller's to sample."""
    (ambient, diffuse, diffuse_schlick, specular, specular_schlick, diffuse_fresnel_table, specular_fresnel_table,
     band_centres, table_error, texture_ambient, texture_diffuse, texture_diffuse_schlick,
     texture_diffuse_fresnel_table) = terms
    q5 = 0.0
    if schlick:
        q = 1.0 - min(max(n_dot_l, 0.0), 1.0)
        q5 = q * q * q * q * q
    weighted = schlick and body_fresnel
    body_scale = 1.0 - q5 if weighted else 1.0
    for c in range(out.shape[0]):
        body = diffuse_schlick[m, p, c] if weighted else diffuse[m, p, c]
        for j in range(rank):
            body += texel[0, j] * (texture_diffuse_schlick[texture, j, p, c] if weighted else texture_diffuse[texture, j, p, c])
        out[c] += body_weight * body_scale * body + lobe_weight * (specular[m, p, c] + q5 * specular_schlick[m, p, c])


@jit(inline=True)
def _push(scratch, top, ox, oy, oz, dx, dy, dz, step, width, spread, depth, first, stop, weights, scale, uniform):
    """Puts an entry on the stack with weights[first:stop] × scale, its ray started ``step`` past its surface
    (that length counts towards absorption and the cone, of ``width`` at the surface and ``spread``); ``uniform``:
    the weights are all weights[first], which alone is kept. Returns the new top."""
    ray = scratch.entry_ray
    ray[top, RAY_OX], ray[top, RAY_OY], ray[top, RAY_OZ] = ox, oy, oz
    ray[top, RAY_DX], ray[top, RAY_DY], ray[top, RAY_DZ], ray[top, RAY_STARTED] = dx, dy, dz, step
    ray[top, RAY_WIDTH], ray[top, RAY_SPREAD] = width, spread
    scratch.entry_depth[top] = depth
    scratch.entry_range[top, RANGE_FIRST], scratch.entry_range[top, RANGE_STOP] = first, stop
    scratch.entry_range[top, RANGE_UNIFORM] = int(uniform)
    for k in range(first, first + 1 if uniform else stop):
        scratch.entry_weights[top, k] = weights[k] * scale
    return top + 1


@jit(inline=True)
def _fill(weights, first, stop):
    """weights[first:stop] all set to weights[first]: what a uniform entry stands for (_push)."""
    for k in range(first + 1, stop):
        weights[k] = weights[first]


@jit(inline=True)
def _per_sample(scratch, setup):
    """From here on the pixel's shared entries hold per-sample radiance and truncated weights: zeroed the first time
    (before, a pixel whose paths had scalar weights added to scalar_out alone)."""
    if scratch.pixel[PIXEL_PER_SAMPLE] == 0:
        for k in range(setup.shared):
            scratch.radiance[k], scratch.truncated[k] = 0.0, 0.0
        scratch.pixel[PIXEL_PER_SAMPLE] = 1


@jit(inline=True)
def _start_pixel(sampling, scratch, setup, cdf, pixel):
    """Resets the pixel's entries, sums and flags; hero draws its samples (as shade_hero does: each blends two
    neighbouring samples, with its share of the estimate)."""
    if setup.hero:
        hero_u = _uniform(setup.seed, setup.pixel_offset + pixel)
        for j in range(setup.hero_samples):
            lower, t, pdf = hero_point(cdf, hero_u, j, setup.hero_scale, setup.n_samples)
            scratch.sample[2 * j], scratch.share[2 * j] = lower, (1.0 - t) / pdf * setup.hero_scale
            scratch.sample[2 * j + 1], scratch.share[2 * j + 1] = lower + 1, t / pdf * setup.hero_scale
    for k in range(1 if setup.scalar_nodes else setup.shared):
        scratch.weights[k] = 1.0
    if not setup.scalar_nodes:
        for k in range(setup.shared):
            scratch.radiance[k], scratch.truncated[k] = 0.0, 0.0
    for c in range(setup.n_outputs):
        scratch.scalar_out[c] = 0.0
    scratch.pixel[:] = 0
    scratch.pixel[PIXEL_DRAWS] = np.int64(_uniform(setup.seed, setup.pixel_offset + pixel) * _KEY_SCALE)
    scratch.pixel_sums[:] = 0.0
    scratch.pixel[PIXEL_PER_SAMPLE] = 0 if setup.scalar_nodes else 1
    scratch.pixel[FINE_CURRENT], scratch.pixel[FINE_PREVIOUS], scratch.pixel[FINE_INTERPOLABLE] = -1, -1, 1


@jit(inline=True)
def _add_emitted(spectrum, outputs, source, scratch, leaves, first, stop, scalar, fine):
    """Adds the entry's weights × an emitted ``spectrum`` (S,) (through its output functionals ``outputs`` (C,) where
    its weight is one scalar) and records it on a 1 nm path as the term of ``source``."""
    weights = scratch.weights
    if scalar:
        for c in range(outputs.shape[0]):
            scratch.scalar_out[c] += weights[first] * outputs[c]
    else:
        for k in range(first, stop):
            scratch.radiance[k] += weights[k] * spectrum[scratch.sample[k]]
    if fine:
        _leaf(scratch.pixel, leaves, source, weights[first], 0.0, -1, -1, 0.0, 0.0, 0.0)


@jit(inline=True)
def _emit_node(scene, mesh, constants, paths, nodes, scratch, setup, hit, pixel_index, count):
    """Writes the hit as path node ``count`` (up to the capacity of ``nodes``, a PathNodes) for the factorized
    kernel to shade, with its straight-line visibility of each light and of each emitter draw (that times the draw's
    weight, its f_att being 1); returns count + 1."""
    (camera, width, height, spheres, sphere_material, planes, plane_material, mesh_normals, mesh_material, mesh_shading,
     mesh_uv, light_vectors, light_directional, light_shadows) = scene
    emitters = paths[-1]
    pixel, weight, material_id, normal, to_viewer, to_light, light_distance, visibility, uv, footprint = nodes
    if count >= pixel.shape[0]:
        return count + 1
    px, py, pz, gx, gy, gz, nx, ny, nz = hit.px, hit.py, hit.pz, hit.gx, hit.gy, hit.gz, hit.nx, hit.ny, hit.nz
    pixel[count], weight[count], material_id[count] = pixel_index, scratch.weights[hit.first], hit.material
    normal[count, 0], normal[count, 1], normal[count, 2] = nx, ny, nz
    to_viewer[count, 0], to_viewer[count, 1], to_viewer[count, 2] = -hit.dx, -hit.dy, -hit.dz
    uv[count, 0], uv[count, 1], footprint[count] = scratch.uv[0, 0], scratch.uv[0, 1], scratch.uv[0, 2]
    lift = _shadow_lift(px, py, pz)
    sx, sy, sz = px + lift * gx, py + lift * gy, pz + lift * gz
    for p in range(light_vectors.shape[0] + _emitter_draws(emitters)):
        lx, ly, lz, distance, n_dot_l, scale, source, shadowed = _light_from(scene, mesh, constants, emitters, scratch, setup,
                                                                             hit, p, sx, sy, sz)
        to_light[count, p, 0], to_light[count, p, 1], to_light[count, p, 2] = lx, ly, lz
        light_distance[count, p] = distance
        visible = 0.0
        if scale > 0.0:
            visible = 1.0
            if shadowed:
                status = shadow_transmittance(sx, sy, sz, lx, ly, lz, distance, hit.first, hit.first + 1, scene, mesh, paths,
                                              scratch)
                visible = 0.0 if status == SHADOW_BLOCKED else (scratch.transmittance[hit.first] if status == SHADOW_FILTERED
                                                                 else 1.0)
            if p >= light_vectors.shape[0]:  # an emitter draw: its weight where a light's f_att goes (f_att 1 there)
                visible *= scale
        visibility[count, p] = visible
    return count + 1


@jit(inline=True)
def _hit_texture(constants, maps, paths, scratch, hit, scalar, sphere_repeat):
    """(texture, rank) of the hit's material (-1, 0: untextured), with the texel coefficients at the hit read into
    scratch.texel where the shading reads them; a 1 nm path mixes into its signature the quarter turn of a sphere's
    u where it lands (u wraps at the seam: paths are interpolated within a quarter turn)."""
    coefficients, attenuation = constants
    layout, texels = maps
    (materials, refraction_n, absorption, emission, background, radiance_cap, max_depth, min_weight, hero_policy,
     dispersion_stride, coarse_sample, coarse_cmf, emission_outputs, background_outputs, cap_outputs, texel_palette,
     palette, emitters) = paths
    texture, rank = int(coefficients[hit.material, TEXTURE]), 0
    if texture >= 0:
        uv = scratch.uv
        if hit.fine and sphere_repeat > 0.0:
            scratch.pixel[FINE_SIGNATURE] = _mix(scratch.pixel[FINE_SIGNATURE], int(4.0 * uv[0, 0] / sphere_repeat))
        rank = int(layout[texture, TEXTURE_RANK])
        if scalar or not _reads_palette(layout, texel_palette, texture, uv[0, 2]):  # the coefficients are read
            texel_coefficients(layout, texels, texture, uv[0, 0], uv[0, 1], uv[0, 2], scratch.texel, 0)
    return texture, rank


@jit(inline=True)
def _light_weights(constants, hit, scale, n_dot_l, lx, ly, lz):
    """(body, lobe) weights at the hit of a light from l, ``scale`` its f_att (an emitter draw's weight): scale k_d (N·L)
    and scale k_s (R·V)^n (the normalised model's lobe × (N·L)(n + 2)/2), the spectra and W(θ, λ) left out."""
    coefficients, attenuation = constants
    m = hit.material
    k_d, k_s, shininess = coefficients[m, K_D], coefficients[m, K_S], coefficients[m, SHININESS]
    lobe = 0.0
    if k_s > 0.0:  # without a lobe, no pow to pay for
        nx, ny, nz = hit.nx, hit.ny, hit.nz
        rx, ry, rz = 2.0 * n_dot_l * nx - lx, 2.0 * n_dot_l * ny - ly, 2.0 * n_dot_l * nz - lz
        lobe = max(-(rx * hit.dx + ry * hit.dy + rz * hit.dz), 0.0) ** shininess
        if coefficients[m, LOBE_MODEL] == MODEL_NORMALIZED:
            lobe *= n_dot_l * (shininess + 2.0) * 0.5
    return scale * k_d * n_dot_l, scale * k_s * lobe


@jit(inline=True)
def _add_light_samples(sampling, scratch, hit, p, mode, body_fresnel, n_dot_l, body_weight, lobe_weight, status):
    """Adds light p's term at every entry of the hit, W(θ, λ) sampled (eq. of docs/equation.md: I_p [k_d O_d (N·L)
    B + W (R·V)^n], B = 1 − F where the body is Fresnel-weighted), through the filtered shadow's transmittance;
    returns the last sample's (F, B), which a 1 nm path records."""
    (wavelengths, cmf_weights, diffuse, f0, ior_n, ior_k, light_spd, ambient_spd, band_centres, bands, band_scale,
     texture_basis) = sampling
    m = hit.material
    f, body = 1.0, 1.0
    for k in range(hit.first, hit.stop):
        wl = scratch.sample[k]
        f = fresnel_weight(mode, n_dot_l, f0[m, wl], ior_n[m, wl], ior_k[m, wl])
        body = 1.0 - f if body_fresnel else 1.0
        term = light_spd[p, wl] * (body_weight * scratch.reflectance[k] * body + lobe_weight * f)
        if status == SHADOW_FILTERED:
            term *= scratch.transmittance[k]
        scratch.radiance[k] += scratch.weights[k] * term
    return f, body


@jit(inline=True)
def _add_light(constants, sampling, maps, paths, terms, scratch, leaves, setup, hit, p, source, n_dot_l, lx, ly, lz, scale,
               status, scalar, texture, rank, sampled_reflectance, uniform):
    """Adds light p's term at the hit from unit l, ``scale`` its f_att (an emitter draw's weight), through a shadow of
    ``status``: through the FactorizedTerms where the entry's weight is one scalar, the shadow clear and W not exact
    Fresnel, else sample by sample; on a 1 nm path recorded as a term of light ``source``'s spectrum (the same as p's).
    Returns whether the reflectances are sampled and whether the weights are still one number (uniform)."""
    coefficients, attenuation = constants
    (wavelengths, cmf_weights, diffuse, f0, ior_n, ior_k, light_spd, ambient_spd, band_centres, bands, band_scale,
     texture_basis) = sampling
    layout, texels = maps
    (materials, refraction_n, absorption, emission, background, radiance_cap, max_depth, min_weight, hero_policy,
     dispersion_stride, coarse_sample, coarse_cmf, emission_outputs, background_outputs, cap_outputs, texel_palette,
     palette, emitters) = paths
    m, first, stop, fine, uv, weights = hit.material, hit.first, hit.stop, hit.fine, scratch.uv, scratch.weights
    mode = int(coefficients[m, SPECULAR_MODE])
    body_fresnel = coefficients[m, DIFFUSE_FRESNEL] > 0.0
    if fine:
        scratch.pixel[FINE_SIGNATURE] = _mix(scratch.pixel[FINE_SIGNATURE], status)
    body_weight, lobe_weight = _light_weights(constants, hit, scale, n_dot_l, lx, ly, lz)
    if scalar and status == SHADOW_CLEAR and mode != SPECULAR_EXACT:
        _scalar_light(terms, m, p, texture, rank, scratch.texel, weights[first] * body_weight, weights[first] * lobe_weight,
                      n_dot_l, mode == SPECULAR_SCHLICK, body_fresnel, scratch.scalar_out)
        return sampled_reflectance, uniform
    if not sampled_reflectance:  # a scalar path's filtered shadow or exact Fresnel: sampled
        _sample_reflectance(m, texture, rank, scratch.texel, texture_basis, diffuse, scratch.sample, first, stop,
                            scratch.reflectance, layout, texel_palette, palette, uv[0, 0], uv[0, 1], uv[0, 2])
        sampled_reflectance = True
        _per_sample(scratch, setup)
    if uniform:
        _fill(weights, first, stop)
        uniform = False
    f, body = _add_light_samples(sampling, scratch, hit, p, mode, body_fresnel, n_dot_l, body_weight, lobe_weight, status)
    if fine:  # one sample, whose f and body the loop left: what multiplies light p's spectrum
        through = weights[first] * (scratch.transmittance[first] if status == SHADOW_FILTERED else 1.0)
        _leaf(scratch.pixel, leaves, _LIGHT - source, through * lobe_weight * f, through * body_weight * body, m, texture,
              uv[0, 0], uv[0, 1], uv[0, 2])
    return sampled_reflectance, uniform


@jit(internal=True)
def _draw_emitter(scene, mesh, emitters, key, depth, e, j, ox, oy, oz, nx, ny, nz, gx, gy, gz):
    """Draw j of emitter e's render.light_samples at a hit of path depth ``depth`` seen from o (the lifted point; n, g
    its shading and geometric normals), stratified in its first coordinate, from the pixel's ``key``, the depth and
    (e, j) alone: every wavelength's path through the hit draws the same point. Returns unit l towards it, its
    distance, N·L and the draw's weight 1/(π p L), p its density per solid angle (a weight of 0 where the draw cannot
    light the hit). Out of line, as _leaf is: the kernel's size sets its compile time."""
    (emitter_sphere, emitter_first, emitter_stop, emitter_triangles, emitter_cdf, emitter_area, sphere_emitter,
     triangle_emitter, emitter_material, light_samples) = emitters
    index = 2 * ((depth * emitter_sphere.shape[0] + e) * light_samples + j)
    u1 = (j + _uniform(key, index)) / light_samples
    lx, ly, lz, distance, pdf = sample_emitter(scene, mesh, emitters, e, ox, oy, oz, u1, _uniform(key, index + 1))
    n_dot_l = nx * lx + ny * ly + nz * lz
    if not (pdf > 0.0 and pdf < math.inf) or n_dot_l <= 0.0 or gx * lx + gy * ly + gz * lz <= 0.0:
        return lx, ly, lz, distance, n_dot_l, 0.0
    return lx, ly, lz, distance, n_dot_l, 1.0 / (math.pi * pdf * light_samples)


@jit(inline=True)
def _emitter_draws(emitters):
    """The emitter draws a shading point takes: render.light_samples per emitter."""
    (emitter_sphere, emitter_first, emitter_stop, emitter_triangles, emitter_cdf, emitter_area, sphere_emitter,
     triangle_emitter, emitter_material, light_samples) = emitters
    return emitter_sphere.shape[0] * light_samples


@jit(inline=True)
def _light_from(scene, mesh, constants, emitters, scratch, setup, hit, p, ox, oy, oz):
    """Light p at the hit, seen from o (the lifted point): a point or directional light for p < n_lights, else emitter
    draw p − n_lights (methods.emitters). Returns unit l, the shadow ray's reach, N·L, the light's f_att (the draw's
    weight; 0 where it cannot light the hit), the light whose spectrum a 1 nm path records, and whether it casts
    shadows."""
    (camera, width, height, spheres, sphere_material, planes, plane_material, mesh_normals, mesh_material, mesh_shading,
     mesh_uv, light_vectors, light_directional, light_shadows) = scene
    coefficients, attenuation = constants
    light_samples = emitters[-1]
    if p < setup.n_lights:
        lx, ly, lz, distance = _to_light(light_vectors, light_directional, p, hit.px, hit.py, hit.pz)
        n_dot_l = hit.nx * lx + hit.ny * ly + hit.nz * lz
        scale = 0.0
        if n_dot_l > 0.0 and hit.gx * lx + hit.gy * ly + hit.gz * lz > 0.0:
            scale = attenuation_factor(int(attenuation[p, ATTENUATION_MODEL]), attenuation[p, ATTENUATION_C1],
                                       attenuation[p, ATTENUATION_C2], attenuation[p, ATTENUATION_C3], distance)
        return lx, ly, lz, distance, n_dot_l, scale, p, light_shadows[p]
    e, j = (p - setup.n_lights) // light_samples, (p - setup.n_lights) % light_samples
    lx, ly, lz, distance, n_dot_l, scale = _draw_emitter(scene, mesh, emitters, scratch.pixel[PIXEL_DRAWS], hit.depth, e, j,
                                                         ox, oy, oz, hit.nx, hit.ny, hit.nz, hit.gx, hit.gy, hit.gz)
    return lx, ly, lz, distance * (1.0 - EMITTER_SHRINK), n_dot_l, scale, setup.n_lights + e * light_samples, True


@jit(inline=True)
def _shade_local(scene, mesh, constants, sampling, maps, paths, terms, scratch, leaves, setup, hit, scalar, uniform,
                 sphere_repeat):
    """Shade the hit: the direct Phong terms of its material, ambient, each light with its (filtered) shadow and each
    emitter draw (methods.emitters) with its own, added to the entries' radiance (or, for a scalar-weight path, to
    scalar_out through the FactorizedTerms); returns whether the entry's weights are still kept as one number
    (uniform)."""
    (camera, width, height, spheres, sphere_material, planes, plane_material, mesh_normals, mesh_material, mesh_shading,
     mesh_uv, light_vectors, light_directional, light_shadows) = scene
    coefficients, attenuation = constants
    (wavelengths, cmf_weights, diffuse, f0, ior_n, ior_k, light_spd, ambient_spd, band_centres, bands, band_scale,
     texture_basis) = sampling
    layout, texels = maps
    (materials, refraction_n, absorption, emission, background, radiance_cap, max_depth, min_weight, hero_policy,
     dispersion_stride, coarse_sample, coarse_cmf, emission_outputs, background_outputs, cap_outputs, texel_palette,
     palette, emitters) = paths
    m, first, stop, fine, uv, weights = hit.material, hit.first, hit.stop, hit.fine, scratch.uv, scratch.weights
    texture, rank = _hit_texture(constants, maps, paths, scratch, hit, scalar, sphere_repeat)
    sampled_reflectance = not scalar
    if sampled_reflectance:
        _sample_reflectance(m, texture, rank, scratch.texel, texture_basis, diffuse, scratch.sample, first, stop,
                            scratch.reflectance, layout, texel_palette, palette, uv[0, 0], uv[0, 1], uv[0, 2])
    k_a = coefficients[m, K_A]
    if scalar:
        if k_a > 0.0:
            _scalar_ambient(terms, m, texture, rank, scratch.texel, weights[first] * k_a, scratch.scalar_out)
    else:
        for k in range(first, stop):
            scratch.radiance[k] += weights[k] * k_a * ambient_spd[scratch.sample[k]] * scratch.reflectance[k]
    if fine:
        _leaf(scratch.pixel, leaves, _AMBIENT, 0.0, weights[first] * k_a, m, texture, uv[0, 0], uv[0, 1], uv[0, 2])
    lift = _shadow_lift(hit.px, hit.py, hit.pz)
    sx, sy, sz = hit.px + lift * hit.gx, hit.py + lift * hit.gy, hit.pz + lift * hit.gz
    for p in range(setup.n_lights + _emitter_draws(emitters)):  # the point lights, then each emitter draw (one body)
        lx, ly, lz, distance, n_dot_l, scale, source, shadowed = _light_from(scene, mesh, constants, emitters, scratch, setup,
                                                                             hit, p, sx, sy, sz)
        if not scale > 0.0:
            continue
        status = SHADOW_CLEAR
        if shadowed:
            status = shadow_transmittance(sx, sy, sz, lx, ly, lz, distance, first, stop, scene, mesh, paths, scratch)
            if status == SHADOW_BLOCKED:
                continue
        sampled_reflectance, uniform = _add_light(constants, sampling, maps, paths, terms, scratch, leaves, setup, hit, p,
                                                  source, n_dot_l, lx, ly, lz, scale, status, scalar, texture, rank,
                                                  sampled_reflectance, uniform)
    return uniform


@jit(inline=True)
def _split_weights(constants, sampling, paths, scratch, hit, cos_v, k_r, k_t, uniform):
    """The reflected k_r W_r + k_t F and transmitted k_t (1 − F) weights of each entry (scratch.reflected,
    scratch.transmitted; entry first alone where the weights are one number); returns the largest of each and
    whether the weights are still one number."""
    coefficients, attenuation = constants
    (wavelengths, cmf_weights, diffuse, f0, ior_n, ior_k, light_spd, ambient_spd, band_centres, bands, band_scale,
     texture_basis) = sampling
    (materials, refraction_n, absorption, emission, background, radiance_cap, max_depth, min_weight, hero_policy,
     dispersion_stride, coarse_sample, coarse_cmf, emission_outputs, background_outputs, cap_outputs, texel_palette,
     palette, emitters) = paths
    m, first, stop, weights = hit.material, hit.first, hit.stop, scratch.weights
    dispersive = materials[m, PATH_DISPERSIVE] > 0.0
    mirror_mode = int(coefficients[m, SPECULAR_MODE])
    largest_reflected, largest_transmitted = 0.0, 0.0
    same_split = not dispersive and (k_r == 0.0 or mirror_mode == SPECULAR_CONSTANT)  # one W_r, F for all
    w_r, f = 1.0, 0.0
    if same_split and k_t > 0.0:
        n = refraction_n[m, scratch.sample[first]]
        f, _ = dielectric_fresnel(cos_v, n if hit.leaving else 1.0 / n)
    if uniform and not same_split:
        _fill(weights, first, stop)
        uniform = False
    for k in range(first, first + 1 if uniform else stop):  # a uniform entry splits alike at every sample
        wl = scratch.sample[k]
        if k_r > 0.0 and mirror_mode != SPECULAR_CONSTANT:
            w_r = fresnel_weight(mirror_mode, cos_v, f0[m, wl], ior_n[m, wl], ior_k[m, wl])
        if k_t > 0.0 and not same_split:
            n = refraction_n[m, wl]
            f, _ = dielectric_fresnel(cos_v, n if hit.leaving else 1.0 / n)
        scratch.reflected[k] = weights[k] * (k_r * w_r + k_t * f)
        scratch.transmitted[k] = weights[k] * k_t * (1.0 - f)
        largest_reflected = max(largest_reflected, scratch.reflected[k])
        largest_transmitted = max(largest_transmitted, scratch.transmitted[k])
    return largest_reflected, largest_transmitted, uniform


@jit(inline=True)
def _truncate(scratch, setup, branch, first, stop, uniform, scalar):
    """A branch not traced (past max_depth, or of a branch under min_weight): its weights (``branch``) count towards
    the bound."""
    if scalar and (uniform or _single_weight(branch, first, stop)):
        scratch.pixel_sums[SUM_TRUNCATED_SCALAR] += branch[first]
    else:
        _per_sample(scratch, setup)
        for k in range(first, stop):
            scratch.truncated[k] += branch[k]


@jit(inline=True)
def _start_adaptive_split(paths, scratch, setup, hit, cos_v, lift, k_t, top):
    """Adaptive at a dispersive refraction: records the split (its 1 nm paths start from the shared weights
    interpolated linearly between the coarse nodes) and pushes the marker entry that traces them one at a time
    (_next_fine_path); returns the new top."""
    (materials, refraction_n, absorption, emission, background, radiance_cap, max_depth, min_weight, hero_policy,
     dispersion_stride, coarse_sample, coarse_cmf, emission_outputs, background_outputs, cap_outputs, texel_palette,
     palette, emitters) = paths
    sums, pixel, weights = scratch.pixel_sums, scratch.pixel, scratch.weights
    sums[SPLIT_PX], sums[SPLIT_PY], sums[SPLIT_PZ], sums[SPLIT_DX], sums[SPLIT_DY], sums[SPLIT_DZ] = \
        hit.px, hit.py, hit.pz, hit.dx, hit.dy, hit.dz
    sums[SPLIT_NX], sums[SPLIT_NY], sums[SPLIT_NZ], sums[SPLIT_GX], sums[SPLIT_GY], sums[SPLIT_GZ] = \
        hit.nx, hit.ny, hit.nz, hit.gx, hit.gy, hit.gz
    sums[SPLIT_COS], sums[SPLIT_LIFT], sums[SPLIT_K_T] = cos_v, lift, k_t
    sums[SPLIT_WIDTH], sums[SPLIT_SPREAD], sums[SPLIT_CURVATURE] = hit.width, hit.spread, hit.curvature
    pixel[SPLIT_MATERIAL], pixel[SPLIT_DEPTH], pixel[SPLIT_LEAVING] = hit.material, hit.depth, int(hit.leaving)
    for k in range(setup.n_coarse - 1):
        low, high = coarse_sample[k], coarse_sample[k + 1]
        for i in range(low, high + 1):
            scratch.fine_parent[i] = weights[k] + (i - low) / (high - low) * (weights[k + 1] - weights[k])
    if pixel[PIXEL_SPLIT_USED] == 0:
        for k in range(setup.n_coarse, setup.n_entries):
            scratch.radiance[k], scratch.truncated[k] = 0.0, 0.0
        pixel[PIXEL_SPLIT_USED] = 1
        _per_sample(scratch, setup)
    pixel[FINE_CURRENT], pixel[FINE_NEXT], pixel[FINE_PREVIOUS], pixel[FINE_INTERVALS] = -1, 0, -1, 0
    scratch.entry_depth[top] = MARKER_DEPTH
    return top + 1


@jit(inline=True)
def _refracted_spread(spread, width, curvature, eta):
    """A ray cone's spread after a refraction of η = n₁/n₂ at a surface of curvature κ: η spread − (1 − η) κ width,
    the vergence n₂/s₂ = n₁/s₁ − (n₂ − n₁) κ of a refracting surface [Hecht2017] §5.2, paraxial."""
    return eta * spread - (1.0 - eta) * curvature * width


@jit(inline=True)
def _push_refracted(paths, scratch, setup, hit, cos_v, lift, uniform, largest, top):
    """Pushes the refracted entries: one for all samples through a non-dispersive dielectric, else one per sample,
    each refracted by its own n_λ (hero, dropping on refraction: its hero's two samples alone, which then carry
    the estimate); returns the new top."""
    (materials, refraction_n, absorption, emission, background, radiance_cap, max_depth, min_weight, hero_policy,
     dispersion_stride, coarse_sample, coarse_cmf, emission_outputs, background_outputs, cap_outputs, texel_palette,
     palette, emitters) = paths
    m, first, stop = hit.material, hit.first, hit.stop
    split = materials[m, PATH_DISPERSIVE] > 0.0 and stop - first > 1
    last = stop
    scale = 1.0
    if split and setup.hero and hero_policy == HERO_DROP_ON_REFRACTION:
        last, scale = 2, float(setup.hero_samples)
    for k in range(first, last if split else first + 1):
        if scratch.transmitted[k] == 0.0:
            continue
        strongest = scratch.transmitted[k] * scale if split else largest
        n = refraction_n[m, scratch.sample[k]]
        eta = n if hit.leaving else 1.0 / n
        ex, ey, ez = refracted(hit.dx, hit.dy, hit.dz, hit.nx, hit.ny, hit.nz, cos_v, eta)
        step = _leave(ex, ey, ez, hit.gx, hit.gy, hit.gz, lift)
        top = _push(scratch, top, hit.px + step * ex, hit.py + step * ey, hit.pz + step * ez, ex, ey, ez, step, hit.width,
                    _refracted_spread(hit.spread, hit.width, hit.curvature, eta),
                    _child_depth(hit.depth, strongest, max_depth, min_weight), k if split else first,
                    k + 1 if split else stop, scratch.transmitted, scale, uniform)
    return top


@jit(inline=True)
def _child_depth(depth, weight, max_depth, min_weight):
    """The depth a branch of largest weight ``weight`` starts at from a hit at ``depth``: the next, or max_depth for a
    branch under min_weight, which is traced to the surface it meets and no further (its own branches go to the
    bound). So the light a weak branch carries straight to the background or an emitter is kept, however many weak
    branches a long chain of internal reflections sheds."""
    return depth + 1 if weight >= min_weight else max_depth


@jit(inline=True)
def _split(constants, sampling, paths, scratch, setup, hit, scalar, uniform, top):
    """Continue the path past the hit: the mirror and Fresnel-reflected branch along R_v, the transmitted branch
    along T_v(λ) (the wavelength policy of the method at a dispersive dielectric), each traced from a hit within
    max_depth (a branch under min_weight to its next surface alone, _child_depth), else counted in the bound; returns
    the new top."""
    (materials, refraction_n, absorption, emission, background, radiance_cap, max_depth, min_weight, hero_policy,
     dispersion_stride, coarse_sample, coarse_cmf, emission_outputs, background_outputs, cap_outputs, texel_palette,
     palette, emitters) = paths
    m, first, stop = hit.material, hit.first, hit.stop
    k_r, k_t = materials[m, PATH_K_R], materials[m, PATH_K_T]
    nx, ny, nz, dx, dy, dz = hit.nx, hit.ny, hit.nz, hit.dx, hit.dy, hit.dz
    cos_v = min(max(-(nx * dx + ny * dy + nz * dz), 0.0), 1.0)
    largest_reflected, largest_transmitted, uniform = _split_weights(constants, sampling, paths, scratch, hit, cos_v, k_r, k_t,
                                                                      uniform)
    lift = _shadow_lift(hit.px, hit.py, hit.pz)
    deeper = hit.depth < max_depth
    if largest_reflected > 0.0:
        if deeper:
            rx, ry, rz = dx + 2.0 * cos_v * nx, dy + 2.0 * cos_v * ny, dz + 2.0 * cos_v * nz
            length = math.sqrt(rx * rx + ry * ry + rz * rz)
            rx, ry, rz = rx / length, ry / length, rz / length
            step = _leave(rx, ry, rz, hit.gx, hit.gy, hit.gz, lift)
            spread = hit.spread + 2.0 * hit.curvature * hit.width  # a mirror of curvature κ [AkenineMoller2019]
            top = _push(scratch, top, hit.px + step * rx, hit.py + step * ry, hit.pz + step * rz, rx, ry, rz, step, hit.width,
                        spread, _child_depth(hit.depth, largest_reflected, max_depth, min_weight), first, stop,
                        scratch.reflected, 1.0, uniform)
        else:
            _truncate(scratch, setup, scratch.reflected, first, stop, uniform, scalar)
    if largest_transmitted > 0.0:
        if deeper and setup.adaptive and materials[m, PATH_DISPERSIVE] > 0.0 and not hit.fine:
            top = _start_adaptive_split(paths, scratch, setup, hit, cos_v, lift, k_t, top)
        elif deeper:
            top = _push_refracted(paths, scratch, setup, hit, cos_v, lift, uniform, largest_transmitted, top)
        else:
            _truncate(scratch, setup, scratch.transmitted, first, stop, uniform, scalar)
    return top


@jit(inline=True)
def _push_interval(intervals, n, low, high, state):
    """Puts the interval [low, high] in ``state`` on the bisection's list of n; returns n + 1."""
    intervals[n, 0], intervals[n, 1], intervals[n, 2] = low, high, state
    return n + 1


@jit(inline=True)
def _alike(scratch, low, high):
    """Whether the traced 1 nm paths at low and high met the same surfaces in the same order and the same shadows
    (signature) with as many terms, and can be interpolated."""
    return not scratch.fine_exact[low] and not scratch.fine_exact[high] \
        and scratch.fine_signature[low] == scratch.fine_signature[high] and scratch.fine_leaves[low] == scratch.fine_leaves[high]


@jit(inline=True)
def _midpoint_verified(paths, sampling, maps, scratch, leaves, low, middle, high):
    """The midpoint check of the interval [low, high]: the path at ``middle`` is alike theirs, its texture landings
    lie on the chord (_on_chord), and the ends' terms interpolated linearly predict its traced radiance to
    _MIDPOINT_TOLERANCE."""
    (wavelengths, cmf_weights, diffuse, f0, ior_n, ior_k, light_spd, ambient_spd, band_centres, bands, band_scale,
     texture_basis) = sampling
    layout, texels = maps
    (materials, refraction_n, absorption, emission, background, radiance_cap, max_depth, min_weight, hero_policy,
     dispersion_stride, coarse_sample, coarse_cmf, emission_outputs, background_outputs, cap_outputs, texel_palette,
     palette, emitters) = paths
    n_leaves, value = scratch.fine_leaves[low], scratch.fine_value
    if not (_alike(scratch, low, high) and _alike(scratch, middle, low) and _on_chord(leaves, n_leaves, low, middle, high,
                                                                                        layout)):
        return False
    predicted = _linear_prediction(leaves, n_leaves, low, high, middle, emission, background, ambient_spd, light_spd, diffuse,
                                   layout, texels, texture_basis, scratch.texel, texel_palette, palette, scratch.prediction)
    return abs(value[middle] - predicted) <= _MIDPOINT_TOLERANCE * max(abs(value[low]), abs(value[high]), abs(value[middle]))


@jit(inline=True)
def _next_fine_sample(paths, sampling, maps, scratch, leaves, setup):
    """The next 1 nm sample adaptive's split must trace, or -1 once there is none. First every dispersion_stride-th
    sample; then each interval between two traced samples is bisected: an interval whose ends are alike is
    checked at its midpoint (traced for the check), and where it passes (_midpoint_verified) interpolated by the
    parabola through the three; otherwise both halves are bisected, down to neighbouring samples."""
    (wavelengths, cmf_weights, diffuse, f0, ior_n, ior_k, light_spd, ambient_spd, band_centres, bands, band_scale,
     texture_basis) = sampling
    layout, texels = maps
    (materials, refraction_n, absorption, emission, background, radiance_cap, max_depth, min_weight, hero_policy,
     dispersion_stride, coarse_sample, coarse_cmf, emission_outputs, background_outputs, cap_outputs, texel_palette,
     palette, emitters) = paths
    pixel, intervals, n_fine = scratch.pixel, scratch.intervals, setup.n_fine
    while True:
        if pixel[FINE_NEXT] < n_fine:
            i = pixel[FINE_NEXT]
            pixel[FINE_NEXT] = n_fine if i == n_fine - 1 else min(i + dispersion_stride, n_fine - 1)
            if pixel[FINE_PREVIOUS] >= 0:
                pixel[FINE_INTERVALS] = _push_interval(intervals, pixel[FINE_INTERVALS], pixel[FINE_PREVIOUS], i, _UNCHECKED)
            pixel[FINE_PREVIOUS] = i
            return i
        if pixel[FINE_INTERVALS] == 0:
            return -1
        n = pixel[FINE_INTERVALS] - 1
        low, high, state = intervals[n, 0], intervals[n, 1], intervals[n, 2]
        pixel[FINE_INTERVALS] = n
        if high - low < 2:
            continue
        i = (low + high) // 2
        if state == _VERIFIED:
            _interpolate_interval(leaves, scratch.fine_leaves[low], low, i, high, scratch.radiance, scratch.truncated,
                                  setup.n_coarse, scratch.fine_truncated, emission, background, ambient_spd, light_spd, diffuse,
                                  layout, texels, texture_basis, scratch.texel, texel_palette, palette)
            continue
        if state == _CHECKED:
            if _midpoint_verified(paths, sampling, maps, scratch, leaves, low, i, high):
                pixel[FINE_INTERVALS] = _push_interval(intervals, n, low, high, _VERIFIED)
            else:
                n = _push_interval(intervals, n, low, i, _UNCHECKED)
                pixel[FINE_INTERVALS] = _push_interval(intervals, n, i, high, _UNCHECKED)
            continue
        if _alike(scratch, low, high):
            pixel[FINE_INTERVALS] = _push_interval(intervals, n, low, high, _CHECKED)
        else:
            n = _push_interval(intervals, n, low, i, _UNCHECKED)
            pixel[FINE_INTERVALS] = _push_interval(intervals, n, i, high, _UNCHECKED)
        return i


@jit(inline=True)
def _record_fine_path(scratch, setup):
    """The 1 nm path being traced is done: its signature, terms, truncated weight and radiance are recorded."""
    pixel, sums = scratch.pixel, scratch.pixel_sums
    current, entry = pixel[FINE_CURRENT], setup.n_coarse + pixel[FINE_CURRENT]
    scratch.fine_signature[current], scratch.fine_leaves[current] = pixel[FINE_SIGNATURE], pixel[FINE_LEAVES]
    scratch.fine_exact[current] = pixel[FINE_INTERPOLABLE] == 0
    scratch.fine_truncated[current] = scratch.truncated[entry] - sums[SUM_TRUNCATED_BEFORE]
    scratch.fine_value[current] = scratch.radiance[entry] - sums[SUM_RADIANCE_BEFORE]
    pixel[FINE_CURRENT] = -1


@jit(inline=True)
def _start_fine_path(paths, scratch, setup, i, top):
    """Starts the split's 1 nm path at sample i, refracted by its own n_λ, above the marker at ``top``; returns
    whether it was pushed (a total internal reflection at this λ ends it at once)."""
    (materials, refraction_n, absorption, emission, background, radiance_cap, max_depth, min_weight, hero_policy,
     dispersion_stride, coarse_sample, coarse_cmf, emission_outputs, background_outputs, cap_outputs, texel_palette,
     palette, emitters) = paths
    pixel, sums, entry = scratch.pixel, scratch.pixel_sums, setup.n_coarse + i
    n = refraction_n[pixel[SPLIT_MATERIAL], i]
    eta = n if pixel[SPLIT_LEAVING] else 1.0 / n
    f, _ = dielectric_fresnel(sums[SPLIT_COS], eta)
    weight = scratch.fine_parent[i] * sums[SPLIT_K_T] * (1.0 - f)
    scratch.fine_leaves[i], scratch.fine_truncated[i], scratch.fine_exact[i], scratch.fine_value[i] = 0, 0.0, False, 0.0
    if weight <= 0.0:  # total internal reflection at this λ
        scratch.fine_signature[i] = SIGNATURE_TOTAL_REFLECTION
        return False
    ex, ey, ez = refracted(sums[SPLIT_DX], sums[SPLIT_DY], sums[SPLIT_DZ], sums[SPLIT_NX], sums[SPLIT_NY], sums[SPLIT_NZ],
                           sums[SPLIT_COS], eta)
    step = _leave(ex, ey, ez, sums[SPLIT_GX], sums[SPLIT_GY], sums[SPLIT_GZ], sums[SPLIT_LIFT])
    scratch.entry_depth[top] = MARKER_DEPTH
    scratch.weights[entry] = weight
    _push(scratch, top + 1, sums[SPLIT_PX] + step * ex, sums[SPLIT_PY] + step * ey, sums[SPLIT_PZ] + step * ez, ex, ey, ez, step,
          sums[SPLIT_WIDTH], _refracted_spread(sums[SPLIT_SPREAD], sums[SPLIT_WIDTH], sums[SPLIT_CURVATURE], eta),
          _child_depth(pixel[SPLIT_DEPTH], weight, max_depth, min_weight), entry, entry + 1, scratch.weights, 1.0, False)
    pixel[FINE_CURRENT], pixel[FINE_SIGNATURE], pixel[FINE_LEAVES], pixel[FINE_INTERPOLABLE] = i, SIGNATURE_START, 0, 1
    sums[SUM_TRUNCATED_BEFORE], sums[SUM_RADIANCE_BEFORE] = scratch.truncated[entry], scratch.radiance[entry]
    return True


@jit(inline=True)
def _next_fine_path(paths, sampling, maps, scratch, leaves, setup, top):
    """Adaptive's marker entry came back to the top of the stack at ``top``: the 1 nm path above it is done; records
    it and starts the next that the bisection needs, one path at a time. Returns the new top (``top``: none left,
    the marker is dropped)."""
    if scratch.pixel[FINE_CURRENT] >= 0:
        _record_fine_path(scratch, setup)
    while True:
        i = _next_fine_sample(paths, sampling, maps, scratch, leaves, setup)
        if i < 0:
            return top
        if _start_fine_path(paths, scratch, setup, i, top):
            return top + 2


@jit(inline=True)
def _follow_entry(scene, mesh, constants, sampling, maps, paths, terms, nodes, scratch, leaves, setup, pixel, top, count):
    """Follows the path entry at ``top`` (popped): nearest hit, hit frame, absorption on the way, emission, the
    direct terms (or a path node for factorized), then the split. Returns the new top and node count."""
    (camera, width, height, spheres, sphere_material, planes, plane_material, mesh_normals, mesh_material, mesh_shading,
     mesh_uv, light_vectors, light_directional, light_shadows) = scene
    (materials, refraction_n, absorption, emission, background, radiance_cap, max_depth, min_weight, hero_policy,
     dispersion_stride, coarse_sample, coarse_cmf, emission_outputs, background_outputs, cap_outputs, texel_palette,
     palette, emitters) = paths
    ray, weights = scratch.entry_ray, scratch.weights
    ox, oy, oz = ray[top, RAY_OX], ray[top, RAY_OY], ray[top, RAY_OZ]
    dx, dy, dz, started = ray[top, RAY_DX], ray[top, RAY_DY], ray[top, RAY_DZ], ray[top, RAY_STARTED]
    cone, spread = ray[top, RAY_WIDTH], ray[top, RAY_SPREAD]
    depth, first, stop = scratch.entry_depth[top], scratch.entry_range[top, RANGE_FIRST], scratch.entry_range[top, RANGE_STOP]
    uniform = scratch.entry_range[top, RANGE_UNIFORM] > 0  # weights[first] alone is set: _fill before a loop over samples
    for k in range(first, first + 1 if uniform else stop):
        weights[k] = scratch.entry_weights[top, k]
    t, kind, index, u, v = nearest_hit(ox, oy, oz, dx, dy, dz, math.inf, scene, mesh, scratch.bvh)
    fine = setup.adaptive and first >= setup.n_coarse  # on one of an adaptive split's 1 nm paths
    if fine:
        scratch.pixel[FINE_SIGNATURE] = _mix(scratch.pixel[FINE_SIGNATURE], (kind + 2) * _SIGNATURE_KIND + index + 1)
    scalar = setup.scalar_nodes and stop - first > 1 and (uniform or _single_weight(weights, first, stop))
    if not scalar:
        _per_sample(scratch, setup)
    if kind == MISS:
        _add_emitted(background, background_outputs, np.int64(_BACKGROUND), scratch, leaves, first, stop, scalar, fine)
        return top, count
    px, py, pz = ox + t * dx, oy + t * dy, oz + t * dz
    gx, gy, gz, nx, ny, nz, m = hit_frame(kind, index, u, v, px, py, pz, scene, mesh, scratch.uv)
    leaving = gx * dx + gy * dy + gz * dz > 0.0
    if leaving:  # from here on g and n face the ray
        gx, gy, gz, nx, ny, nz = -gx, -gy, -gz, -nx, -ny, -nz
    if nx * gx + ny * gy + nz * gz <= 0.0:
        nx, ny, nz = gx, gy, gz
    cone += spread * (t + started)
    scratch.uv[0, 2] = cone_footprint(cone, scratch.uv[0, 2], dx, dy, dz, gx, gy, gz)
    curvature = 0.0
    if kind == _SPHERE:  # convex seen from outside, concave from inside
        curvature = (-1.0 if leaving else 1.0) / spheres[index, SPHERE_RADIUS]
    if leaving and materials[m, PATH_ABSORBING] > 0.0:  # Beer–Lambert over the length travelled inside
        if uniform:
            _fill(weights, first, stop)
            uniform = False
        for k in range(first, stop):
            weights[k] *= math.exp(-absorption[m, scratch.sample[k]] * (t + started))
        if scalar and not _single_weight(weights, first, stop):
            scalar = False
            _per_sample(scratch, setup)
    if setup.hero and hero_policy == HERO_DROP_ON_HIT and materials[m, PATH_DISPERSIVE] > 0.0 and stop - first > 2:
        # pbrt-v4's policy: the hero's two samples alone go on, carrying the whole estimate.
        for k in range(2, stop):
            weights[k] = 0.0
        weights[0] *= setup.hero_samples
        weights[1] *= setup.hero_samples
        stop = 2
    hit = Hit(px=px, py=py, pz=pz, gx=gx, gy=gy, gz=gz, nx=nx, ny=ny, nz=nz, dx=dx, dy=dy, dz=dz, material=m, leaving=leaving,
              depth=depth, first=first, stop=stop, fine=fine, width=cone, spread=spread, curvature=curvature)
    if materials[m, PATH_EMISSIVE] > 0.0 and (kind != _TRIANGLE or not leaving):  # a mesh emits on its winding's side
        _add_emitted(emission[m], emission_outputs[m] if scalar else background_outputs, m, scratch, leaves, first, stop,
                     scalar, fine)  # the outputs are read for a scalar-weight path alone
    if materials[m, PATH_LOCAL] > 0.0 and setup.emit_nodes:
        count = _emit_node(scene, mesh, constants, paths, nodes, scratch, setup, hit, pixel, count)
    elif materials[m, PATH_LOCAL] > 0.0:
        sphere_repeat = spheres[index, SPHERE_REPEAT] if kind == _SPHERE else 0.0
        uniform = _shade_local(scene, mesh, constants, sampling, maps, paths, terms, scratch, leaves, setup, hit, scalar, uniform,
                               sphere_repeat)
    if materials[m, PATH_K_R] == 0.0 and materials[m, PATH_K_T] == 0.0:
        return top, count
    return _split(constants, sampling, paths, scratch, setup, hit, scalar, uniform, top), count


@jit(inline=True)
def _add_xyz(value, truncated, cap, cmf, row, sums):
    """sums (X, Y, Z, then their bounds) += value c̄ and, where a weight was truncated, truncated × cap |c̄|, with
    c̄ = cmf[row] (a channel whose c̄ is 0 adds nothing to its bound)."""
    sums[0] += value * cmf[row, 0]
    sums[1] += value * cmf[row, 1]
    sums[2] += value * cmf[row, 2]
    if truncated > 0.0:
        bound = truncated * cap  # inf where the scene's radiance has no bound: skipped where c̄ is 0, so never NaN
        for c in range(3):
            if cmf[row, c] != 0.0:
                sums[3 + c] += bound * abs(cmf[row, c])


@jit(inline=True)
def _accumulate_pixel(sampling, paths, scratch, setup, images, pixel):
    """Writes the pixel's XYZ, its truncation bound (the largest over X, Y, Z of Σ w |c̄| radiance_cap over the
    branches not traced) and its spectral bands: its entries' radiance contracted with their CMF weights (adaptive:
    the coarse nodes' own weights, and its 1 nm paths'), plus scalar_out where paths had scalar weights."""
    (wavelengths, cmf_weights, diffuse, f0, ior_n, ior_k, light_spd, ambient_spd, band_centres, bands, band_scale,
     texture_basis) = sampling
    (materials, refraction_n, absorption, emission, background, radiance_cap, max_depth, min_weight, hero_policy,
     dispersion_stride, coarse_sample, coarse_cmf, emission_outputs, background_outputs, cap_outputs, texel_palette,
     palette, emitters) = paths
    radiance, truncated, sample, share = scratch.radiance, scratch.truncated, scratch.sample, scratch.share
    per_sample, split_used = scratch.pixel[PIXEL_PER_SAMPLE] > 0, scratch.pixel[PIXEL_SPLIT_USED] > 0
    sums = scratch.pixel_xyz
    sums[:] = 0.0
    if setup.adaptive and per_sample:
        for k in range(setup.n_coarse):
            _add_xyz(radiance[k], truncated[k], radiance_cap[sample[k]], coarse_cmf, k, sums)
    n_entries = setup.n_entries
    for k in range(n_entries if (setup.adaptive and not split_used) or not per_sample else setup.n_coarse, n_entries):
        wl = sample[k]
        _add_xyz(radiance[k] * share[k], truncated[k] * share[k], radiance_cap[wl], cmf_weights, wl, sums)
    x, y, z, bx, by, bz = sums[0], sums[1], sums[2], sums[3], sums[4], sums[5]
    if setup.scalar_nodes:
        x, y, z = x + scratch.scalar_out[0], y + scratch.scalar_out[1], z + scratch.scalar_out[2]
        truncated_scalar = scratch.pixel_sums[SUM_TRUNCATED_SCALAR]
        if truncated_scalar > 0.0:
            bx += truncated_scalar * cap_outputs[0]
            by += truncated_scalar * cap_outputs[1]
            bz += truncated_scalar * cap_outputs[2]
    images.xyz[pixel, 0], images.xyz[pixel, 1], images.xyz[pixel, 2] = x, y, z
    images.bound[pixel] = max(bx, by, bz)
    if setup.keep_spectral:
        _pixel_bands(sampling, paths, scratch, setup, images.spectral, pixel, per_sample, split_used)


@jit(inline=True)
def _pixel_bands(sampling, paths, scratch, setup, spectral_out, pixel, per_sample, split_used):
    """The pixel's spectral bands: scalar_out's band functionals, plus its entries' radiance box-averaged into the
    bands (adaptive: the coarse nodes' hats on the 1 nm samples, plus the split's 1 nm paths)."""
    (wavelengths, cmf_weights, diffuse, f0, ior_n, ior_k, light_spd, ambient_spd, band_centres, bands, band_scale,
     texture_basis) = sampling
    (materials, refraction_n, absorption, emission, background, radiance_cap, max_depth, min_weight, hero_policy,
     dispersion_stride, coarse_sample, coarse_cmf, emission_outputs, background_outputs, cap_outputs, texel_palette,
     palette, emitters) = paths
    radiance, n_coarse = scratch.radiance, setup.n_coarse
    for c in range(spectral_out.shape[1]):
        spectral_out[pixel, c] = scratch.scalar_out[3 + c] if setup.scalar_nodes else 0.0
    if setup.adaptive and per_sample:
        for k in range(n_coarse - 1):
            low, high = coarse_sample[k], coarse_sample[k + 1]
            for i in range(low, high + 1 if k == n_coarse - 2 else high):
                value = radiance[k] + (i - low) / (high - low) * (radiance[k + 1] - radiance[k])
                if split_used:
                    value += radiance[n_coarse + i]
                if bands[i] >= 0:
                    spectral_out[pixel, bands[i]] += value * band_scale[bands[i]]
    elif per_sample:
        for k in range(setup.n_entries):
            if bands[k] >= 0:
                spectral_out[pixel, bands[k]] += radiance[k] * band_scale[bands[k]]


@jit(internal=True)
def _shade_task(scene, mesh, constants, sampling, maps, paths, terms, cdf, images, nodes, scratch, leaves, setup, task, tasks,
                count):
    """The pixels of task ``task`` of ``tasks`` of _transport on the ``scratch`` arrays it holds while this runs: each
    pixel's camera ray, its path entries followed depth first off the stack (adaptive's marker entries start the
    next 1 nm path), then its sums. Returns ``count`` plus the path nodes met. Every input is borrowed here, so that
    the helpers kept out of line count no references. The stages are inlined into this function: numba passes a
    call's arrays field by field, and a stage that takes the scene's tuples (a hundred arrays) would cost more per
    path entry than its own work."""
    scene, mesh, constants, sampling, maps = borrowed(scene), borrowed(mesh), borrowed(constants), borrowed(sampling), borrowed(maps)
    paths, terms, images, nodes = borrowed(paths), borrowed(terms), borrowed(images), borrowed(nodes)
    scratch, leaves = borrowed(scratch), borrowed(leaves)
    (camera, width, height, spheres, sphere_material, planes, plane_material, mesh_normals, mesh_material, mesh_shading,
     mesh_uv, light_vectors, light_directional, light_shadows) = scene
    half_height, aspect = setup.half_height, setup.aspect
    for b in range(task, setup.blocks, tasks):
        for pixel in range(b * _PIXEL_BLOCK, min((b + 1) * _PIXEL_BLOCK, setup.n_pixels)):
            _start_pixel(sampling, scratch, setup, cdf, pixel)
            row, column = setup.row_start + pixel // width, pixel % width
            ox, oy, oz, dx, dy, dz = _ray(camera, (column + 0.5) * setup.x_step - half_height * aspect,
                                          half_height - (row + 0.5) * setup.y_step)
            top = _push(scratch, 0, ox, oy, oz, dx, dy, dz, 0.0, setup.cone_width, setup.cone_spread, 0, 0, setup.shared,
                        scratch.weights, 1.0, setup.scalar_nodes)
            while top > 0:
                top -= 1
                if scratch.entry_depth[top] == MARKER_DEPTH:
                    top = _next_fine_path(paths, sampling, maps, scratch, leaves, setup, top)
                else:
                    top, count = _follow_entry(scene, mesh, constants, sampling, maps, paths, terms, nodes, scratch, leaves, setup,
                                               pixel, top, count)
            _accumulate_pixel(sampling, paths, scratch, setup, images, pixel)
    return count


@jit(inline=True)
def _transport_setup(scene, sampling, paths, hero_samples, seed, pixel_offset, row_start, row_stop, spectral_out, emit_nodes):
    """The TransportSetup of a call (the strategy its inputs select, its entries and pixels)."""
    (camera, width, height, spheres, sphere_material, planes, plane_material, mesh_normals, mesh_material, mesh_shading,
     mesh_uv, light_vectors, light_directional, light_shadows) = scene
    (materials, refraction_n, absorption, emission, background, radiance_cap, max_depth, min_weight, hero_policy,
     dispersion_stride, coarse_sample, coarse_cmf, emission_outputs, background_outputs, cap_outputs, texel_palette,
     palette, emitters) = paths
    (wavelengths, cmf_weights, diffuse, f0, ior_n, ior_k, light_spd, ambient_spd, band_centres, bands, band_scale,
     texture_basis) = sampling
    n_samples = cmf_weights.shape[0]
    hero = hero_samples > 0
    # adaptive: entries [0, n_coarse) are the coarse nodes coarse_sample of the shared paths, and a dispersive
    # refraction's 1 nm paths the entries n_coarse + i, i a 1 nm sample.
    adaptive = dispersion_stride > 0 and not hero
    n_coarse = coarse_sample.shape[0] if adaptive else 0
    n_fine = n_samples if adaptive else 0
    n_entries = 2 * hero_samples if hero else n_coarse + n_fine if adaptive else n_samples
    # A path entry whose weight is one number over its samples shades its nodes through ``terms``: the sums over the
    # samples precomputed (its C outputs in scalar_out), not sample by sample.
    scalar_nodes = cap_outputs.shape[0] > 0 and not hero and not emit_nodes
    n_pixels = (row_stop - row_start) * width
    half_height, aspect = camera[CAMERA_HALF_HEIGHT], camera[CAMERA_ASPECT]
    cone_width, cone_spread = camera_cone(camera, height)
    shared = n_coarse if adaptive else n_entries
    n_outputs = background_outputs.shape[0] if scalar_nodes else 0
    hero_scale = 1.0 / hero_samples if hero else 1.0
    keep_spectral = spectral_out.shape[1] > 0 and not hero
    return TransportSetup(hero_samples=hero_samples, seed=seed, pixel_offset=pixel_offset, row_start=row_start,
                          n_samples=n_samples, n_lights=light_vectors.shape[0], hero=hero, adaptive=adaptive,
                          emit_nodes=emit_nodes, scalar_nodes=scalar_nodes, n_coarse=n_coarse, n_fine=n_fine,
                          n_entries=n_entries, shared=shared, n_outputs=n_outputs, hero_scale=hero_scale,
                          keep_spectral=keep_spectral, n_pixels=n_pixels, half_height=half_height, aspect=aspect,
                          x_step=2.0 * half_height * aspect / width, y_step=2.0 * half_height / height,
                          cone_width=cone_width, cone_spread=cone_spread, blocks=(n_pixels + _PIXEL_BLOCK - 1) // _PIXEL_BLOCK)


@jit(inline=True)
def _transport_scratch(setup, paths, maps):
    """A worker's TransportScratch for the call described by ``setup``."""
    layout, texels = maps
    (materials, refraction_n, absorption, emission, background, radiance_cap, max_depth, min_weight, hero_policy,
     dispersion_stride, coarse_sample, coarse_cmf, emission_outputs, background_outputs, cap_outputs, texel_palette,
     palette, emitters) = paths
    n_entries, n_fine, n_coarse = setup.n_entries, setup.n_fine, setup.n_coarse
    capacity = n_entries + 3 * max_depth + 8
    sample = np.arange(n_entries) if not setup.hero else np.empty(n_entries, dtype=np.int64)
    for k in range(n_coarse):
        sample[k] = coarse_sample[k]
    for i in range(n_fine):
        sample[n_coarse + i] = i
    return TransportScratch(
        bvh=np.empty(_STACK, dtype=np.int64), entry_ray=np.empty((capacity, RAY_COLUMNS)),
        entry_depth=np.empty(capacity, dtype=np.int64), entry_range=np.empty((capacity, RANGE_COLUMNS), dtype=np.int64),
        entry_weights=np.empty((capacity, n_entries)), weights=np.empty(n_entries), reflected=np.empty(n_entries),
        transmitted=np.empty(n_entries), radiance=np.empty(n_entries), truncated=np.empty(n_entries), sample=sample,
        share=np.ones(n_entries), transmittance=np.empty(n_entries), reflectance=np.empty(n_entries),
        scalar_out=np.zeros(setup.n_outputs), pixel=np.zeros(PIXEL_COLUMNS, dtype=np.int64), pixel_sums=np.zeros(SUM_COLUMNS),
        pixel_xyz=np.zeros(6), uv=np.zeros((1, 3)), texel=np.zeros((1, max(texels.shape[1], 1))),
        fine_signature=np.zeros(n_fine, dtype=np.int64), fine_exact=np.zeros(n_fine, dtype=np.bool_),
        fine_leaves=np.zeros(n_fine, dtype=np.int64), fine_truncated=np.zeros(n_fine), fine_value=np.zeros(n_fine),
        fine_parent=np.zeros(n_fine), intervals=np.empty((n_fine + 16, 3), dtype=np.int64), prediction=np.zeros(1))


@jit(inline=True)
def _fine_leaves(setup):
    """A worker's FineLeaves for adaptive's 1 nm paths (none where the call is not adaptive)."""
    n_fine = setup.n_fine
    return FineLeaves(leaf_source=np.zeros((n_fine, _LEAVES), dtype=np.int64), leaf_weight=np.zeros((n_fine, _LEAVES)),
                      leaf_reflected=np.zeros((n_fine, _LEAVES)), leaf_material=np.zeros((n_fine, _LEAVES), dtype=np.int64),
                      leaf_texture=np.zeros((n_fine, _LEAVES), dtype=np.int64), leaf_uv=np.zeros((n_fine, _LEAVES, 3)))


@jit(inline=True)
def _transport(scene, mesh, constants, sampling, maps, paths, terms, hero_samples, cdf, seed, pixel_offset, row_start, row_stop,
               images, nodes, worker, workers, emit_nodes):
    """The body of transport_pixels and transport_nodes: the scratch arrays, allocated once for this worker's tasks
    (a pixel resets what it reads) and held here while _shade_task shades each task's pixels on them."""
    setup = _transport_setup(scene, sampling, paths, hero_samples, seed, pixel_offset, row_start, row_stop, images.spectral,
                             emit_nodes)
    scratch, leaves = _transport_scratch(setup, paths, maps), _fine_leaves(setup)
    tasks = min(setup.blocks, PARALLEL_TASKS)
    count = np.int64(0)  # typed, not a literal 0: a literal would compile _shade_task a second time for it
    for task in range(worker, tasks, workers):  # one set of scratch arrays for all this worker's tasks
        count = _shade_task(scene, mesh, constants, sampling, maps, paths, terms, cdf, images, nodes, scratch, leaves, setup, task,
                            tasks, count)
    return count


@jit
def transport_pixels(scene, mesh, constants, sampling, maps, paths, terms, hero_samples, cdf, seed, pixel_offset, row_start,
                     row_stop, xyz_out, spectral_out, bound_out, worker, workers):
    """Rows [row_start, row_stop) of a recursive render: XYZ (N, 3), spectral bands (N, B; none for hero)
    and per pixel the truncation bound (N,), the largest over X, Y, Z of Σ w |c̄| radiance_cap over the
    branches not traced. Hero (hero_samples > 0) takes its samples per pixel as shade_hero does,
    each blending two neighbouring samples, with the policy paths' hero_policy at dispersive glass."""
    no_nodes = (np.empty(0, np.int64), np.empty(0), np.empty(0, np.int32), np.empty((0, 3)), np.empty((0, 3)),
                np.empty((0, 0, 3)), np.empty((0, 0)), np.empty((0, 0)), np.empty((0, 2)), np.empty(0))
    _transport(scene, mesh, constants, sampling, maps, paths, terms, hero_samples, cdf, seed, pixel_offset, row_start, row_stop,
               TransportImages(xyz=xyz_out, spectral=spectral_out, bound=bound_out), no_nodes, worker, workers, False)


@jit
def transport_nodes(scene, mesh, constants, sampling, maps, paths, terms, seed, pixel_offset, row_start, row_stop, xyz_out,
                    spectral_out, bound_out, nodes, worker, workers):
    """transport_pixels for factorized, whose path weights are scalars: the samples are its C output functionals
    (XYZ, then the bands), and each path node with a direct term is written to ``nodes`` (a
    spectral_phong.methods.transport.PathNodes; up to its capacity) for the factorized kernel to shade, instead of
    being shaded here; ``seed`` and ``pixel_offset`` key the emitter draws as transport_pixels'. Returns the nodes
    there were (more than the capacity: run again with room for them).
    ``workers`` must be 1: the nodes are numbered in the order they are met."""
    return _transport(scene, mesh, constants, sampling, maps, paths, terms, 0, np.empty(0), seed, pixel_offset, row_start, row_stop,
                      TransportImages(xyz=xyz_out, spectral=spectral_out, bound=bound_out), nodes, worker, workers, True)
