"""Bounded Whitted recursion per spectral sample: mirrors, dielectrics with dispersion and absorption, emitters.

Notation as in _kernels/phong.py and _kernels/geometry.py, and:
k_r, k_t   mirror and transmission coefficients; W_r the mirror's weight, 1 or F(θ_v, λ)
n_λ, η     a dielectric's refractive index at a sample; η = n₁/n₂ across an interface
σ_λ        absorption per scene unit inside a dielectric; E_λ emission; B_λ background
w          a path's weight per sample: the product of the weights above along it

    I_λ = E_λ + [Phong terms] + k_r W_r I_λ(R_v) + k_t [F I_λ(R_v) + (1 − F) e^(−σ_λ d) I_λ(T_v(λ))]

A pixel's K spectral samples (all of a SpectralSampling's, or hero's 2H blended ones) start as one
path entry whose samples share its geometry: the camera ray, mirror rays and rays through
non-dispersive glass are traced once for all of them. A refraction through a dispersive
dielectric splits the entry into one entry per sample, each refracted by its own n_λ (hero:
into its hero's two samples alone, see ``transport_pixels``; adaptive: into the 1 nm paths that its
bisection traces one at a time, see the marker in ``_shade_task``). Entries sit on a stack and are
followed depth first; a child whose depth would pass max_depth or whose largest weight is
under min_weight is not traced, and its weight times the largest radiance any ray can carry
(``radiance_cap``) bounds what it would have added.

Inputs as the other kernels' (documented on the Python side): ``scene`` a
spectral_phong.geometry.TraceScene, ``mesh`` its MeshArrays, ``constants`` the
ShadingConstants, ``sampling`` a spectral_phong.methods.SpectralSampling, ``maps`` the
TextureMaps, ``paths`` a spectral_phong.transport.PathConstants (material rows with the
columns PATH_* below, the recursion limits and the hero policy), ``terms`` the methods.FactorizedTerms of the
sampling (with which a path whose weight is one scalar over its samples shades its nodes: the same sums, precomputed).
"""

import math

import numpy as np

from .._jit import PARALLEL_TASKS, borrowed, jit
from .bvh import _STACK, nearest_triangle
from .fresnel import fresnel_exact, fresnel_schlick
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
    sphere_uv,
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
    hero_point,
)
from .texture import (
    TEXTURE_HEIGHT,
    TEXTURE_NEAREST,
    TEXTURE_OFFSET,
    TEXTURE_RANK,
    TEXTURE_WIDTH,
    bilinear,
    texel_coefficients,
    texel_corners,
)

# Columns of a material's path row: k_r, k_t, and flags for a dispersive dielectric (n varies with λ),
# absorption inside, emission, and any direct Phong term (k_a, k_d or k_s > 0).
PATH_K_R, PATH_K_T, PATH_DISPERSIVE, PATH_ABSORBING, PATH_EMISSIVE, PATH_LOCAL = range(6)
PATH_COLUMNS = 6
# Hero policies at a dispersive dielectric: drop the secondary wavelengths only on the refracted
# ray (the renderer's), or as soon as the material is hit (pbrt-v4's, for comparison).
HERO_DROP_ON_REFRACTION, HERO_DROP_ON_HIT = 0, 1
_MAX_CROSSINGS = 64  # surfaces a filtered shadow ray passes before it counts as blocked
_LEAVES = 24  # terms a 1 nm path of an adaptive split records for interpolation
# What a recorded term's weights multiply: emission[m] (m ≥ 0), the background, the ambient or light p's spectrum.
_BACKGROUND, _AMBIENT, _LIGHT = -1, -2, -3
# An interval of an adaptive split: not yet checked, its midpoint traced for the check, or interpolated.
_UNCHECKED, _CHECKED, _VERIFIED = 0, 1, 2
# The midpoint check: how far (relative) the ends' terms interpolated linearly may miss the midpoint's traced radiance,
# and how far (texels) the midpoint's landing on a texture may lie off the chord of the ends' landings. Both bound the
# bend that the parabola through the three then takes up, so the interpolated paths err by a fraction of them (a
# bilinear lookup by that fraction of a texel step). On the glass scene at 1333×749 (5 nm, 32 nm dispersion step)
# 2.5e-3 and 0.25 texels keep the prism under ΔE2000 0.034 against reference; 1e-3 and 0.1 kept it under 0.028 and
# took 6% longer (benchmarks/compare_revisions.py, interleaved).
_MIDPOINT_TOLERANCE = 2.5e-3
_CHORD_TEXELS = 0.25
_SIGNATURE_PRIME = 1000003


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
def nearest_hit(ox, oy, oz, dx, dy, dz, t_max, spheres, planes, edges, order, node_min, node_max, child, leaf,
                stack):
    """(t, kind, index, u, v) of the nearest surface the ray meets before t_max (kind MISS: none)."""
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
def _winding_normal(vertices, a, b, c):
    """Unit normal (b − a) × (c − a) of the triangle abc: out of a closed mesh wound anticlockwise from outside."""
    e1x, e1y, e1z = vertices[b, 0] - vertices[a, 0], vertices[b, 1] - vertices[a, 1], vertices[b, 2] - vertices[a, 2]
    e2x, e2y, e2z = vertices[c, 0] - vertices[a, 0], vertices[c, 1] - vertices[a, 1], vertices[c, 2] - vertices[a, 2]
    gx, gy, gz = e1y * e2z - e1z * e2y, e1z * e2x - e1x * e2z, e1x * e2y - e1y * e2x
    length = math.sqrt(gx * gx + gy * gy + gz * gz)
    return gx / length, gy / length, gz / length


