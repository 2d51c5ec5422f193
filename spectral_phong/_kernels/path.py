"""Spectral path tracing: global illumination, every surface lighting every other (render.indirect = "path").

Values are π × radiance relative to the white, as everywhere (docs/equation.md, "Global illumination"): an
emitter of emission E shows E, a Lambertian k_d O_d under irradiance E shows k_d O_d E. A path carries K channels,
each a spectral sample of the method (all of a SpectralSampling's, or hero's k wavelengths drawn per path), and one
direction for all of them. Its estimate of a pixel's value per channel is

    L = Σ_vertices β [E + Σ_lights π f I_p f_att cos θ T + Σ_emitters w_l f E cos θ_x / p_l + w_b E at a BRDF hit]

with β the path throughput (f cos θ / p of each bounce, the delta lobes' weights, e^(−σ d) inside a dielectric,
divided by Russian roulette's survival), f the normalised Phong BRDF k_d O_dλ/π (× (1 − F) where the body is
Fresnel-weighted) + W(θ, λ)(n + 2)/(2π) cos^n α [LafortuneWillems1994], and w_l, w_b the power-heuristic weights of
emitter and BRDF sampling [Veach1997] §9.2 with the emitter's render.light_samples counted in. Spheres are sampled by
the cone they subtend (by area from inside), meshes by area [PharrJakobHumphreys2023] §12.2; a sphere emits on both
sides, a mesh on the side its triangles' winding faces (outward for a closed mesh). An escaping ray sees the
background, and after a diffuse or glossy bounce the ambient environment as well. Russian roulette after
min_bounces survives with the largest channel throughput; max_bounces caps a path.

Random numbers come from (seed, pixel, path, counter) alone (_uniform), so any split of the image into bands and
tasks renders each pixel alike. Per pixel, the kernel writes the mean of its paths' XYZ, their standard error and
the mean radiance per spectral band.

Inputs: ``scene``, ``mesh`` as the other kernels' (geometry.TraceScene, MeshArrays); ``constants`` the
ShadingConstants; ``sampling`` a SpectralSampling; ``paths`` the recursion's PathConstants (material rows PATH_*,
n_λ, σ_λ, E_λ, B_λ); ``tracing`` a spectral_phong.methods.path.PathTracing (the lobe probabilities and
limits); ``hero_cdf`` hero's cumulative density over the samples (empty: every sample on every path).
"""

import math
from typing import NamedTuple

import numpy as np

from .._jit import PARALLEL_TASKS, borrowed, jit
from .bvh import _STACK, any_triangle
from .emitters import EMITTER_SHRINK, around, emitter_pdf_at, hit_emitter, sample_emitter
from .fresnel import fresnel_exact, fresnel_schlick
from .geometry import (
    _SPHERE,
    CAMERA_ASPECT,
    CAMERA_HALF_HEIGHT,
    MISS,
    SPHERE_CENTRE,
    SPHERE_RADIUS,
    _plane_t,
    _ray,
    _shadow_lift,
    _sphere_t,
)
from .phong import (
    ATTENUATION_C1,
    ATTENUATION_C2,
    ATTENUATION_C3,
    ATTENUATION_MODEL,
    DIFFUSE_FRESNEL,
    K_D,
    K_S,
    SHININESS,
    SPECULAR_CONSTANT,
    SPECULAR_EXACT,
    SPECULAR_MODE,
    SPECULAR_SCHLICK,
    _uniform,
    attenuation_factor,
)
from .transport import (
    PATH_EMISSIVE,
    PATH_K_R,
    PATH_K_T,
    SHADOW_BLOCKED,
    SHADOW_CLEAR,
    SHADOW_FILTERED,
    _to_light,
    dielectric_fresnel,
    hit_frame,
    nearest_hit,
    refracted,
    shadow_transmittance,
)

# Columns of a material's lobe row: the probability of continuing by each lobe (they sum to 1, or all 0 for a
# surface that reflects nothing), and whether the material's body term is weighted by 1 − F.
LOBE_DIFFUSE, LOBE_SPECULAR, LOBE_MIRROR, LOBE_TRANSMIT = range(4)
LOBE_COLUMNS = 4
# The draws a path may take per bounce: at most this many before the next bounce's are reached.
_DRAWS_FIXED = 8  # the lobe, its two directions, Russian roulette, spare
_PIXEL_BLOCK = 4  # pixels dealt to a task at a time: a path-traced pixel is heavy, small blocks balance the threads
_INV_PI = 1.0 / math.pi


