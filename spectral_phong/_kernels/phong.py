"""Per-wavelength Phong kernels.

Notation (public names in spectral_phong.illumination):
k_a, k_d, k_s   ambient, diffuse, specular coefficients (PhongMaterial)
n               specular exponent (PhongMaterial.shininess)
O_d             diffuse reflectance spectrum (PhongMaterial.diffuse), (M, L)
I_a, I_p        ambient and light spectra times intensity, (L,) and (P, L)
f_att           attenuation: 0 none, 1 offset 1/(c1+U), 2 inverse square 1/U²,
                3 foley min(1, 1/(c1 + c2 U + c3 U²)); U the light distance
N, L, V, R      unit normal, to-light, to-viewer, and mirror direction of L
S               shadow factor (0 or 1)
F               Fresnel reflectance at the angle of incidence θ (cos θ = N·L)
W               specular weight: k_s (constant) or k_s F(θ, λ)

Per-material coefficient rows: k_a, k_d, k_s, n, specular mode (SPECULAR_*),
lobe model (MODEL_*), diffuse_fresnel flag (weights the diffuse term by 1 − F).
"""


import math

import numpy as np

from .._jit import PARALLEL_TASKS, jit, prange
from .fresnel import fresnel_exact, fresnel_schlick

ATTENUATION_NONE, ATTENUATION_OFFSET, ATTENUATION_INVERSE_SQUARE, ATTENUATION_FOLEY = 0, 1, 2, 3
SPECULAR_CONSTANT, SPECULAR_SCHLICK, SPECULAR_EXACT = 0, 1, 2
MODEL_CLASSIC, MODEL_NORMALIZED = 0, 1
COEFFICIENTS = 7  # columns of a material's coefficient row
_TINY_DISTANCE = 1e-12  # keeps 1/U² finite for a light sitting on the surface


@jit
def attenuation_factor(model, c1, c2, c3, distance):
    """f_att of one light at distance U (DESIGN.md, "f_att")."""
    if model == ATTENUATION_OFFSET:
        return 1.0 / max(c1 + distance, _TINY_DISTANCE)
    if model == ATTENUATION_INVERSE_SQUARE:
        u = max(distance, _TINY_DISTANCE)
        return 1.0 / (u * u)
    if model == ATTENUATION_FOLEY:
        return min(1.0, 1.0 / max(c1 + c2 * distance + c3 * distance * distance, _TINY_DISTANCE))
    return 1.0


SQUARING_LIMIT = 1024.0  # whole exponents up to this are raised by repeated squaring


@jit
def lobe_power(x, n):
    """x^n for x in [0, 1], n ≥ 0: by binary exponentiation when n is a whole number ≤ SQUARING_LIMIT
    (several times faster than pow; each squaring doubles the relative error, so it stays below
    n·2⁻⁵³ ≤ 1.2e-13), else pow."""
    if n == math.floor(n) and n <= SQUARING_LIMIT:
        exponent = int(n)
        result, base = 1.0, x
        while exponent > 0:
            if exponent & 1:
                result *= base
            base *= base
            exponent >>= 1
        return result
    return x**n


@jit(inline=True)
def light_weights(coefficients, m, attenuation, normal, to_viewer, to_light, light_distance, visibility, pixel,
                  diffuse_out, specular_out, cos_incidence_out):
    """Per light p: S f_att k_d (N·L), the specular lobe S f_att k_s (R·V)^n [× (N·L)(n+2)/2], and N·L
    for material m (indices, not slices, in per-pixel code: a slice costs two atomic reference counts)."""
    k_d, k_s, n = coefficients[m, 1], coefficients[m, 2], coefficients[m, 3]
    normalized = coefficients[m, 5] == MODEL_NORMALIZED
    nx, ny, nz = normal[pixel, 0], normal[pixel, 1], normal[pixel, 2]
    vx, vy, vz = to_viewer[pixel, 0], to_viewer[pixel, 1], to_viewer[pixel, 2]
    for p in range(to_light.shape[1]):
        lx, ly, lz = to_light[pixel, p, 0], to_light[pixel, p, 1], to_light[pixel, p, 2]
        n_dot_l = nx * lx + ny * ly + nz * lz
        cos_incidence_out[p] = n_dot_l
        if n_dot_l <= 0.0 or visibility[pixel, p] == 0.0:
            diffuse_out[p] = 0.0
            specular_out[p] = 0.0
            continue
        f_att = attenuation_factor(
            int(attenuation[p, 0]), attenuation[p, 1], attenuation[p, 2], attenuation[p, 3], light_distance[pixel, p]
        )
        scale = visibility[pixel, p] * f_att
        # R = 2 (N·L) N − L: reflect L about N.
        rx, ry, rz = 2.0 * n_dot_l * nx - lx, 2.0 * n_dot_l * ny - ly, 2.0 * n_dot_l * nz - lz
        r_dot_v = max(rx * vx + ry * vy + rz * vz, 0.0)
        diffuse_out[p] = scale * k_d * n_dot_l
        lobe = scale * k_s * lobe_power(r_dot_v, n)
        if normalized:
            # Modified Phong [LafortuneWillems1994]: f_s = k_s (n+2)/(2π) cos^n α, times the cosine N·L.
            lobe *= n_dot_l * (n + 2.0) * 0.5
        specular_out[p] = lobe