@jit(inline=True)
def hit_frame(kind, index, u, v, px, py, pz, spheres, sphere_material, planes, plane_material, vertices, triangles,
              mesh_normals, mesh_material, mesh_shading, mesh_uv, uv):
    """Outward unit geometric normal g, unit shading normal, material and texture coordinates (written to
    uv[0]) of the hit at p (a triangle's g follows its winding, which the scene makes outward for dielectrics)."""
    if kind == _SPHERE:
        r = spheres[index, SPHERE_RADIUS]
        gx = (px - spheres[index, SPHERE_CENTRE]) / r
        gy = (py - spheres[index, SPHERE_CENTRE + 1]) / r
        gz = (pz - spheres[index, SPHERE_CENTRE + 2]) / r
        length = math.sqrt(gx * gx + gy * gy + gz * gz)
        gx, gy, gz = gx / length, gy / length, gz / length
        if spheres[index, SPHERE_REPEAT] > 0.0:
            sphere_uv(spheres, index, gx, gy, gz, uv, 0)
        return gx, gy, gz, gx, gy, gz, sphere_material[index]
    if kind == _PLANE:
        gx, gy, gz = planes[index, PLANE_NORMAL], planes[index, PLANE_NORMAL + 1], planes[index, PLANE_NORMAL + 2]
        qx, qy, qz = px - planes[index, PLANE_POINT], py - planes[index, PLANE_POINT + 1], pz - planes[index, PLANE_POINT + 2]
        uv[0, 0] = qx * planes[index, PLANE_U] + qy * planes[index, PLANE_U + 1] + qz * planes[index, PLANE_U + 2]
        uv[0, 1] = qx * planes[index, PLANE_V] + qy * planes[index, PLANE_V + 1] + qz * planes[index, PLANE_V + 2]
        return gx, gy, gz, gx, gy, gz, plane_material[index]
    a, b, c = triangles[index, 0], triangles[index, 1], triangles[index, 2]
    gx, gy, gz = _winding_normal(vertices, a, b, c)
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
def shadow_transmittance(px, py, pz, lx, ly, lz, reach, first, stop, sample, paths, ior_n_table, absorption, spheres,
                         sphere_material, planes, plane_material, vertices, triangles, edges, order, node_min, node_max, child,
                         leaf, mesh_material, stack, transmittance):
    """Straight-line transmittance of the shadow ray from p (already lifted off its surface) along unit l to
    distance ``reach``: 0 if an opaque surface blocks it, 1 if nothing does, else 2 with the product of
    k_t (1 − F) at every crossing and e^(−σ_λ d) through every dielectric written to transmittance[k],
    first ≤ k < stop (entries sample[k]). A filtered shadow, without refraction: no caustics."""
    status = 1
    travelled, entered = 0.0, 0.0
    ox, oy, oz = px, py, pz
    for _ in range(_MAX_CROSSINGS):
        t, kind, index, _, _ = nearest_hit(ox, oy, oz, lx, ly, lz, reach - travelled, spheres, planes, edges, order,
                                           node_min, node_max, child, leaf, stack)
        if kind == MISS:
            return status
        hx, hy, hz = ox + t * lx, oy + t * ly, oz + t * lz
        if kind == _SPHERE:
            m = sphere_material[index]
            r = spheres[index, SPHERE_RADIUS]
            cosine = ((hx - spheres[index, SPHERE_CENTRE]) * lx + (hy - spheres[index, SPHERE_CENTRE + 1]) * ly
                      + (hz - spheres[index, SPHERE_CENTRE + 2]) * lz) / r
        elif kind == _PLANE:
            m = plane_material[index]
            cosine = planes[index, PLANE_NORMAL] * lx + planes[index, PLANE_NORMAL + 1] * ly + planes[index, PLANE_NORMAL + 2] * lz
        else:
            m = mesh_material[index]
            gx, gy, gz = _winding_normal(vertices, triangles[index, 0], triangles[index, 1], triangles[index, 2])
            cosine = gx * lx + gy * ly + gz * lz
        k_t = paths[m, PATH_K_T]
        if k_t == 0.0:
            return 0
        if status == 1:
            for k in range(first, stop):
                transmittance[k] = 1.0
            status = 2
        leaving = cosine > 0.0  # l along the outward normal: the ray leaves the dielectric here
        cos_i = min(abs(cosine), 1.0)
        absorbing = leaving and paths[m, PATH_ABSORBING] > 0.0
        inside = travelled + t - entered
        dispersive = paths[m, PATH_DISPERSIVE] > 0.0
        through = 0.0
        if not dispersive:  # one F for every sample
            n = ior_n_table[m, sample[first]]
            f, _ = dielectric_fresnel(cos_i, n if leaving else 1.0 / n)
            through = k_t * (1.0 - f)
        for k in range(first, stop):
            if dispersive:
                n = ior_n_table[m, sample[k]]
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
    return 0


@jit
def follow_refraction(scene, mesh, paths, ray, sample, most_surfaces, out):
    """The transmitted branch alone of the ray (origin, unit direction) at sample ``sample``, through at most
    ``most_surfaces`` surfaces: writes out[i] = (hit point, direction after it) per surface passed and
    returns their count (a surface that is not a dielectric, or total internal reflection, ends it)."""
    (camera, width, height, spheres, sphere_material, planes, plane_material, mesh_normals, mesh_material, mesh_shading,
     mesh_uv, light_vectors, light_directional, light_shadows) = borrowed(scene)
    vertices, triangles, order, node_min, node_max, child, leaf, edges = borrowed(mesh)
    (materials, refraction_n, absorption, emission, background, radiance_cap, max_depth, min_weight, hero_policy,
     dispersion_stride, coarse_sample, coarse_cmf, emission_outputs, background_outputs, cap_outputs, texel_palette,
     palette) = borrowed(paths)
    stack = np.empty(_STACK, dtype=np.int64)
    uv = np.zeros((1, 2))
    ox, oy, oz, dx, dy, dz = ray[0], ray[1], ray[2], ray[3], ray[4], ray[5]
    for i in range(most_surfaces):
        t, kind, index, u, v = nearest_hit(ox, oy, oz, dx, dy, dz, math.inf, spheres, planes, edges, order,
                                           node_min, node_max, child, leaf, stack)
        if kind == MISS:
            return i
        px, py, pz = ox + t * dx, oy + t * dy, oz + t * dz
        gx, gy, gz, nx, ny, nz, m = hit_frame(kind, index, u, v, px, py, pz, spheres, sphere_material, planes, plane_material,
                                              vertices, triangles, mesh_normals, mesh_material, mesh_shading, mesh_uv, uv)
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
def _leaf(leaves, path, n_leaves, interpolable, source, weight, reflected, material, texture, u, v):
    """Records on a 1 nm path of an adaptive split a term (``weight`` + ``reflected`` × O_dλ) × (the spectrum of
    ``source``), O_dλ the diffuse colour of ``material`` (-1: none) or of ``texture`` at (u, v) where it is textured;
    returns the terms recorded and whether the path can still be interpolated (not once it has more than _LEAVES,
    or lands on a texture where its coordinates are not finite)."""
    leaf_source, leaf_weight, leaf_reflected, leaf_material, leaf_texture, leaf_uv = leaves
    if n_leaves == _LEAVES or (texture >= 0 and not (math.isfinite(u) and math.isfinite(v))):
        return n_leaves, False
    leaf_source[path, n_leaves], leaf_weight[path, n_leaves], leaf_reflected[path, n_leaves] = source, weight, reflected
    leaf_material[path, n_leaves], leaf_texture[path, n_leaves] = material, texture
    leaf_uv[path, n_leaves, 0], leaf_uv[path, n_leaves, 1] = u, v
    return n_leaves + 1, interpolable