class Channels(NamedTuple):
    """The spectra a path's channels read, indexed [..., k] by channel: diffuse O_dλ, f0, ior_n, ior_k (M, K), light
    I_pλ (P, K), ambient I_aλ (K,), emission E_λ (M, K), background B_λ (K,), absorption σ_λ (M, K). A sampling's own
    arrays where every path carries all its samples; hero's gathered per path at the wavelengths it drew."""

    diffuse: np.ndarray
    f0: np.ndarray
    ior_n: np.ndarray
    ior_k: np.ndarray
    light: np.ndarray
    ambient: np.ndarray
    emission: np.ndarray
    background: np.ndarray
    absorption: np.ndarray


class PathScratch(NamedTuple):
    """A worker's arrays: bvh (_STACK,) the BVH walk's stack; per channel k < K: sample (its spectral sample),
    xyz (K, 3) its XYZ weights on this path, throughput, value (the path's), pixel_value (the pixel's sum),
    transmittance (a filtered shadow's), brdf (f at one direction); path_xyz (2, 3) the pixel's sums of its paths'
    XYZ and of their squares; uv (1, 3) a hit's texture coordinates (hit_frame writes them; path mode reads none)."""

    bvh: np.ndarray
    sample: np.ndarray
    xyz: np.ndarray
    throughput: np.ndarray
    value: np.ndarray
    pixel_value: np.ndarray
    transmittance: np.ndarray
    brdf: np.ndarray
    path_xyz: np.ndarray
    uv: np.ndarray


@jit(inline=True)
def _lobe_weight(mode, k_s, cos_i, f0, ior_n, ior_k):
    """W(θ, λ): k_s, or k_s times F of Schlick or of the exact complex index."""
    if mode == SPECULAR_SCHLICK:
        return k_s * fresnel_schlick(cos_i, f0)
    if mode == SPECULAR_EXACT:
        return k_s * fresnel_exact(cos_i, ior_n, ior_k)
    return k_s


@jit(inline=True)
def _lobe(n, nx, ny, nz, vx, vy, vz, lx, ly, lz, cos_l):
    """The normalised Phong lobe (n + 2)/(2π) cos^n α, α between v and the mirror of l about n."""
    cos_alpha = max((2.0 * cos_l * nx - lx) * vx + (2.0 * cos_l * ny - ly) * vy + (2.0 * cos_l * nz - lz) * vz, 0.0)
    return (n + 2.0) * 0.5 * _INV_PI * cos_alpha ** n


@jit(inline=True)
def _plain(coefficients, m):
    """Whether f = k_d O_dλ/π + k_s lobe: W is the constant k_s and the body is not Fresnel-weighted."""
    return int(coefficients[m, SPECULAR_MODE]) == SPECULAR_CONSTANT and not coefficients[m, DIFFUSE_FRESNEL] > 0.0


@jit(inline=True)
def _brdf(constants, channels, scratch, m, n_channels, nx, ny, nz, vx, vy, vz, lx, ly, lz):
    """scratch.brdf[k] = f(l, v) per channel of material m at shading normal n (v towards the viewer, l towards the
    light); returns cos θ_l = n·l (f is 0 where l or v is below the surface)."""
    coefficients, attenuation = constants
    diffuse, f0, ior_n, ior_k, light, ambient, emission, background, absorption = channels
    brdf = scratch.brdf
    cos_l = nx * lx + ny * ly + nz * lz
    cos_v = nx * vx + ny * vy + nz * vz
    if cos_l <= 0.0 or cos_v <= 0.0:
        for k in range(n_channels):
            brdf[k] = 0.0
        return cos_l
    k_d, k_s = coefficients[m, K_D], coefficients[m, K_S]
    mode, body_fresnel = int(coefficients[m, SPECULAR_MODE]), coefficients[m, DIFFUSE_FRESNEL] > 0.0
    lobe = _lobe(coefficients[m, SHININESS], nx, ny, nz, vx, vy, vz, lx, ly, lz, cos_l) if k_s > 0.0 else 0.0
    plain = _plain(coefficients, m)
    if plain:
        for k in range(n_channels):
            brdf[k] = k_d * diffuse[m, k] * _INV_PI + k_s * lobe
        return cos_l
    for k in range(n_channels):
        f = _lobe_weight(mode, 1.0, cos_l, f0[m, k], ior_n[m, k], ior_k[m, k])
        body = 1.0 - f if body_fresnel else 1.0
        brdf[k] = k_d * diffuse[m, k] * _INV_PI * body + k_s * f * lobe
    return cos_l