_BLOCK = 64  # pixels dealt to a parallel task at a time


@jit(inline=True)
def fresnel_weight(mode, cos_incidence, f0, ior_n, ior_k):
    """F(θ, λ) of one light at one wavelength (1 for the constant W = k_s)."""
    if mode == SPECULAR_SCHLICK:
        return fresnel_schlick(cos_incidence, f0)
    if mode == SPECULAR_EXACT:
        return fresnel_exact(cos_incidence, ior_n, ior_k)
    return 1.0


@jit(inline=True)
def radiance_at(m, wl, k_a, mode, diffuse_fresnel, plain, diffuse_weight, specular_weight, cos_incidence,
                diffuse, f0, ior_n, ior_k, light_spd, ambient_spd):
    """I_λ of one pixel at sample wl from its per-light scalar weights."""
    o_d = diffuse[m, wl]
    # I_λ = I_aλ k_a O_dλ + Σ_p S f_att I_pλ [k_d O_dλ (N·L) (1 − F if diffuse_fresnel) + W(θ, λ) (R·V)^n]
    radiance = ambient_spd[wl] * k_a * o_d
    if plain:
        for p in range(light_spd.shape[0]):
            radiance += light_spd[p, wl] * (diffuse_weight[p] * o_d + specular_weight[p])
        return radiance
    for p in range(light_spd.shape[0]):
        if diffuse_weight[p] == 0.0 and specular_weight[p] == 0.0:
            continue
        f = fresnel_weight(mode, cos_incidence[p], f0[m, wl], ior_n[m, wl], ior_k[m, wl])
        body = 1.0 - f if diffuse_fresnel else 1.0
        radiance += light_spd[p, wl] * (diffuse_weight[p] * o_d * body + specular_weight[p] * f)
    return radiance


@jit(parallel=True)
def shade_spectral(
    material_id, normal, to_viewer, to_light, light_distance, visibility,
    attenuation, coefficients, diffuse, f0, ior_n, ior_k, light_spd, ambient_spd,
    cmf_weights, spectral_bin, spectral_bin_scale, xyz_out, spectral_out,
):
    """Sampled methods of ``shading.render`` (reference, grid, quadrature, rgb); oracle: tests/reference/phong.py.

    Evaluates the Phong equation at each of the L spectral samples and contracts it
    with ``cmf_weights`` (L, 3) into XYZ. Where ``spectral_out`` has columns, also
    box-averages the radiance into them (bin -1: not kept).
    """
    n_pixels, n_lights, n_wavelengths = material_id.shape[0], light_spd.shape[0], light_spd.shape[1]
    keep_spectral = spectral_out.shape[1] > 0
    blocks = (n_pixels + _BLOCK - 1) // _BLOCK
    tasks = min(blocks, PARALLEL_TASKS)
    for task in prange(tasks):
        diffuse_weight = np.empty(n_lights)
        specular_weight = np.empty(n_lights)
        cos_incidence = np.empty(n_lights)
        for block in range(task, blocks, tasks):
            for pixel in range(block * _BLOCK, min((block + 1) * _BLOCK, n_pixels)):
                m = material_id[pixel]
                if keep_spectral:
                    for band in range(spectral_out.shape[1]):
                        spectral_out[pixel, band] = 0.0
                if m < 0:
                    xyz_out[pixel, 0] = xyz_out[pixel, 1] = xyz_out[pixel, 2] = 0.0
                    continue
                light_weights(coefficients, m, attenuation, normal, to_viewer, to_light, light_distance, visibility,
                              pixel, diffuse_weight, specular_weight, cos_incidence)
                k_a, mode, diffuse_fresnel = coefficients[m, 0], int(coefficients[m, 4]), coefficients[m, 6] > 0.0
                plain = mode == SPECULAR_CONSTANT and not diffuse_fresnel
                x = y = z = 0.0
                for wl in range(n_wavelengths):
                    radiance = radiance_at(m, wl, k_a, mode, diffuse_fresnel, plain, diffuse_weight, specular_weight,
                                           cos_incidence, diffuse, f0, ior_n, ior_k, light_spd, ambient_spd)
                    x += radiance * cmf_weights[wl, 0]
                    y += radiance * cmf_weights[wl, 1]
                    z += radiance * cmf_weights[wl, 2]
                    if keep_spectral and spectral_bin[wl] >= 0:
                        spectral_out[pixel, spectral_bin[wl]] += radiance * spectral_bin_scale[spectral_bin[wl]]
                xyz_out[pixel, 0], xyz_out[pixel, 1], xyz_out[pixel, 2] = x, y, z