@jit
def _on_chord(leaves, n_leaves, low, middle, high, layout):
    """Whether every texture landing of the path at sample ``middle`` lies within _CHORD_TEXELS of the line between
    the landings of the paths at ``low`` and ``high`` (alike) at its place along it."""
    leaf_texture, leaf_uv = leaves[4], leaves[5]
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
    interpolated path lands, from its palette where it has one (texel_palette ≥ 0). The loop over j is inside and its
    helpers take no arrays: an inlined call's array arguments cost a reference count each."""
    leaf_source, leaf_weight, leaf_reflected, leaf_material, leaf_texture, leaf_uv = leaves
    mid = max(middle, low)
    for j in range(j_first, j_stop):
        if j == middle:
            continue
        a, b, c = _lagrange(low, middle, high, j)
        value = 0.0
        looked_up, looked_u, looked_v, looked_o_d = -1, 0.0, 0.0, 0.0  # a hit's ambient and light terms land alike
        for e in range(n_leaves):
            weight = a * leaf_weight[low, e] + b * leaf_weight[mid, e] + c * leaf_weight[high, e]
            material = leaf_material[low, e]
            if material >= 0:
                o_d = diffuse[material, j]
                texture = leaf_texture[low, e]
                if texture >= 0:
                    u = a * leaf_uv[low, e, 0] + b * leaf_uv[mid, e, 0] + c * leaf_uv[high, e, 0]
                    v = a * leaf_uv[low, e, 1] + b * leaf_uv[mid, e, 1] + c * leaf_uv[high, e, 1]
                    if texture != looked_up or u != looked_u or v != looked_v:
                        offset_t = int(layout[texture, TEXTURE_OFFSET])
                        if texel_palette.shape[0] > 0 and texel_palette[offset_t] >= 0:
                            i00, i01, i10, i11, tx, ty = texel_corners(
                                offset_t, int(layout[texture, TEXTURE_WIDTH]), int(layout[texture, TEXTURE_HEIGHT]),
                                layout[texture, TEXTURE_NEAREST] > 0.0, u, v)
                            looked_o_d = bilinear(palette[texel_palette[i00], j], palette[texel_palette[i01], j],
                                                  palette[texel_palette[i10], j], palette[texel_palette[i11], j], tx, ty)
                        else:
                            texel_coefficients(layout, texels, texture, u, v, texel, 0)
                            looked_o_d = 0.0
                            for r in range(int(layout[texture, TEXTURE_RANK])):
                                looked_o_d += texel[0, r] * texture_basis[texture, r, j]
                        looked_up, looked_u, looked_v = texture, u, v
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


@jit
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


@jit
def _linear_prediction(leaves, n_leaves, low, high, j, emission, background, ambient_spd, light_spd, diffuse, layout, texels,
                       texture_basis, texel, texel_palette, palette, prediction):
    """_interpolated at j on the line through the paths at low and high alone (in ``prediction``, (1,) scratch): the
    midpoint check's prediction."""
    prediction[0] = 0.0
    _interpolated(leaves, n_leaves, low, -1, high, j, j + 1, emission, background, ambient_spd, light_spd, diffuse, layout,
                  texels, texture_basis, texel, texel_palette, palette, prediction, -j)
    return prediction[0]


@jit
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


@jit
def _sample_reflectance(m, texture, rank, texel, texture_basis, diffuse, sample, first, stop, reflectance, layout,
                        texel_palette, palette, u, v):
    """O_dλ of material m at entries first ≤ k < stop (samples sample[k]) into reflectance: where ``texture`` ≥ 0 its
    palette's reflectances blended at (u, v), or its basis spectra weighted by the coefficients texel[0] (texel_coefficients
    at (u, v)); else its diffuse spectrum."""
    if texture >= 0 and _has_palette(layout, texel_palette, texture):
        i00, i01, i10, i11, tx, ty = texel_corners(int(layout[texture, TEXTURE_OFFSET]), int(layout[texture, TEXTURE_WIDTH]),
                                                   int(layout[texture, TEXTURE_HEIGHT]), layout[texture, TEXTURE_NEAREST] > 0.0,
                                                   u, v)
        p00, p01, p10, p11 = texel_palette[i00], texel_palette[i01], texel_palette[i10], texel_palette[i11]
        for k in range(first, stop):
            s = sample[k]
            reflectance[k] = bilinear(palette[p00, s], palette[p01, s], palette[p10, s], palette[p11, s], tx, ty)
    elif texture >= 0:
        for k in range(first, stop):
            reflectance[k] = 0.0
        for j in range(rank):  # basis function by basis function: each one's samples lie together
            for k in range(first, stop):
                reflectance[k] += texel[0, j] * texture_basis[texture, j, sample[k]]
    else:
        for k in range(first, stop):
            reflectance[k] = diffuse[m, sample[k]]


@jit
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


@jit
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
def _push(stack_rays, stack_depth, stack_range, stack_weights, top, ox, oy, oz, dx, dy, dz, step, depth, first, stop, weights,
          scale, uniform):
    """Puts an entry on the stack with weights[first:stop] × scale, its ray started ``step`` past its surface
    (that length counts towards absorption); ``uniform``: the weights are all weights[first], which alone is kept
    (stack_range[top, 2] = 1). Returns the new top."""
    stack_rays[top, 0], stack_rays[top, 1], stack_rays[top, 2] = ox, oy, oz
    stack_rays[top, 3], stack_rays[top, 4], stack_rays[top, 5], stack_rays[top, 6] = dx, dy, dz, step
    stack_depth[top], stack_range[top, 0], stack_range[top, 1], stack_range[top, 2] = depth, first, stop, int(uniform)
    for k in range(first, first + 1 if uniform else stop):
        stack_weights[top, k] = weights[k] * scale
    return top + 1


@jit(inline=True)
def _fill(weights, first, stop):
    """weights[first:stop] all set to weights[first]: what a uniform entry stands for (_push)."""
    for k in range(first + 1, stop):
        weights[k] = weights[first]


@jit(inline=True)
def _sampled(per_sample, radiance, truncated, shared):
    """True, with the shared entries' radiance and truncated weights zeroed if none had been written to yet
    (``per_sample`` False: a pixel whose paths so far had scalar weights adds to scalar_out alone)."""
    if not per_sample:
        for k in range(shared):
            radiance[k], truncated[k] = 0.0, 0.0
    return True


@jit
def transport_pixels(scene, mesh, constants, sampling, maps, paths, terms, hero_samples, cdf, seed, pixel_offset, row_start,
                     row_stop, xyz_out, spectral_out, bound_out, worker, workers):
    """Rows [row_start, row_stop) of a recursive render: XYZ (N, 3), spectral bands (N, B; none for hero)
    and per pixel the truncation bound (N,), the largest over X, Y, Z of Σ w |c̄| radiance_cap over
    the branches not traced. Hero (hero_samples > 0) takes its samples per pixel as shade_hero does,
    each blending two neighbouring samples, with the policy paths' hero_policy at dispersive glass."""
    no_nodes = (np.empty(0, np.int64), np.empty(0), np.empty(0, np.int32), np.empty((0, 3)), np.empty((0, 3)),
                np.empty((0, 0, 3)), np.empty((0, 0)), np.empty((0, 0)), np.empty((0, 2)))
    _transport(scene, mesh, constants, sampling, maps, paths, terms, hero_samples, cdf, seed, pixel_offset, row_start, row_stop,
               xyz_out, spectral_out, bound_out, no_nodes, worker, workers, False)