@jit(inline=True)
def _continuous_pdf(lobes, constants, m, nx, ny, nz, vx, vy, vz, lx, ly, lz):
    """Density per solid angle of the BRDF sampling of material m at l: cosine-weighted diffuse and the Phong
    lobe about the mirror of v (cosine-weighted too where n = 0: the lobe is then constant, 0⁰ = 1 as in the local
    model), each by its lobe probability."""
    coefficients, attenuation = constants
    cos_l = nx * lx + ny * ly + nz * lz
    if cos_l <= 0.0:
        return 0.0
    pdf = lobes[m, LOBE_DIFFUSE] * cos_l * _INV_PI
    if lobes[m, LOBE_SPECULAR] > 0.0 and coefficients[m, SHININESS] == 0.0:  # cos^0 α = 1 on the whole hemisphere
        pdf += lobes[m, LOBE_SPECULAR] * cos_l * _INV_PI
    elif lobes[m, LOBE_SPECULAR] > 0.0:
        n = coefficients[m, SHININESS]
        cos_v = nx * vx + ny * vy + nz * vz
        cos_alpha = max((2.0 * cos_v * nx - vx) * lx + (2.0 * cos_v * ny - vy) * ly + (2.0 * cos_v * nz - vz) * lz, 0.0)
        pdf += lobes[m, LOBE_SPECULAR] * (n + 1.0) * 0.5 * _INV_PI * cos_alpha ** n
    return pdf


@jit(inline=True)
def _power_heuristic(a, b):
    """a² / (a² + b²) [Veach1997] (9.13), as 1 / (1 + (b/a)²) so that large densities do not overflow; 1 where b
    is never drawn."""
    if b <= 0.0:
        return 1.0
    if a <= 0.0:
        return 0.0
    ratio = b / a
    return 1.0 / (1.0 + ratio * ratio)


@jit(inline=True)
def _blocked(ox, oy, oz, dx, dy, dz, reach, scene, mesh, stack):
    """Whether any surface lies on the ray before ``reach``: an emitter's shadow ray, which any hit ends."""
    (camera, width, height, spheres, sphere_material, planes, plane_material, mesh_normals, mesh_material, mesh_shading,
     mesh_uv, light_vectors, light_directional, light_shadows) = scene
    vertices, triangles, order, node_min, node_max, child, leaf, edges = mesh
    for s in range(spheres.shape[0]):
        if _sphere_t(ox, oy, oz, dx, dy, dz, spheres[s, SPHERE_CENTRE], spheres[s, SPHERE_CENTRE + 1],
                     spheres[s, SPHERE_CENTRE + 2], spheres[s, SPHERE_RADIUS], 0.0) < reach:
            return True
    for s in range(planes.shape[0]):
        if _plane_t(ox, oy, oz, dx, dy, dz, planes, s, 0.0) < reach:
            return True
    return any_triangle(ox, oy, oz, dx, dy, dz, reach, edges, order, node_min, node_max, child, leaf, stack)


@jit(inline=True)
def _add(scratch, n_channels, scale, spectrum, row):
    """The path's value += β × scale × spectrum[row, k] per channel k."""
    for k in range(n_channels):
        scratch.value[k] += scratch.throughput[k] * scale * spectrum[row, k]


@jit(inline=True)
def _add_lit(scratch, n_channels, scale, spectrum, row, filtered):
    """The path's value += β × f × scale × spectrum[row, k] (× the filtered shadow's transmittance)."""
    for k in range(n_channels):
        light = scale * spectrum[row, k] * scratch.brdf[k]
        if filtered:
            light *= scratch.transmittance[k]
        scratch.value[k] += scratch.throughput[k] * light