@jit(inline=True)
def factorized_pixel(m, coefficients, diffuse_weight, specular_weight, cos_incidence, ambient_term, diffuse_term,
                     diffuse_schlick_term, specular_term, specular_schlick_term, diffuse_fresnel_table,
                     specular_fresnel_table, out, pixel):
    """Every output functional of one pixel from its scalar weights (see shade_factorized).

    The branches on the W mode sit outside the loops over outputs, which then vectorise.
    """
    k_a, mode, diffuse_fresnel = coefficients[m, 0], int(coefficients[m, 4]), coefficients[m, 6] > 0.0
    n_outputs, last = out.shape[1], specular_fresnel_table.shape[2] - 1
    for c in range(n_outputs):
        out[pixel, c] = k_a * ambient_term[m, c]
    for p in range(diffuse_weight.shape[0]):
        d, s = diffuse_weight[p], specular_weight[p]
        if d == 0.0 and s == 0.0:
            continue
        if mode == SPECULAR_EXACT:
            # Linear interpolation in the cos θ tables, sampled uniformly on [0, 1].
            position = min(max(cos_incidence[p], 0.0), 1.0) * last
            index = min(int(position), last - 1)
            t = position - index
            for c in range(n_outputs):
                specular = specular_fresnel_table[m, p, index, c] * (1.0 - t) + specular_fresnel_table[m, p, index + 1, c] * t
                if diffuse_fresnel:
                    body = diffuse_fresnel_table[m, p, index, c] * (1.0 - t) + diffuse_fresnel_table[m, p, index + 1, c] * t
                else:
                    body = diffuse_term[m, p, c]
                out[pixel, c] += d * body + s * specular
        elif mode == SPECULAR_SCHLICK:
            q = 1.0 - min(max(cos_incidence[p], 0.0), 1.0)
            q5 = q * q * q * q * q
            # 1 − F = (1 − F0)(1 − q^5)
            if diffuse_fresnel:
                for c in range(n_outputs):
                    out[pixel, c] += d * diffuse_schlick_term[m, p, c] * (1.0 - q5) + s * (specular_term[m, p, c] + q5 * specular_schlick_term[m, p, c])
            else:
                for c in range(n_outputs):
                    out[pixel, c] += d * diffuse_term[m, p, c] + s * (specular_term[m, p, c] + q5 * specular_schlick_term[m, p, c])
        else:
            for c in range(n_outputs):
                out[pixel, c] += d * diffuse_term[m, p, c] + s * specular_term[m, p, c]