@jit
def transport_nodes(scene, mesh, constants, sampling, maps, paths, terms, row_start, row_stop, xyz_out, spectral_out, bound_out,
                    nodes, worker, workers):
    """transport_pixels for factorized, whose path weights are scalars: the samples are its C output functionals
    (XYZ, then the bands), and each path node with a direct term is written to ``nodes`` (a
    spectral_phong.transport.PathNodes; up to its capacity) for the factorized kernel to shade, instead of
    being shaded here. Returns the nodes there were (more than the capacity: run again with room for them).
    ``workers`` must be 1: the nodes are numbered in the order they are met."""
    return _transport(scene, mesh, constants, sampling, maps, paths, terms, 0, np.empty(0), 0, 0, row_start, row_stop, xyz_out,
                      spectral_out, bound_out, nodes, worker, workers, True)


@jit(inline=True)
def _transport(scene, mesh, constants, sampling, maps, paths, terms, hero_samples, cdf, seed, pixel_offset, row_start, row_stop,
               xyz_out, spectral_out, bound_out, nodes, worker, workers, emit_nodes):
    """The body of transport_pixels and transport_nodes: the scratch arrays, allocated once for this worker's tasks
    (a pixel resets what it reads) and held here while _shade_task shades each task's pixels on them."""
    (camera, width, height, spheres, sphere_material, planes, plane_material, mesh_normals, mesh_material, mesh_shading,
     mesh_uv, light_vectors, light_directional, light_shadows) = borrowed(scene)
    vertices, triangles, order, node_min, node_max, child, leaf, edges = borrowed(mesh)
    coefficients, attenuation = borrowed(constants)
    (wavelengths, cmf_weights, diffuse, f0, ior_n, ior_k, light_spd, ambient_spd, band_centres, bands, band_scale,
     texture_basis) = borrowed(sampling)
    layout, texels = borrowed(maps)
    (materials, refraction_n, absorption, emission, background, radiance_cap, max_depth, min_weight, hero_policy,
     dispersion_stride, coarse_sample, coarse_cmf, emission_outputs, background_outputs, cap_outputs, texel_palette,
     palette) = borrowed(paths)
    xyz_out, spectral_out, bound_out = borrowed((xyz_out, spectral_out, bound_out))
    terms = borrowed(terms)
    (node_pixel, node_weight, node_material, node_normal, node_to_viewer, node_to_light, node_distance, node_visibility,
     node_uv) = borrowed(nodes)
    count = 0
    n_samples, n_lights = cmf_weights.shape[0], light_vectors.shape[0]
    hero = hero_samples > 0
    # adaptive: entries [0, n_coarse) are the coarse nodes coarse_sample of the shared paths, and a dispersive
    # refraction's 1 nm paths the entries n_coarse + i, i a 1 nm sample; see the marker below.
    adaptive = dispersion_stride > 0 and not hero
    n_coarse = coarse_sample.shape[0] if adaptive else 0
    n_fine = n_samples if adaptive else 0
    n_entries = 2 * hero_samples if hero else n_coarse + n_fine if adaptive else n_samples
    shared = n_coarse if adaptive else n_entries
    hero_scale = 1.0 / hero_samples if hero else 1.0
    keep_spectral = spectral_out.shape[1] > 0 and not hero
    # A path entry whose weight is one number over its samples shades its nodes through ``terms``: the sums over the
    # samples precomputed (its C outputs in scalar_out), not sample by sample.
    scalar_nodes = cap_outputs.shape[0] > 0 and not hero and not emit_nodes
    n_outputs = background_outputs.shape[0] if scalar_nodes else 0
    capacity = n_entries + 3 * max_depth + 8
    n_pixels = (row_stop - row_start) * width
    half_height, aspect = camera[CAMERA_HALF_HEIGHT], camera[CAMERA_ASPECT]
    x_step, y_step = 2.0 * half_height * aspect / width, 2.0 * half_height / height
    block = 16
    blocks = (n_pixels + block - 1) // block
    tasks = min(blocks, PARALLEL_TASKS)
    stack = np.empty(_STACK, dtype=np.int64)
    stack_rays = np.empty((capacity, 7))
    stack_depth = np.empty(capacity, dtype=np.int64)
    stack_range = np.empty((capacity, 3), dtype=np.int64)
    stack_weights = np.empty((capacity, n_entries))
    weights = np.empty(n_entries)
    reflected = np.empty(n_entries)
    transmitted = np.empty(n_entries)
    radiance = np.empty(n_entries)
    truncated = np.empty(n_entries)
    sample = np.arange(n_entries) if not hero else np.empty(n_entries, dtype=np.int64)
    for k in range(n_coarse):
        sample[k] = coarse_sample[k]
    for i in range(n_fine):
        sample[n_coarse + i] = i
    fine_signature = np.zeros(n_fine, dtype=np.int64)
    fine_exact = np.zeros(n_fine, dtype=np.bool_)
    fine_leaves = np.zeros(n_fine, dtype=np.int64)
    leaf_source, leaf_weight = np.zeros((n_fine, _LEAVES), dtype=np.int64), np.zeros((n_fine, _LEAVES))
    leaf_reflected, leaf_material = np.zeros((n_fine, _LEAVES)), np.zeros((n_fine, _LEAVES), dtype=np.int64)
    leaf_texture, leaf_uv = np.zeros((n_fine, _LEAVES), dtype=np.int64), np.zeros((n_fine, _LEAVES, 2))
    fine_truncated = np.zeros(n_fine)
    fine_value = np.zeros(n_fine)
    fine_parent = np.zeros(n_fine)
    intervals = np.empty((n_fine + 16, 3), dtype=np.int64)
    share = np.ones(n_entries)
    transmittance = np.empty(n_entries)
    reflectance = np.empty(n_entries)
    scalar_out = np.zeros(n_outputs)
    uv = np.zeros((1, 2))
    texel = np.zeros((1, max(texels.shape[1], 1)))
    prediction = np.zeros(1)
    scratch = (stack, stack_rays, stack_depth, stack_range, stack_weights, weights, reflected, transmitted, radiance,
               truncated, sample, fine_signature, fine_exact, fine_leaves, leaf_source, leaf_weight, leaf_reflected,
               leaf_material, leaf_texture, leaf_uv, fine_truncated, fine_value, fine_parent, intervals, share,
               transmittance, reflectance, scalar_out, uv, texel, prediction)
    setup = (n_samples, n_lights, hero, adaptive, n_coarse, n_fine, n_entries, shared, hero_scale, keep_spectral,
             scalar_nodes, n_outputs, n_pixels, half_height, aspect, x_step, y_step, block, blocks)
    for task in range(worker, tasks, workers):  # one set of scratch arrays for all this worker's tasks
        count = _shade_task(scene, mesh, constants, sampling, maps, paths, terms, hero_samples, cdf, seed, pixel_offset,
                            row_start, xyz_out, spectral_out, bound_out, nodes, emit_nodes, scratch, setup, task, tasks, count)
    return count