@jit(inline=True)
def _point_lights(scene, mesh, constants, channels, paths, scratch, n_channels, m, px, py, pz, gx, gy, gz, nx, ny, nz,
                  vx, vy, vz, lift):
    """Next-event estimation of every point and directional light: π f I_p f_att cos θ, through the filtered shadow
    (k_t (1 − F) e^(−σ d) at each dielectric crossed, as in the local model)."""
    (camera, width, height, spheres, sphere_material, planes, plane_material, mesh_normals, mesh_material, mesh_shading,
     mesh_uv, light_vectors, light_directional, light_shadows) = scene
    coefficients, attenuation = constants
    for p in range(light_vectors.shape[0]):
        lx, ly, lz, distance = _to_light(light_vectors, light_directional, p, px, py, pz)
        if gx * lx + gy * ly + gz * lz <= 0.0:
            continue
        cos_l = _brdf(constants, channels, scratch, m, n_channels, nx, ny, nz, vx, vy, vz, lx, ly, lz)
        if cos_l <= 0.0:
            continue
        status = SHADOW_CLEAR
        if light_shadows[p]:
            status = shadow_transmittance(px + lift * gx, py + lift * gy, pz + lift * gz, lx, ly, lz, distance, 0, n_channels,
                                          scene, mesh, paths, scratch)
            if status == SHADOW_BLOCKED:
                continue
        f_att = attenuation_factor(int(attenuation[p, ATTENUATION_MODEL]), attenuation[p, ATTENUATION_C1],
                                   attenuation[p, ATTENUATION_C2], attenuation[p, ATTENUATION_C3], distance)
        _add_lit(scratch, n_channels, math.pi * f_att * cos_l, channels.light, p, status == SHADOW_FILTERED)


@jit(inline=True)
def _emitters(scene, mesh, constants, channels, lobes, emitters, scratch, n_channels, m, px, py, pz, gx, gy, gz, nx, ny, nz,
              vx, vy, vz, lift, count, key, draw):
    """Next-event estimation of every emitter by ``count`` stratified draws, each weighted by the power heuristic
    against BRDF sampling; returns the next draw. Where f = k_d O_dλ/π + k_s lobe, the draws' geometric
    factors (w cos θ / p, and times the lobe) are summed first and the spectra multiplied once per emitter."""
    (camera, width, height, spheres, sphere_material, planes, plane_material, mesh_normals, mesh_material, mesh_shading,
     mesh_uv, light_vectors, light_directional, light_shadows) = scene
    coefficients, attenuation = constants
    diffuse, f0, ior_n, ior_k, light, ambient, emission, background, absorption = channels
    (emitter_sphere, emitter_first, emitter_stop, emitter_triangles, emitter_cdf, emitter_area, sphere_emitter,
     triangle_emitter, emitter_material, light_samples) = emitters
    ox, oy, oz = px + lift * gx, py + lift * gy, pz + lift * gz
    plain = _plain(coefficients, m)
    k_d, k_s, shininess = coefficients[m, K_D], coefficients[m, K_S], coefficients[m, SHININESS]
    if nx * vx + ny * vy + nz * vz <= 0.0:
        return draw + 2 * count * emitter_first.shape[0]
    for e in range(emitter_first.shape[0]):
        source = emitter_material[e]
        geometric, lobed = 0.0, 0.0
        for j in range(count):
            u1 = (j + _uniform(key, draw)) / count
            u2 = _uniform(key, draw + 1)
            draw += 2
            lx, ly, lz, distance, pdf = sample_emitter(scene, mesh, emitters, e, ox, oy, oz, u1, u2)
            cos_l = nx * lx + ny * ly + nz * lz
            if not pdf > 0.0 or gx * lx + gy * ly + gz * lz <= 0.0 or cos_l <= 0.0:
                continue
            reach = distance * (1.0 - EMITTER_SHRINK)  # from the lifted origin
            if _blocked(ox, oy, oz, lx, ly, lz, reach, scene, mesh, scratch.bvh):
                continue
            weight = _power_heuristic(count * pdf, _continuous_pdf(lobes, constants, m, nx, ny, nz, vx, vy, vz, lx, ly, lz))
            scale = weight * cos_l / (pdf * count)
            if plain:
                geometric += scale
                if k_s > 0.0:
                    lobed += scale * _lobe(shininess, nx, ny, nz, vx, vy, vz, lx, ly, lz, cos_l)
            else:
                _brdf(constants, channels, scratch, m, n_channels, nx, ny, nz, vx, vy, vz, lx, ly, lz)
                _add_lit(scratch, n_channels, scale, emission, source, False)
        if plain and geometric > 0.0:
            body, lobe = k_d * _INV_PI * geometric, k_s * lobed
            for k in range(n_channels):
                scratch.value[k] += scratch.throughput[k] * (body * diffuse[m, k] + lobe) * emission[source, k]
    return draw