@jit(parallel=True)
def shade_factorized(
    material_id, normal, to_viewer, to_light, light_distance, visibility, attenuation, coefficients,
    ambient_term, diffuse_term, diffuse_schlick_term, specular_term, specular_schlick_term,
    diffuse_fresnel_table, specular_fresnel_table, out,
):
    """Factorized method of ``shading.render`` on a geometry buffer; oracle: shade_spectral on the 1 nm grid.

    The equation is linear in the spectra, so each output functional c (XYZ, then
    spectral bands) of a pixel is a sum of precomputed functionals of spectral
    products weighted by the per-pixel scalars: ambient_term (M, C) = k_a-free
    I_a O_d; diffuse_term (M, P, C) = I_p O_d; specular_term (M, P, C) = I_p (constant
    W) or I_p F0 (Schlick); *_schlick_term = I_p O_d (1 − F0) and I_p (1 − F0), the
    parts weighted by (1 − cos θ)^5; *_fresnel_table (M, P, T, C) the same for the
    exact Fresnel F(cos θ, λ), T samples of cos θ in [0, 1].
    """
    n_pixels, n_lights = material_id.shape[0], to_light.shape[1]
    blocks = (n_pixels + _BLOCK - 1) // _BLOCK
    tasks = min(blocks, PARALLEL_TASKS)
    for task in prange(tasks):
        diffuse_weight = np.empty(n_lights)
        specular_weight = np.empty(n_lights)
        cos_incidence = np.empty(n_lights)
        for block in range(task, blocks, tasks):
            for pixel in range(block * _BLOCK, min((block + 1) * _BLOCK, n_pixels)):
                m = material_id[pixel]
                if m < 0:
                    for c in range(out.shape[1]):
                        out[pixel, c] = 0.0
                    continue
                light_weights(coefficients, m, attenuation, normal, to_viewer, to_light, light_distance, visibility,
                              pixel, diffuse_weight, specular_weight, cos_incidence)
                factorized_pixel(m, coefficients, diffuse_weight, specular_weight, cos_incidence, ambient_term, diffuse_term,
                                 diffuse_schlick_term, specular_term, specular_schlick_term, diffuse_fresnel_table,
                                 specular_fresnel_table, out, pixel)


@jit
def _uniform(seed, index):
    """A uniform double in [0, 1) from (seed, index): splitmix64 of their mix."""
    z = np.uint64(seed) * np.uint64(0x9E3779B97F4A7C15) + np.uint64(index) + np.uint64(0x632BE59BD9B4E019)
    z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    z = z ^ (z >> np.uint64(31))
    return float(z >> np.uint64(11)) * (1.0 / 9007199254740992.0)


@jit(parallel=True)
def shade_hero(
    material_id, normal, to_viewer, to_light, light_distance, visibility,
    attenuation, coefficients, diffuse, f0, ior_n, ior_k, light_spd, ambient_spd,
    cmf_weights, samples, seed, pixel_offset, xyz_out,
):
    """Hero-wavelength method of ``shading.render`` [Wilkie2014]; oracle: the mean over seeds → shade_spectral.

    Per pixel, a hero index i0 uniform on the L grid samples and samples − 1 companions
    at fixed rotations i_j = (i0 + ⌊j L / samples⌋) mod L: each is marginally uniform,
    so (L / samples) Σ_j I(λ_ij) c̄(λ_ij) Δλ k is an unbiased estimate of the 1 nm sum.
    """
    n_pixels, n_lights, n_wavelengths = material_id.shape[0], light_spd.shape[0], light_spd.shape[1]
    scale = n_wavelengths / samples
    blocks = (n_pixels + _BLOCK - 1) // _BLOCK
    tasks = min(blocks, PARALLEL_TASKS)
    for task in prange(tasks):
        diffuse_weight = np.empty(n_lights)
        specular_weight = np.empty(n_lights)
        cos_incidence = np.empty(n_lights)
        for block in range(task, blocks, tasks):
            for pixel in range(block * _BLOCK, min((block + 1) * _BLOCK, n_pixels)):
                m = material_id[pixel]
                if m < 0:
                    xyz_out[pixel, 0] = xyz_out[pixel, 1] = xyz_out[pixel, 2] = 0.0
                    continue
                light_weights(coefficients, m, attenuation, normal, to_viewer, to_light, light_distance, visibility,
                              pixel, diffuse_weight, specular_weight, cos_incidence)
                k_a, mode, diffuse_fresnel = coefficients[m, 0], int(coefficients[m, 4]), coefficients[m, 6] > 0.0
                plain = mode == SPECULAR_CONSTANT and not diffuse_fresnel
                hero = int(_uniform(seed, pixel_offset + pixel) * n_wavelengths)
                x = y = z = 0.0
                for j in range(samples):
                    wl = (hero + (j * n_wavelengths) // samples) % n_wavelengths
                    radiance = radiance_at(m, wl, k_a, mode, diffuse_fresnel, plain, diffuse_weight, specular_weight,
                                           cos_incidence, diffuse, f0, ior_n, ior_k, light_spd, ambient_spd)
                    x += radiance * cmf_weights[wl, 0]
                    y += radiance * cmf_weights[wl, 1]
                    z += radiance * cmf_weights[wl, 2]
                xyz_out[pixel, 0], xyz_out[pixel, 1], xyz_out[pixel, 2] = x * scale, y * scale, z * scale