@jit
def _shade_task(scene, mesh, constants, sampling, maps, paths, terms, hero_samples, cdf, seed, pixel_offset, row_start, xyz_out,
                spectral_out, bound_out, nodes, emit_nodes, scratch, setup, task, tasks, count):
    """The pixels of task ``task`` of ``tasks`` of _transport (``setup`` its derived sizes), on the ``scratch`` arrays it
    holds while this runs; returns ``count`` plus the path nodes met. Not inlined, and every array borrowed here, so
    that calls to helpers kept out of line (which shortens the kernel's compile) count no references."""
    (camera, width, height, spheres, sphere_material, planes, plane_material, mesh_normals, mesh_material, mesh_shading,
     mesh_uv, light_vectors, light_directional, light_shadows) = borrowed(scene)
    vertices, triangles, order, node_min, node_max, child, leaf, edges = borrowed(mesh)
    coefficients, attenuation = borrowed(constants)
    (wavelengths, cmf_weights, diffuse, f0, ior_n, ior_k, light_spd, ambient_spd, band_centres, bands, band_scale,
     texture_basis) = borrowed(sampling)
    layout, texels = borrowed(maps)
    (materials, refraction_n, absorption, emission, background, radiance_cap, max_depth, min_weight, hero_policy,
     dispersion_stride, coarse_sample, coarse_cmf, emission_outputs, background_outputs, cap_outputs, texel_palette,
     palette) = borrowed(paths)
    xyz_out, spectral_out, bound_out = borrowed((xyz_out, spectral_out, bound_out))
    terms = borrowed(terms)
    (node_pixel, node_weight, node_material, node_normal, node_to_viewer, node_to_light, node_distance, node_visibility,
     node_uv) = borrowed(nodes)
    (n_samples, n_lights, hero, adaptive, n_coarse, n_fine, n_entries, shared, hero_scale, keep_spectral, scalar_nodes,
     n_outputs, n_pixels, half_height, aspect, x_step, y_step, block, blocks) = setup
    (stack, stack_rays, stack_depth, stack_range, stack_weights, weights, reflected, transmitted, radiance, truncated,
     sample, fine_signature, fine_exact, fine_leaves, leaf_source, leaf_weight, leaf_reflected, leaf_material, leaf_texture,
     leaf_uv, fine_truncated, fine_value, fine_parent, intervals, share, transmittance, reflectance, scalar_out, uv,
     texel, prediction) = borrowed(scratch)
    leaves = (leaf_source, leaf_weight, leaf_reflected, leaf_material, leaf_texture, leaf_uv)
    for b in range(task, blocks, tasks):
        for pixel in range(b * block, min((b + 1) * block, n_pixels)):
            row, column = row_start + pixel // width, pixel % width
            if hero:
                hero_u = _uniform(seed, pixel_offset + pixel)
                for j in range(hero_samples):
                    lower, t, pdf = hero_point(cdf, hero_u, j, hero_scale, n_samples)
                    sample[2 * j], share[2 * j] = lower, (1.0 - t) / pdf * hero_scale
                    sample[2 * j + 1], share[2 * j + 1] = lower + 1, t / pdf * hero_scale
            for k in range(1 if scalar_nodes else shared):
                weights[k] = 1.0
            if not scalar_nodes:
                for k in range(shared):
                    radiance[k], truncated[k] = 0.0, 0.0
            for c in range(n_outputs):
                scalar_out[c] = 0.0
            split_used, per_sample, truncated_scalar = False, not scalar_nodes, 0.0
            current, next_fine, previous, n_intervals = -1, 0, -1, 0
            signature, n_leaves, interpolable, truncated_before, radiance_before = 0, 0, True, 0.0, 0.0
            split_x = split_y = split_z = split_dx = split_dy = split_dz = split_nx = split_ny = split_nz = 0.0
            split_gx = split_gy = split_gz = split_cos = split_lift = split_k_t = 0.0
            split_material, split_depth, split_leaving = 0, 0, False
            ox, oy, oz, dx, dy, dz = _ray(camera, (column + 0.5) * x_step - half_height * aspect,
                                          half_height - (row + 0.5) * y_step)
            top = _push(stack_rays, stack_depth, stack_range, stack_weights, 0, ox, oy, oz, dx, dy, dz, 0.0, 0, 0, shared,
                        weights, 1.0, scalar_nodes)
            while top > 0:
                top -= 1
                if stack_depth[top] < 0:
                    # An adaptive split's marker: the 1 nm path above it is done; record it, and start the next.
                    # The paths at every dispersion_stride-th sample come first. Then each interval between two
                    # traced samples whose paths met the same surfaces in the same order (signature) and the
                    # same shadows is checked at its midpoint: where the recorded terms interpolated linearly
                    # predict the traced radiance there to _MIDPOINT_TOLERANCE, and its texture landings lie on
                    # the chord (_on_chord), the interval is interpolated by the parabola through the three;
                    # otherwise both halves are bisected, down to neighbouring samples.
                    if current >= 0:
                        fine_signature[current], fine_leaves[current] = signature, n_leaves
                        fine_exact[current] = not interpolable
                        fine_truncated[current] = truncated[n_coarse + current] - truncated_before
                        fine_value[current] = radiance[n_coarse + current] - radiance_before
                        current = -1
                    while current < 0:
                        if next_fine < n_fine:
                            i = next_fine
                            next_fine = n_fine if i == n_fine - 1 else min(i + dispersion_stride, n_fine - 1)
                            if previous >= 0:
                                intervals[n_intervals, 0], intervals[n_intervals, 1], intervals[n_intervals, 2] = \
                                    previous, i, _UNCHECKED
                                n_intervals += 1
                            previous = i
                        else:
                            if n_intervals == 0:
                                break
                            n_intervals -= 1
                            low, high, state = intervals[n_intervals, 0], intervals[n_intervals, 1], intervals[n_intervals, 2]
                            if high - low < 2:
                                continue
                            i = (low + high) // 2
                            alike = not fine_exact[low] and not fine_exact[high] and fine_signature[low] == fine_signature[high] \
                                and fine_leaves[low] == fine_leaves[high]
                            if state == _VERIFIED:
                                _interpolate_interval(leaves, fine_leaves[low], low, i, high, radiance, truncated, n_coarse,
                                                      fine_truncated, emission, background, ambient_spd, light_spd, diffuse,
                                                      layout, texels, texture_basis, texel, texel_palette, palette)
                                continue
                            if state == _CHECKED:
                                verified = alike and not fine_exact[i] and fine_signature[i] == fine_signature[low] \
                                    and fine_leaves[i] == fine_leaves[low] and _on_chord(leaves, fine_leaves[low], low, i,
                                                                                         high, layout)
                                if verified:
                                    predicted = _linear_prediction(leaves, fine_leaves[low], low, high, i, emission,
                                                                   background, ambient_spd, light_spd, diffuse, layout,
                                                                   texels, texture_basis, texel, texel_palette, palette,
                                                                   prediction)
                                    verified = abs(fine_value[i] - predicted) <= _MIDPOINT_TOLERANCE * max(
                                        abs(fine_value[low]), abs(fine_value[high]), abs(fine_value[i]))
                                if verified:
                                    intervals[n_intervals, 2] = _VERIFIED
                                    n_intervals += 1
                                else:
                                    intervals[n_intervals, 0], intervals[n_intervals, 1] = low, i
                                    intervals[n_intervals, 2] = _UNCHECKED
                                    intervals[n_intervals + 1, 0], intervals[n_intervals + 1, 1] = i, high
                                    intervals[n_intervals + 1, 2] = _UNCHECKED
                                    n_intervals += 2
                                continue
                            if alike:
                                intervals[n_intervals, 0], intervals[n_intervals, 1], intervals[n_intervals, 2] = \
                                    low, high, _CHECKED
                                n_intervals += 1
                            else:
                                intervals[n_intervals, 0], intervals[n_intervals, 1], intervals[n_intervals, 2] = \
                                    low, i, _UNCHECKED
                                intervals[n_intervals + 1, 0], intervals[n_intervals + 1, 1] = i, high
                                intervals[n_intervals + 1, 2] = _UNCHECKED
                                n_intervals += 2
                        n = refraction_n[split_material, i]
                        eta = n if split_leaving else 1.0 / n
                        f, _ = dielectric_fresnel(split_cos, eta)
                        weight = fine_parent[i] * split_k_t * (1.0 - f)
                        fine_leaves[i], fine_truncated[i], fine_exact[i], fine_value[i] = 0, 0.0, False, 0.0
                        if weight <= 0.0:  # total internal reflection at this λ
                            fine_signature[i] = 1
                            continue
                        if weight < min_weight:
                            fine_signature[i], fine_truncated[i] = 2, weight
                            truncated[n_coarse + i] += weight
                            continue
                        ex, ey, ez = refracted(split_dx, split_dy, split_dz, split_nx, split_ny, split_nz, split_cos, eta)
                        step = _leave(ex, ey, ez, split_gx, split_gy, split_gz, split_lift)
                        stack_depth[top] = -1
                        weights[n_coarse + i] = weight
                        top = _push(stack_rays, stack_depth, stack_range, stack_weights, top + 1, split_x + step * ex,
                                    split_y + step * ey, split_z + step * ez, ex, ey, ez, step, split_depth, n_coarse + i,
                                    n_coarse + i + 1, weights, 1.0, False)
                        current, signature, n_leaves, interpolable = i, 17, 0, True
                        truncated_before, radiance_before = truncated[n_coarse + i], radiance[n_coarse + i]
                    continue
                ox, oy, oz = stack_rays[top, 0], stack_rays[top, 1], stack_rays[top, 2]
                dx, dy, dz, started = stack_rays[top, 3], stack_rays[top, 4], stack_rays[top, 5], stack_rays[top, 6]
                depth, first, stop = stack_depth[top], stack_range[top, 0], stack_range[top, 1]
                uniform = stack_range[top, 2] > 0  # weights[first] alone is set: _fill before a loop over samples
                for k in range(first, first + 1 if uniform else stop):
                    weights[k] = stack_weights[top, k]
                t, kind, index, u, v = nearest_hit(ox, oy, oz, dx, dy, dz, math.inf, spheres, planes, edges, order,
                                                   node_min, node_max, child, leaf, stack)
                fine = adaptive and first >= n_coarse  # on one of an adaptive split's 1 nm paths
                if fine:
                    signature = signature * _SIGNATURE_PRIME + (kind + 2) * 65537 + index + 1
                scalar = scalar_nodes and stop - first > 1 and (uniform or _single_weight(weights, first, stop))
                if not scalar:
                    per_sample = _sampled(per_sample, radiance, truncated, shared)
                if kind == MISS:
                    if scalar:
                        for c in range(n_outputs):
                            scalar_out[c] += weights[first] * background_outputs[c]
                    else:
                        for k in range(first, stop):
                            radiance[k] += weights[k] * background[sample[k]]
                    if fine:
                        n_leaves, interpolable = _leaf(leaves, current, n_leaves, interpolable, _BACKGROUND, weights[first],
                                                       0.0, -1, -1, 0.0, 0.0)
                    continue
                px, py, pz = ox + t * dx, oy + t * dy, oz + t * dz
                gx, gy, gz, nx, ny, nz, m = hit_frame(kind, index, u, v, px, py, pz, spheres, sphere_material, planes,
                                                      plane_material, vertices, triangles, mesh_normals, mesh_material,
                                                      mesh_shading, mesh_uv, uv)
                leaving = gx * dx + gy * dy + gz * dz > 0.0
                if leaving:  # from here on g and n face the ray
                    gx, gy, gz, nx, ny, nz = -gx, -gy, -gz, -nx, -ny, -nz
                if nx * gx + ny * gy + nz * gz <= 0.0:
                    nx, ny, nz = gx, gy, gz
                if leaving and materials[m, PATH_ABSORBING] > 0.0:
                    if uniform:
                        _fill(weights, first, stop)
                        uniform = False
                    for k in range(first, stop):
                        weights[k] *= math.exp(-absorption[m, sample[k]] * (t + started))
                    if scalar and not _single_weight(weights, first, stop):
                        scalar, per_sample = False, _sampled(per_sample, radiance, truncated, shared)
                dispersive = materials[m, PATH_DISPERSIVE] > 0.0
                if hero and dispersive and hero_policy == HERO_DROP_ON_HIT and stop - first > 2:
                    # pbrt-v4's policy: the hero's two samples alone go on, carrying the whole estimate.
                    for k in range(2, stop):
                        weights[k] = 0.0
                    weights[0] *= hero_samples
                    weights[1] *= hero_samples
                    stop = 2
                if materials[m, PATH_EMISSIVE] > 0.0:
                    if scalar:
                        for c in range(n_outputs):
                            scalar_out[c] += weights[first] * emission_outputs[m, c]
                    else:
                        for k in range(first, stop):
                            radiance[k] += weights[k] * emission[m, sample[k]]
                    if fine:
                        n_leaves, interpolable = _leaf(leaves, current, n_leaves, interpolable, m, weights[first], 0.0, -1,
                                                       -1, 0.0, 0.0)
                if materials[m, PATH_LOCAL] > 0.0 and emit_nodes:
                    if count < node_pixel.shape[0]:
                        node_pixel[count], node_weight[count], node_material[count] = pixel, weights[first], m
                        node_normal[count, 0], node_normal[count, 1], node_normal[count, 2] = nx, ny, nz
                        node_to_viewer[count, 0], node_to_viewer[count, 1], node_to_viewer[count, 2] = -dx, -dy, -dz
                        node_uv[count, 0], node_uv[count, 1] = uv[0, 0], uv[0, 1]
                        lift = _shadow_lift(px, py, pz)
                        sx, sy, sz = px + lift * gx, py + lift * gy, pz + lift * gz
                        for p in range(n_lights):
                            lx, ly, lz, distance = _to_light(light_vectors, light_directional, p, px, py, pz)
                            node_to_light[count, p, 0], node_to_light[count, p, 1], node_to_light[count, p, 2] = lx, ly, lz
                            node_distance[count, p] = distance
                            visible = 0.0
                            if nx * lx + ny * ly + nz * lz > 0.0 and gx * lx + gy * ly + gz * lz > 0.0:
                                visible = 1.0
                                if light_shadows[p]:
                                    status = shadow_transmittance(sx, sy, sz, lx, ly, lz, distance, first, first + 1, sample,
                                                                  materials, refraction_n, absorption, spheres, sphere_material,
                                                                  planes, plane_material, vertices, triangles, edges, order,
                                                                  node_min, node_max, child, leaf, mesh_material, stack, transmittance)
                                    visible = 0.0 if status == 0 else (transmittance[first] if status == 2 else 1.0)
                            node_visibility[count, p] = visible
                    count += 1
                elif materials[m, PATH_LOCAL] > 0.0:
                    texture, rank = int(coefficients[m, TEXTURE]), 0
                    if texture >= 0:
                        if fine and kind == _SPHERE and spheres[index, SPHERE_REPEAT] > 0.0:  # u wraps at its seam:
                            # interpolate within a quarter turn
                            signature = signature * _SIGNATURE_PRIME + int(4.0 * uv[0, 0] / spheres[index, SPHERE_REPEAT])
                        rank = int(layout[texture, TEXTURE_RANK])
                        if scalar or not _has_palette(layout, texel_palette, texture):  # the coefficients are read
                            texel_coefficients(layout, texels, texture, uv[0, 0], uv[0, 1], texel, 0)
                    sampled_reflectance = not scalar
                    if sampled_reflectance:
                        _sample_reflectance(m, texture, rank, texel, texture_basis, diffuse, sample, first, stop, reflectance,
                                            layout, texel_palette, palette, uv[0, 0], uv[0, 1])
                    k_a, k_d, k_s, shininess = coefficients[m, K_A], coefficients[m, K_D], coefficients[m, K_S], \
                        coefficients[m, SHININESS]
                    mode = int(coefficients[m, SPECULAR_MODE])
                    body_fresnel = coefficients[m, DIFFUSE_FRESNEL] > 0.0
                    normalized = coefficients[m, LOBE_MODEL] == MODEL_NORMALIZED
                    if scalar:
                        if k_a > 0.0:
                            _scalar_ambient(terms, m, texture, rank, texel, weights[first] * k_a, scalar_out)
                    else:
                        for k in range(first, stop):
                            radiance[k] += weights[k] * k_a * ambient_spd[sample[k]] * reflectance[k]
                    if fine:
                        n_leaves, interpolable = _leaf(leaves, current, n_leaves, interpolable, _AMBIENT, 0.0,
                                                       weights[first] * k_a, m, texture, uv[0, 0], uv[0, 1])
                    lift = _shadow_lift(px, py, pz)
                    sx, sy, sz = px + lift * gx, py + lift * gy, pz + lift * gz
                    for p in range(n_lights):
                        lx, ly, lz, distance = _to_light(light_vectors, light_directional, p, px, py, pz)
                        n_dot_l = nx * lx + ny * ly + nz * lz
                        if n_dot_l <= 0.0 or gx * lx + gy * ly + gz * lz <= 0.0:
                            continue
                        status = 1
                        if light_shadows[p]:
                            status = shadow_transmittance(sx, sy, sz, lx, ly, lz, distance, first, stop, sample, materials,
                                                          refraction_n, absorption, spheres, sphere_material, planes,
                                                          plane_material, vertices, triangles, edges, order, node_min,
                                                          node_max, child, leaf, mesh_material, stack, transmittance)
                            if status == 0:
                                continue
                        if fine:
                            signature = signature * _SIGNATURE_PRIME + status
                        scale = attenuation_factor(int(attenuation[p, ATTENUATION_MODEL]), attenuation[p, ATTENUATION_C1],
                                                   attenuation[p, ATTENUATION_C2], attenuation[p, ATTENUATION_C3], distance)
                        lobe = 0.0
                        if k_s > 0.0:  # without a lobe, no pow to pay for
                            rx, ry, rz = 2.0 * n_dot_l * nx - lx, 2.0 * n_dot_l * ny - ly, 2.0 * n_dot_l * nz - lz
                            lobe = max(-(rx * dx + ry * dy + rz * dz), 0.0) ** shininess
                            if normalized:
                                lobe *= n_dot_l * (shininess + 2.0) * 0.5
                        body_weight, lobe_weight = scale * k_d * n_dot_l, scale * k_s * lobe
                        if scalar and status == 1 and mode != SPECULAR_EXACT:
                            _scalar_light(terms, m, p, texture, rank, texel, weights[first] * body_weight,
                                          weights[first] * lobe_weight, n_dot_l, mode == SPECULAR_SCHLICK, body_fresnel,
                                          scalar_out)
                            continue
                        if not sampled_reflectance:  # a scalar path's filtered shadow or exact Fresnel: sampled
                            _sample_reflectance(m, texture, rank, texel, texture_basis, diffuse, sample, first, stop,
                                                reflectance, layout, texel_palette, palette, uv[0, 0], uv[0, 1])
                            sampled_reflectance, per_sample = True, _sampled(per_sample, radiance, truncated, shared)
                        if uniform:
                            _fill(weights, first, stop)
                            uniform = False
                        for k in range(first, stop):
                            wl = sample[k]
                            f = 1.0
                            if mode != SPECULAR_CONSTANT:
                                f = fresnel_schlick(n_dot_l, f0[m, wl]) if mode == SPECULAR_SCHLICK else \
                                    fresnel_exact(n_dot_l, ior_n[m, wl], ior_k[m, wl])
                            body = 1.0 - f if body_fresnel else 1.0
                            term = light_spd[p, wl] * (body_weight * reflectance[k] * body + lobe_weight * f)
                            if status == 2:
                                term *= transmittance[k]
                            radiance[k] += weights[k] * term
                        if fine:  # one sample, whose f and body the loop left: what multiplies light p's spectrum
                            through = weights[first] * (transmittance[first] if status == 2 else 1.0)
                            n_leaves, interpolable = _leaf(leaves, current, n_leaves, interpolable, _LIGHT - p,
                                                           through * lobe_weight * f, through * body_weight * body, m, texture,
                                                           uv[0, 0], uv[0, 1])
                k_r, k_t = materials[m, PATH_K_R], materials[m, PATH_K_T]
                if k_r == 0.0 and k_t == 0.0:
                    continue
                cos_v = min(max(-(nx * dx + ny * dy + nz * dz), 0.0), 1.0)
                mirror_mode = int(coefficients[m, SPECULAR_MODE])
                largest_reflected, largest_transmitted = 0.0, 0.0
                same_split = not dispersive and (k_r == 0.0 or mirror_mode == SPECULAR_CONSTANT)  # one W_r, F for all
                w_r, f = 1.0, 0.0
                if same_split and k_t > 0.0:
                    n = refraction_n[m, sample[first]]
                    f, _ = dielectric_fresnel(cos_v, n if leaving else 1.0 / n)
                if uniform and not same_split:
                    _fill(weights, first, stop)
                    uniform = False
                for k in range(first, first + 1 if uniform else stop):  # a uniform entry splits alike at every sample
                    wl = sample[k]
                    if k_r > 0.0 and mirror_mode != SPECULAR_CONSTANT:
                        w_r = fresnel_schlick(cos_v, f0[m, wl]) if mirror_mode == SPECULAR_SCHLICK else \
                            fresnel_exact(cos_v, ior_n[m, wl], ior_k[m, wl])
                    if k_t > 0.0 and not same_split:
                        n = refraction_n[m, wl]
                        f, _ = dielectric_fresnel(cos_v, n if leaving else 1.0 / n)
                    reflected[k] = weights[k] * (k_r * w_r + k_t * f)
                    transmitted[k] = weights[k] * k_t * (1.0 - f)
                    largest_reflected = max(largest_reflected, reflected[k])
                    largest_transmitted = max(largest_transmitted, transmitted[k])
                lift = _shadow_lift(px, py, pz)
                if largest_reflected > 0.0:
                    if depth < max_depth and largest_reflected >= min_weight:
                        rx, ry, rz = dx + 2.0 * cos_v * nx, dy + 2.0 * cos_v * ny, dz + 2.0 * cos_v * nz
                        length = math.sqrt(rx * rx + ry * ry + rz * rz)
                        rx, ry, rz = rx / length, ry / length, rz / length
                        step = _leave(rx, ry, rz, gx, gy, gz, lift)
                        top = _push(stack_rays, stack_depth, stack_range, stack_weights, top, px + step * rx,
                                    py + step * ry, pz + step * rz, rx, ry, rz, step, depth + 1, first, stop, reflected, 1.0,
                                    uniform)
                    elif scalar and (uniform or _single_weight(reflected, first, stop)):
                        truncated_scalar += reflected[first]
                    else:
                        per_sample = _sampled(per_sample, radiance, truncated, shared)
                        for k in range(first, stop):
                            truncated[k] += reflected[k]
                if largest_transmitted > 0.0:
                    if depth < max_depth and largest_transmitted >= min_weight and adaptive and dispersive and not fine:
                        # The 1 nm paths of this refraction, traced one at a time above a marker entry (depth -1),
                        # start from the shared weights interpolated linearly between the coarse nodes.
                        split_x, split_y, split_z, split_dx, split_dy, split_dz = px, py, pz, dx, dy, dz
                        split_nx, split_ny, split_nz, split_gx, split_gy, split_gz = nx, ny, nz, gx, gy, gz
                        split_cos, split_lift, split_k_t = cos_v, lift, k_t
                        split_material, split_depth, split_leaving = m, depth + 1, leaving
                        for k in range(n_coarse - 1):
                            low, high = coarse_sample[k], coarse_sample[k + 1]
                            for i in range(low, high + 1):
                                fine_parent[i] = weights[k] + (i - low) / (high - low) * (weights[k + 1] - weights[k])
                        if not split_used:
                            for k in range(n_coarse, n_entries):
                                radiance[k], truncated[k] = 0.0, 0.0
                            split_used, per_sample = True, _sampled(per_sample, radiance, truncated, shared)
                        current, next_fine, previous, n_intervals = -1, 0, -1, 0
                        stack_depth[top] = -1
                        top += 1
                    elif depth < max_depth and largest_transmitted >= min_weight:
                        split = dispersive and stop - first > 1
                        last = stop
                        scale = 1.0
                        if split and hero and hero_policy == HERO_DROP_ON_REFRACTION:
                            last, scale = 2, float(hero_samples)  # the hero's two samples carry the refracted estimate
                        for k in range(first, last if split else first + 1):
                            if transmitted[k] == 0.0:
                                continue
                            n = refraction_n[m, sample[k]]
                            ex, ey, ez = refracted(dx, dy, dz, nx, ny, nz, cos_v, n if leaving else 1.0 / n)
                            step = _leave(ex, ey, ez, gx, gy, gz, lift)
                            top = _push(stack_rays, stack_depth, stack_range, stack_weights, top, px + step * ex,
                                        py + step * ey, pz + step * ez, ex, ey, ez, step, depth + 1, k if split else first,
                                        k + 1 if split else stop, transmitted, scale, uniform)
                    elif scalar and (uniform or _single_weight(transmitted, first, stop)):
                        truncated_scalar += transmitted[first]
                    else:
                        per_sample = _sampled(per_sample, radiance, truncated, shared)
                        for k in range(first, stop):
                            truncated[k] += transmitted[k]
            x = y = z = 0.0
            bx = by = bz = 0.0
            if adaptive and per_sample:
                for k in range(n_coarse):
                    x += radiance[k] * coarse_cmf[k, 0]
                    y += radiance[k] * coarse_cmf[k, 1]
                    z += radiance[k] * coarse_cmf[k, 2]
                    if truncated[k] > 0.0:
                        cap = truncated[k] * radiance_cap[sample[k]]
                        bx += cap * abs(coarse_cmf[k, 0])
                        by += cap * abs(coarse_cmf[k, 1])
                        bz += cap * abs(coarse_cmf[k, 2])
            for k in range(n_entries if (adaptive and not split_used) or not per_sample else n_coarse, n_entries):
                wl = sample[k]
                contribution = radiance[k] * share[k]
                x += contribution * cmf_weights[wl, 0]
                y += contribution * cmf_weights[wl, 1]
                z += contribution * cmf_weights[wl, 2]
                if truncated[k] > 0.0:
                    cap = truncated[k] * share[k] * radiance_cap[wl]
                    bx += cap * abs(cmf_weights[wl, 0])
                    by += cap * abs(cmf_weights[wl, 1])
                    bz += cap * abs(cmf_weights[wl, 2])
            if scalar_nodes:
                x, y, z = x + scalar_out[0], y + scalar_out[1], z + scalar_out[2]
                if truncated_scalar > 0.0:
                    bx += truncated_scalar * cap_outputs[0]
                    by += truncated_scalar * cap_outputs[1]
                    bz += truncated_scalar * cap_outputs[2]
            xyz_out[pixel, 0], xyz_out[pixel, 1], xyz_out[pixel, 2] = x, y, z
            bound_out[pixel] = max(bx, by, bz)
            if keep_spectral:
                for c in range(spectral_out.shape[1]):
                    spectral_out[pixel, c] = scalar_out[3 + c] if scalar_nodes else 0.0
                if adaptive and per_sample:
                    # the coarse nodes' hats on the 1 nm samples, plus the split's 1 nm paths
                    for k in range(n_coarse - 1):
                        low, high = coarse_sample[k], coarse_sample[k + 1]
                        for i in range(low, high + 1 if k == n_coarse - 2 else high):
                            value = radiance[k] + (i - low) / (high - low) * (radiance[k + 1] - radiance[k])
                            if split_used:
                                value += radiance[n_coarse + i]
                            if bands[i] >= 0:
                                spectral_out[pixel, bands[i]] += value * band_scale[bands[i]]
                elif per_sample:
                    for k in range(n_entries):
                        if bands[k] >= 0:
                            spectral_out[pixel, bands[k]] += radiance[k] * band_scale[bands[k]]
    return count