@jit(inline=True)
def _start_path(sampling, paths, tracing, hero_cdf, gathered, scratch, key):
    """The path's channels: every sample, weighted by its XYZ weights, or hero's k wavelengths drawn by the
    visible response's density (a rotation of one uniform), each weighted by its XYZ weights over k × its
    probability, their spectra gathered into ``gathered`` (Channels). Returns the channel count."""
    (wavelengths, cmf_weights, diffuse, f0, ior_n, ior_k, light_spd, ambient_spd, band_centres, bands, band_scale,
     texture_basis) = sampling
    emission, background, absorption = paths[3], paths[4], paths[2]
    hero_samples = tracing[-1]
    n_channels = hero_samples if hero_samples > 0 else wavelengths.shape[0]
    u = _uniform(key, 0)
    for k in range(n_channels):
        s = k
        scale = 1.0
        if hero_samples > 0:
            v = u + k / hero_samples
            v = v - 1.0 if v >= 1.0 else v
            s = min(np.searchsorted(hero_cdf, v, side="right"), wavelengths.shape[0] - 1)
            scale = 1.0 / (hero_samples * (hero_cdf[s] - (hero_cdf[s - 1] if s > 0 else 0.0)))
            for m in range(diffuse.shape[0]):
                gathered.diffuse[m, k], gathered.f0[m, k] = diffuse[m, s], f0[m, s]
                gathered.ior_n[m, k], gathered.ior_k[m, k] = ior_n[m, s], ior_k[m, s]
                gathered.emission[m, k], gathered.absorption[m, k] = emission[m, s], absorption[m, s]
            for p in range(light_spd.shape[0]):
                gathered.light[p, k] = light_spd[p, s]
            gathered.ambient[k], gathered.background[k] = ambient_spd[s], background[s]
        scratch.sample[k] = s
        for c in range(3):
            scratch.xyz[k, c] = cmf_weights[s, c] * scale
        scratch.throughput[k] = 1.0
        scratch.value[k] = 0.0
    return n_channels


@jit(inline=True)
def _largest_throughput(scratch, n_channels):
    largest = 0.0
    for k in range(n_channels):
        largest = max(largest, abs(scratch.throughput[k]))  # rgb's channels can go negative out of gamut
    return largest


@jit(inline=True)
def _continuous_bounce(constants, channels, tracing, scratch, n_channels, m, gx, gy, gz, nx, ny, nz, vx, vy, vz, pick, u1,
                       u2):
    """The next direction by the diffuse lobe (cosine-weighted) or the Phong lobe about the mirror of v, picked by
    ``pick`` against their probabilities; the throughput times f cos θ / p with p the lobes' mixed density. Returns
    the direction and p (0: below the surface, the path ends)."""
    coefficients, attenuation = constants
    lobes = tracing[0]
    if pick < lobes[m, LOBE_DIFFUSE] or coefficients[m, SHININESS] == 0.0:
        dx, dy, dz = around(nx, ny, nz, math.sqrt(max(1.0 - u1, 0.0)), math.sqrt(u1), 2.0 * math.pi * u2)
    else:
        cos_n = vx * nx + vy * ny + vz * nz
        rx, ry, rz = 2.0 * cos_n * nx - vx, 2.0 * cos_n * ny - vy, 2.0 * cos_n * nz - vz
        cos_t = u1 ** (1.0 / (coefficients[m, SHININESS] + 1.0))
        dx, dy, dz = around(rx, ry, rz, cos_t, math.sqrt(max(1.0 - cos_t * cos_t, 0.0)), 2.0 * math.pi * u2)
    pdf = _continuous_pdf(lobes, constants, m, nx, ny, nz, vx, vy, vz, dx, dy, dz)
    if gx * dx + gy * dy + gz * dz <= 0.0 or not pdf > 0.0:
        return dx, dy, dz, 0.0
    cos_l = _brdf(constants, channels, scratch, m, n_channels, nx, ny, nz, vx, vy, vz, dx, dy, dz)
    scale = cos_l / pdf
    for k in range(n_channels):
        scratch.throughput[k] *= scratch.brdf[k] * scale
    return dx, dy, dz, pdf


@jit(inline=True)
def _mirror_bounce(constants, channels, paths, tracing, scratch, n_channels, m, nx, ny, nz, vx, vy, vz):
    """The mirror direction of v; the throughput times k_r W_r(θ_v, λ) over the mirror lobe's probability."""
    coefficients, attenuation = constants
    f0, ior_n, ior_k = channels.f0, channels.ior_n, channels.ior_k
    materials, lobes = paths[0], tracing[0]
    cos_v = vx * nx + vy * ny + vz * nz
    k_r, mode = materials[m, PATH_K_R], int(coefficients[m, SPECULAR_MODE])
    for k in range(n_channels):
        w_r = 1.0 if mode == SPECULAR_CONSTANT else _lobe_weight(mode, 1.0, cos_v, f0[m, k], ior_n[m, k], ior_k[m, k])
        scratch.throughput[k] *= k_r * w_r / lobes[m, LOBE_MIRROR]
    return 2.0 * cos_v * nx - vx, 2.0 * cos_v * ny - vy, 2.0 * cos_v * nz - vz


@jit(inline=True)
def _dielectric_bounce(paths, tracing, scratch, n_channels, m, leaving, nx, ny, nz, dx, dy, dz, u1):
    """Reflected with probability F, else refracted (Snell, n of the first channel: path mode refuses dispersive
    glass); the throughput times k_t over the lobe's probability. Returns the direction and the side it leaves on:
    1 (reflected) or -1 (refracted)."""
    materials, refraction_n, lobes = paths[0], paths[1], tracing[0]
    cos_v = min(-(nx * dx + ny * dy + nz * dz), 1.0)
    n = refraction_n[m, scratch.sample[0]]
    eta = n if leaving else 1.0 / n
    f, _ = dielectric_fresnel(cos_v, eta)
    scale = materials[m, PATH_K_T] / lobes[m, LOBE_TRANSMIT]
    for k in range(n_channels):
        scratch.throughput[k] *= scale
    if u1 < f:
        return dx + 2.0 * cos_v * nx, dy + 2.0 * cos_v * ny, dz + 2.0 * cos_v * nz, 1.0
    rx, ry, rz = refracted(dx, dy, dz, nx, ny, nz, cos_v, eta)
    return rx, ry, rz, -1.0


@jit(inline=True)
def _trace_path(scene, mesh, constants, channels, paths, tracing, scratch, n_channels, ox, oy, oz, dx, dy, dz, key):
    """One path from the camera ray o + t d: its value per channel in scratch.value (_start_path set its channels,
    whose spectra ``channels`` holds)."""
    (camera, width, height, spheres, sphere_material, planes, plane_material, mesh_normals, mesh_material, mesh_shading,
     mesh_uv, light_vectors, light_directional, light_shadows) = scene
    coefficients, attenuation = constants
    materials, emission, absorption = paths[0], channels.emission, channels.absorption
    lobes, min_bounces, max_bounces, paths_per_pixel, seed, hero_samples = tracing
    emitters = paths[-1]
    light_samples = emitters[-1]
    throughput = scratch.throughput
    draw = 1
    delta_only = True  # every bounce so far a delta lobe (or none): what the path sees is seen as in the local model
    last_continuous = False  # the last bounce drew from the BRDF's continuous lobes: an emitter it hits is weighed by MIS
    # The last continuous bounce's density, point and emitter draws: the first vertex, which every pixel sample
    # has, takes render.light_samples per emitter (soft shadows without noise), the later ones one each.
    previous_pdf, qx, qy, qz, previous_count = 0.0, ox, oy, oz, 0
    medium = -1  # the dielectric the ray travels inside
    for bounce in range(max_bounces + 1):
        t, kind, index, u, v = nearest_hit(ox, oy, oz, dx, dy, dz, math.inf, scene, mesh, scratch.bvh)
        if kind == MISS:
            environment = 0.0 if delta_only else 1.0
            for k in range(n_channels):
                scratch.value[k] += throughput[k] * (channels.background[k] + environment * channels.ambient[k])
            return
        px, py, pz = ox + t * dx, oy + t * dy, oz + t * dz
        gx, gy, gz, nx, ny, nz, m = hit_frame(kind, index, u, v, px, py, pz, scene, mesh, scratch.uv)
        if medium >= 0:
            for k in range(n_channels):
                throughput[k] *= math.exp(-absorption[medium, k] * t)
        leaving = gx * dx + gy * dy + gz * dz > 0.0
        if leaving:  # normals facing the ray
            gx, gy, gz, nx, ny, nz = -gx, -gy, -gz, -nx, -ny, -nz
        if nx * dx + ny * dy + nz * dz > 0.0:  # an interpolated normal turned away: the geometric one instead
            nx, ny, nz = gx, gy, gz
        if materials[m, PATH_EMISSIVE] > 0.0 and (kind == _SPHERE or not leaving):  # a mesh emits on its winding's side
            e = hit_emitter(emitters, kind, index)
            weight = 1.0
            if e >= 0 and last_continuous and previous_count > 0:
                weight = _power_heuristic(previous_pdf, previous_count * emitter_pdf_at(scene, mesh, emitters, e, qx, qy, qz,
                                                                                        px, py, pz, gx, gy, gz))
            _add(scratch, n_channels, weight, emission, m)
        if bounce == max_bounces:
            return
        vx, vy, vz = -dx, -dy, -dz
        lift = _shadow_lift(px, py, pz)
        count = light_samples if delta_only else min(light_samples, 1)
        if lobes[m, LOBE_DIFFUSE] + lobes[m, LOBE_SPECULAR] > 0.0:
            _point_lights(scene, mesh, constants, channels, paths, scratch, n_channels, m, px, py, pz, gx, gy, gz, nx, ny,
                          nz, vx, vy, vz, lift)
            draw = _emitters(scene, mesh, constants, channels, lobes, emitters, scratch, n_channels, m, px, py, pz, gx, gy,
                             gz, nx, ny, nz, vx, vy, vz, lift, count, key, draw)
        pick = _uniform(key, draw)
        u1, u2 = _uniform(key, draw + 1), _uniform(key, draw + 2)
        survive = _uniform(key, draw + 3)
        draw += _DRAWS_FIXED
        p_continuous, p_mirror = lobes[m, LOBE_DIFFUSE] + lobes[m, LOBE_SPECULAR], lobes[m, LOBE_MIRROR]
        if pick < p_continuous:
            dx, dy, dz, pdf = _continuous_bounce(constants, channels, tracing, scratch, n_channels, m, gx, gy, gz, nx, ny,
                                                 nz, vx, vy, vz, pick, u1, u2)
            if not pdf > 0.0:
                return
            ox, oy, oz = px + lift * gx, py + lift * gy, pz + lift * gz
            delta_only, last_continuous, previous_pdf, qx, qy, qz, previous_count = False, True, pdf, ox, oy, oz, count
        elif pick < p_continuous + p_mirror:
            dx, dy, dz = _mirror_bounce(constants, channels, paths, tracing, scratch, n_channels, m, nx, ny, nz, vx, vy, vz)
            if gx * dx + gy * dy + gz * dz <= 0.0:  # an interpolated normal sent it into its own surface
                return
            ox, oy, oz, last_continuous = px + lift * gx, py + lift * gy, pz + lift * gz, False
        elif pick < p_continuous + p_mirror + lobes[m, LOBE_TRANSMIT]:
            dx, dy, dz, side = _dielectric_bounce(paths, tracing, scratch, n_channels, m, leaving, nx, ny, nz, dx, dy, dz, u1)
            if side * (gx * dx + gy * dy + gz * dz) <= 0.0:  # an interpolated normal turned it to the wrong side
                return
            ox, oy, oz, last_continuous = px + side * lift * gx, py + side * lift * gy, pz + side * lift * gz, False
            if side < 0.0:
                medium = -1 if leaving else m
        else:
            return
        if bounce + 1 >= min_bounces:
            q = min(_largest_throughput(scratch, n_channels), 1.0)
            if not survive < q:
                return
            for k in range(n_channels):
                throughput[k] /= q


@jit
def trace_paths(scene, mesh, constants, sampling, paths, tracing, hero_cdf, pixel_offset, row_start, row_stop, xyz_out,
                error_out, spectral_out, worker, workers):
    """Pixels of image rows [row_start, row_stop), numbered from ``pixel_offset`` in the image: xyz_out (N, 3) the
    mean XYZ of their render.samples_per_pixel paths, error_out (N, 3) its standard error (inf with one path), and
    spectral_out (N, B) the mean radiance per band (all-sample methods only); every ``workers``-th block of pixels."""
    scene, mesh, constants, sampling = borrowed(scene), borrowed(mesh), borrowed(constants), borrowed(sampling)
    paths, tracing = borrowed(paths), borrowed(tracing)
    (camera, width, height, spheres, sphere_material, planes, plane_material, mesh_normals, mesh_material, mesh_shading,
     mesh_uv, light_vectors, light_directional, light_shadows) = scene
    (wavelengths, cmf_weights, diffuse, f0, ior_n, ior_k, light_spd, ambient_spd, band_centres, bands, band_scale,
     texture_basis) = sampling
    lobes, min_bounces, max_bounces, paths_per_pixel, seed, hero_samples = tracing
    n_samples = wavelengths.shape[0]
    scratch = PathScratch(np.empty(_STACK, np.int64), np.zeros(n_samples, np.int64), np.zeros((n_samples, 3)),
                          np.zeros(n_samples), np.zeros(n_samples), np.zeros(n_samples), np.ones(n_samples),
                          np.zeros(n_samples), np.zeros((2, 3)), np.zeros((1, 3)))
    n_materials, n_lights, heroes = diffuse.shape[0], light_spd.shape[0], max(hero_samples, 0)
    gathered = Channels(np.zeros((n_materials, heroes)), np.zeros((n_materials, heroes)), np.zeros((n_materials, heroes)),
                        np.zeros((n_materials, heroes)), np.zeros((n_lights, heroes)), np.zeros(heroes),
                        np.zeros((n_materials, heroes)), np.zeros(heroes), np.zeros((n_materials, heroes)))
    if hero_samples > 0:
        channels = gathered
    else:
        channels = Channels(diffuse, f0, ior_n, ior_k, light_spd, ambient_spd, paths[3], paths[4], paths[2])
    half_height, aspect = camera[CAMERA_HALF_HEIGHT], camera[CAMERA_ASPECT]
    x_step, y_step = 2.0 * half_height * aspect / width, 2.0 * half_height / height
    n_pixels = (row_stop - row_start) * width
    side = int(math.sqrt(paths_per_pixel) + 0.5)
    stratified = side * side == paths_per_pixel
    keep_spectral = spectral_out.shape[1] > 0 and hero_samples == 0
    blocks = (n_pixels + _PIXEL_BLOCK - 1) // _PIXEL_BLOCK
    tasks = min(blocks, PARALLEL_TASKS)
    for task in range(worker, tasks, workers):
        for b in range(task, blocks, tasks):
            for pixel in range(b * _PIXEL_BLOCK, min((b + 1) * _PIXEL_BLOCK, n_pixels)):
                row, column = row_start + pixel // width, pixel % width
                sums = scratch.path_xyz
                sums[:] = 0.0
                for k in range(n_samples):
                    scratch.pixel_value[k] = 0.0
                for j in range(paths_per_pixel):
                    key = np.uint64(_uniform(seed, (pixel_offset + pixel) * paths_per_pixel + j) * 9007199254740992.0)
                    n_channels = _start_path(sampling, paths, tracing, hero_cdf, gathered, scratch, key)
                    jx, jy = _uniform(key, 1 << 40), _uniform(key, (1 << 40) + 1)
                    if stratified:
                        jx, jy = ((j % side) + jx) / side, ((j // side) + jy) / side
                    ox, oy, oz, dx, dy, dz = _ray(camera, (column + jx) * x_step - half_height * aspect,
                                                  half_height - (row + jy) * y_step)
                    _trace_path(scene, mesh, constants, channels, paths, tracing, scratch, n_channels, ox, oy, oz, dx, dy, dz,
                                key)
                    x, y, z = 0.0, 0.0, 0.0
                    for k in range(n_channels):
                        value = scratch.value[k]
                        x += value * scratch.xyz[k, 0]
                        y += value * scratch.xyz[k, 1]
                        z += value * scratch.xyz[k, 2]
                        scratch.pixel_value[k] += value
                    sums[0, 0] += x
                    sums[0, 1] += y
                    sums[0, 2] += z
                    sums[1, 0] += x * x
                    sums[1, 1] += y * y
                    sums[1, 2] += z * z
                for c in range(3):
                    mean = sums[0, c] / paths_per_pixel
                    xyz_out[pixel, c] = mean
                    if paths_per_pixel > 1:
                        variance = (sums[1, c] - paths_per_pixel * mean * mean) / (paths_per_pixel * (paths_per_pixel - 1.0))
                        error_out[pixel, c] = math.sqrt(max(variance, 0.0))
                    else:
                        error_out[pixel, c] = math.inf
                if keep_spectral:
                    for c in range(spectral_out.shape[1]):
                        spectral_out[pixel, c] = 0.0
                    for k in range(n_samples):
                        if bands[k] >= 0:
                            spectral_out[pixel, bands[k]] += scratch.pixel_value[k] / paths_per_pixel * band_scale[bands[k]]
