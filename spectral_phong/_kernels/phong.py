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

Kernel inputs are named tuples packed on the Python side, each documented once there:
``geometry`` a spectral_phong.geometry.GeometryBuffer, ``constants`` a
spectral_phong.illumination.ShadingConstants (material rows with the columns K_A …
DIFFUSE_FRESNEL below, light rows with ATTENUATION_MODEL … ATTENUATION_C3),
``sampling`` a spectral_phong.methods.SpectralSampling, ``terms`` a
spectral_phong.methods.FactorizedTerms and ``maps`` a spectral_phong.methods.TextureMaps
(see _kernels/texture.py). A textured material's O_d is Σ_k c_k B_k, its coefficients c_k
looked up per pixel (filtered over the footprint of its ray cone) and its basis B_k sampled like every spectrum
(sampling.texture_basis).
"""


import math

import numpy as np

from .._jit import PARALLEL_TASKS, borrowed, jit
from .fresnel import fresnel_exact, fresnel_schlick
from .texture import TEXTURE_RANK, texel_coefficients

ATTENUATION_NONE, ATTENUATION_OFFSET, ATTENUATION_INVERSE_SQUARE, ATTENUATION_FOLEY = 0, 1, 2, 3
SPECULAR_CONSTANT, SPECULAR_SCHLICK, SPECULAR_EXACT = 0, 1, 2
MODEL_CLASSIC, MODEL_NORMALIZED = 0, 1
# Columns of a material's coefficient row: k_a, k_d, k_s, n, W mode (SPECULAR_*), lobe model
# (MODEL_*), whether the diffuse term is weighted by 1 − F, and its texture (-1: none).
K_A, K_D, K_S, SHININESS, SPECULAR_MODE, LOBE_MODEL, DIFFUSE_FRESNEL, TEXTURE = range(8)
COEFFICIENTS = 8
# Columns of a light's attenuation row: the f_att model (ATTENUATION_*) and its constants.
ATTENUATION_MODEL, ATTENUATION_C1, ATTENUATION_C2, ATTENUATION_C3 = range(4)
ATTENUATION_COLUMNS = 4
_TINY_DISTANCE = 1e-12  # keeps 1/U² finite for a light sitting on the surface


@jit
def attenuation_factor(model, c1, c2, c3, distance):
    """f_att of one light at distance U (docs/equation.md, "Attenuation")."""
    if model == ATTENUATION_OFFSET:
        return 1.0 / max(c1 + distance, _TINY_DISTANCE)
    if model == ATTENUATION_INVERSE_SQUARE:
        u = max(distance, _TINY_DISTANCE)
        return 1.0 / (u * u)
    if model == ATTENUATION_FOLEY:
        return min(1.0, 1.0 / max(c1 + c2 * distance + c3 * distance * distance, _TINY_DISTANCE))
    return 1.0


SQUARING_LIMIT = 1024.0  # whole exponents up to this are raised by repeated squaring


@jit(inline=True)
def lobe_powers(base, count, n, power):
    """power[i] = base[i]^n for i < count, base in [0, 1], n ≥ 0; base is overwritten. By binary
    exponentiation when n is a whole number ≤ SQUARING_LIMIT (several times faster than pow; each
    squaring doubles the relative error, so it stays below n·2⁻⁵³ ≤ 1.2e-13), else pow. Each pass
    runs over all lanes, so the loops vectorise."""
    if n != math.floor(n) or n > SQUARING_LIMIT:
        for i in range(count):
            power[i] = base[i] ** n
        return
    exponent = int(n)
    for i in range(count):
        power[i] = 1.0
    while exponent > 0:
        if exponent & 1:
            for i in range(count):
                power[i] *= base[i]
        exponent >>= 1
        if exponent > 0:
            for i in range(count):
                base[i] *= base[i]


@jit(inline=True)
def run_end(material_id, first, stop):
    """End of the run of pixels from ``first`` (before ``stop``) that share its material id."""
    m = material_id[first]
    last = first + 1
    while last < stop and material_id[last] == m:
        last += 1
    return last


@jit(inline=True)
def zero_rows(array, first, last):
    """array[first:last] = 0 for a C-contiguous 2-D array, as one flat loop: LLVM turns it into one
    memset, where a loop per row made a memset call per pixel."""
    flat = array.reshape(array.size)
    for j in range(first * array.shape[1], last * array.shape[1]):
        flat[j] = 0.0


@jit(inline=True)
def run_weights(m, first, count, coefficients, attenuation, normal, to_viewer, to_light, light_distance, visibility,
                weights, scratch):
    """Scalar weights of pixels first + i, i < count, all of material m, per light p:
    weights[0, p, i] = S f_att k_d (N·L), weights[1, p, i] = the specular lobe S f_att k_s (R·V)^n
    [× (N·L)(n+2)/2], weights[2, p, i] = N·L (zero weights where N·L ≤ 0 or S = 0).

    The material's constants are hoisted and every loop runs over the whole run, so they
    vectorise; indices are unsigned, which spares the negative-index wraparound that stops it.
    scratch: (2, count) or wider.
    """
    k_d, k_s, n = coefficients[m, K_D], coefficients[m, K_S], coefficients[m, SHININESS]
    normalized = coefficients[m, LOBE_MODEL] == MODEL_NORMALIZED
    base, power = scratch[0], scratch[1]
    for p in range(to_light.shape[1]):
        model, c1 = int(attenuation[p, ATTENUATION_MODEL]), attenuation[p, ATTENUATION_C1]
        c2, c3 = attenuation[p, ATTENUATION_C2], attenuation[p, ATTENUATION_C3]
        for i in range(count):
            pixel = np.uint64(first + i)
            nx, ny, nz = normal[pixel, 0], normal[pixel, 1], normal[pixel, 2]
            lx, ly, lz = to_light[pixel, p, 0], to_light[pixel, p, 1], to_light[pixel, p, 2]
            n_dot_l = nx * lx + ny * ly + nz * lz
            lit = (n_dot_l > 0.0) & (visibility[pixel, p] != 0.0)
            scale = visibility[pixel, p] * attenuation_factor(model, c1, c2, c3, light_distance[pixel, p]) if lit else 0.0
            # R = 2 (N·L) N − L: reflect L about N.
            rx, ry, rz = 2.0 * n_dot_l * nx - lx, 2.0 * n_dot_l * ny - ly, 2.0 * n_dot_l * nz - lz
            base[i] = max(rx * to_viewer[pixel, 0] + ry * to_viewer[pixel, 1] + rz * to_viewer[pixel, 2], 0.0)
            weights[0, p, i] = scale * k_d * n_dot_l if lit else 0.0
            weights[1, p, i] = scale * k_s if lit else 0.0
            weights[2, p, i] = n_dot_l
        lobe_powers(base, count, n, power)
        for i in range(count):
            lobe = weights[1, p, i] * power[i]
            if normalized:
                # Modified Phong [LafortuneWillems1994]: f_s = k_s (n+2)/(2π) cos^n α, times the cosine N·L.
                lobe *= weights[2, p, i] * (n + 2.0) * 0.5
            weights[1, p, i] = lobe


@jit(inline=True)
def fresnel_weight(mode, cos_incidence, f0, ior_n, ior_k):
    """F(θ, λ) of one light at one wavelength (1 for the constant W = k_s)."""
    if mode == SPECULAR_SCHLICK:
        return fresnel_schlick(cos_incidence, f0)
    if mode == SPECULAR_EXACT:
        return fresnel_exact(cos_incidence, ior_n, ior_k)
    return 1.0


@jit(inline=True)
def radiance_from(m, wl, k_a, mode, diffuse_fresnel, plain, weights, i, reflectance, row, f0, ior_n, ior_k, light_spd,
                  ambient_spd):
    """radiance_at with O_dλ = reflectance[row, wl]. The same sum; LLVM optimises the per-sample loop that calls
    this better than one that reads O_d itself, and the hero loop worse, so each uses its own."""
    return radiance_at(m, wl, k_a, mode, diffuse_fresnel, plain, weights, i, reflectance[row, wl], f0, ior_n, ior_k, light_spd,
                       ambient_spd)


@jit(inline=True)
def radiance_at(m, wl, k_a, mode, diffuse_fresnel, plain, weights, i, o_d, f0, ior_n, ior_k, light_spd, ambient_spd):
    """I_λ of pixel i of a run at sample wl from its per-light scalar weights (run_weights), O_dλ = o_d."""
    # I_λ = I_aλ k_a O_dλ + Σ_p S f_att I_pλ [k_d O_dλ (N·L) (1 − F if diffuse_fresnel) + W(θ, λ) (R·V)^n]
    radiance = ambient_spd[wl] * k_a * o_d
    if plain:
        for p in range(light_spd.shape[0]):
            radiance += light_spd[p, wl] * (weights[0, p, i] * o_d + weights[1, p, i])
        return radiance
    for p in range(light_spd.shape[0]):
        if weights[0, p, i] == 0.0 and weights[1, p, i] == 0.0:
            continue
        f = fresnel_weight(mode, weights[2, p, i], f0[m, wl], ior_n[m, wl], ior_k[m, wl])
        body = 1.0 - f if diffuse_fresnel else 1.0
        radiance += light_spd[p, wl] * (weights[0, p, i] * o_d * body + weights[1, p, i] * f)
    return radiance


# Sampled methods spend hundreds of operations per pixel: their pixels are dealt to the
# tasks in round-robin blocks of this many, which balances the threads. Factorized spends
# a few dozen: each task takes one contiguous block, so that with the static schedule a
# thread shades the pixels it traced (trace_pixels splits its tiles the same way) in order.
_BLOCK = 64


@jit(inline=True)
def run_texels(layout, texels, texture, uv, footprint, first, count, out):
    """out[i] = the texture's coefficients at the pixels first + i, i < count, filtered over their footprints."""
    for i in range(count):
        pixel = first + i
        texel_coefficients(layout, texels, texture, uv[pixel, 0], uv[pixel, 1], footprint[pixel], out, i)


@jit(inline=True)
def texel_spectra(texture, texture_basis, run_coefficients, rank, count, out):
    """out[i, wl] = Σ_k c_k B_k at sample wl of pixel i < count of a textured run: its O_dλ."""
    for i in range(count):
        for wl in range(out.shape[1]):
            o_d = 0.0
            for k in range(rank):
                o_d += run_coefficients[i, k] * texture_basis[texture, k, wl]
            out[i, wl] = o_d


@jit(inline=True)
def block_layout(n_pixels, block_size):
    """(blocks, tasks) for ``n_pixels`` in blocks of ``block_size``, block b going to task b % tasks."""
    blocks = (n_pixels + block_size - 1) // block_size
    return blocks, min(blocks, PARALLEL_TASKS)


@jit(inline=True)
def material_constants(coefficients, m):
    """k_a, the W mode, the diffuse-Fresnel flag, and whether W is the plain constant k_s."""
    k_a, mode, diffuse_fresnel = coefficients[m, K_A], int(coefficients[m, SPECULAR_MODE]), coefficients[m, DIFFUSE_FRESNEL] > 0.0
    return k_a, mode, diffuse_fresnel, mode == SPECULAR_CONSTANT and not diffuse_fresnel


@jit
def _uniform(seed, index):
    """A uniform double in [0, 1) from (seed, index): splitmix64 of their mix."""
    z = np.uint64(seed) * np.uint64(0x9E3779B97F4A7C15) + np.uint64(index) + np.uint64(0x632BE59BD9B4E019)
    z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    z = z ^ (z >> np.uint64(31))
    return float(z >> np.uint64(11)) * (1.0 / 9007199254740992.0)


@jit(inline=True)
def hero_point(cdf, hero_u, j, hero_scale, n_wavelengths):
    """Hero point j of a pixel whose hero is u_0 = hero_u (see shade_hero): u_j = u_0 + j / H mod 1 through the
    inverse of ``cdf``, as (lower sample, its blend t towards the next, the pdf of its cell): the point between
    the two nearest sample centres, clamped at the ends. For the transport kernel; shade_hero writes it out."""
    u = hero_u + j * hero_scale
    u = u - 1.0 if u >= 1.0 else u
    sample = min(np.searchsorted(cdf, u, side="right"), n_wavelengths - 1)
    below = cdf[sample - 1] if sample > 0 else 0.0
    pdf = cdf[sample] - below
    # The point's place between the two nearest sample centres, clamped at the ends.
    between = min(max(sample + (u - below) / pdf - 0.5, 0.0), n_wavelengths - 1.0)
    lower = min(int(between), n_wavelengths - 2)
    return lower, between - lower, pdf


@jit
def shade_sampled(geometry, constants, sampling, maps, xyz_out, spectral_out, worker, workers):
    """Sampled methods of ``render`` (reference, grid, quadrature, rgb); oracle: spectral_phong.validation.numpy_phong.

    Evaluates the Phong equation at each of the L samples of ``sampling``, contracts it
    with its (L, 3) CMF weights into XYZ and, where ``spectral_out`` has columns,
    box-averages the radiance into them (band -1: not kept). For a scene without textures;
    shade_sampled_textured looks them up as well.
    """
    _shade_runs(geometry, constants, sampling, maps, False, 0, np.empty(0), 0, 0, xyz_out, spectral_out, worker, workers,
                False)


@jit
def shade_sampled_textured(geometry, constants, sampling, maps, xyz_out, spectral_out, worker, workers):
    """shade_sampled for a scene with textures."""
    _shade_runs(geometry, constants, sampling, maps, False, 0, np.empty(0), 0, 0, xyz_out, spectral_out, worker, workers,
                True)


@jit
def shade_hero(geometry, constants, sampling, maps, hero_samples, cdf, seed, pixel_offset, xyz_out, worker, workers):
    """Hero-wavelength method of ``render`` [Wilkie2014], importance-sampled; oracle: the mean over
    seeds → shade_sampled.

    Per pixel a hero u_0 uniform on [0, 1) (hashed from ``seed`` and the pixel's index +
    ``pixel_offset``) and hero_samples − 1 companions at fixed rotations u_j = u_0 + j / H mod 1,
    each mapped by the inverse of ``cdf`` (of a pdf p constant over each of the L samples' unit
    cells) to a point x_j on [0, L). The integrand there is the linear interpolation f̃ between
    the two nearest samples' I M (clamped at the ends), whose integral over [0, L) is exactly
    the full sum Σ I M; so (1 / H) Σ_j f̃(x_j) / p(x_j) is an unbiased estimate of it. The
    interpolation keeps the estimate continuous in u, which the stratified rotation rewards.
    For a scene without textures, as shade_sampled.
    """
    _shade_runs(geometry, constants, sampling, maps, True, hero_samples, cdf, seed, pixel_offset, xyz_out,
                np.empty((0, 0), np.float32), worker, workers, False)


@jit
def shade_hero_textured(geometry, constants, sampling, maps, hero_samples, cdf, seed, pixel_offset, xyz_out, worker, workers):
    """shade_hero for a scene with textures."""
    _shade_runs(geometry, constants, sampling, maps, True, hero_samples, cdf, seed, pixel_offset, xyz_out,
                np.empty((0, 0), np.float32), worker, workers, True)


# One walk over the runs of one material serves all sampled kernels; each is its own entry point
# so that a render compiles only the one it runs, and ``textured`` is a constant of each, so that
# a scene without textures compiles none of their code.
@jit(inline=True)
def _shade_runs(geometry, constants, sampling, maps, hero, hero_samples, cdf, seed, pixel_offset, xyz_out, spectral_out,
                worker, workers, textured):
    material_id, normal, to_viewer, to_light, light_distance, visibility, triangle, barycentric, uv, footprint = borrowed(geometry)
    coefficients, attenuation = borrowed(constants)
    (wavelengths, cmf_weights, diffuse, f0, ior_n, ior_k, light_spd, ambient_spd, band_centres, bands, band_scale,
     texture_basis) = borrowed(sampling)
    layout, texels = borrowed(maps)
    xyz_out, spectral_out = borrowed((xyz_out, spectral_out))
    n_pixels, n_lights, n_wavelengths = material_id.shape[0], light_spd.shape[0], light_spd.shape[1]
    keep_spectral = spectral_out.shape[1] > 0 and not hero
    hero_scale = 1.0 / hero_samples if hero else 1.0
    blocks, tasks = block_layout(n_pixels, _BLOCK)
    for task in range(worker, tasks, workers):
        weights = np.empty((3, n_lights, _BLOCK))
        scratch = np.empty((2, _BLOCK))
        run_coefficients = np.empty((_BLOCK if textured else 0, texels.shape[1]))
        run_spectra = np.empty((_BLOCK if textured else 0, n_wavelengths))
        for block in range(task, blocks, tasks):
            first, stop = block * _BLOCK, min((block + 1) * _BLOCK, n_pixels)
            while first < stop:
                last = run_end(material_id, first, stop)
                m = material_id[first]
                if keep_spectral:
                    zero_rows(spectral_out, first, last)
                if m < 0:
                    zero_rows(xyz_out, first, last)
                    first = last
                    continue
                run_weights(m, first, last - first, coefficients, attenuation, normal, to_viewer, to_light,
                            light_distance, visibility, weights, scratch)
                k_a, mode, diffuse_fresnel, plain = material_constants(coefficients, m)
                # O_dλ of pixel i of the run: row m of the diffuse spectra, or its texel's spectrum (row i of run_spectra):
                # row row_base + row_step i of one array for the run, with no view and no branch per pixel.
                reflectance, row_base, row_step = diffuse, m, 0
                if textured:
                    texture = int(coefficients[m, TEXTURE])
                    if texture >= 0:
                        run_texels(layout, texels, texture, uv, footprint, first, last - first, run_coefficients)
                        texel_spectra(texture, texture_basis, run_coefficients, int(layout[texture, TEXTURE_RANK]),
                                      last - first, run_spectra)
                        reflectance, row_base, row_step = run_spectra, 0, 1
                if hero:
                    for pixel in range(first, last):
                        row = row_base + row_step * (pixel - first)
                        hero_u = _uniform(seed, pixel_offset + pixel)
                        x = y = z = 0.0
                        for j in range(hero_samples):
                            # hero_point's arithmetic written out: calling it slowed this loop (benchmarks/
                            # compare_revisions.py --method hero), as radiance_from's note describes.
                            u = hero_u + j * hero_scale
                            u = u - 1.0 if u >= 1.0 else u
                            sample = min(np.searchsorted(cdf, u, side="right"), n_wavelengths - 1)
                            below = cdf[sample - 1] if sample > 0 else 0.0
                            pdf = cdf[sample] - below
                            between = min(max(sample + (u - below) / pdf - 0.5, 0.0), n_wavelengths - 1.0)
                            lower = min(int(between), n_wavelengths - 2)
                            t = between - lower
                            for wl, share in ((lower, 1.0 - t), (lower + 1, t)):
                                radiance = radiance_at(m, wl, k_a, mode, diffuse_fresnel, plain, weights, pixel - first,
                                                       reflectance[row, wl], f0, ior_n, ior_k, light_spd, ambient_spd) * share / pdf
                                x += radiance * cmf_weights[wl, 0]
                                y += radiance * cmf_weights[wl, 1]
                                z += radiance * cmf_weights[wl, 2]
                        xyz_out[pixel, 0], xyz_out[pixel, 1], xyz_out[pixel, 2] = x * hero_scale, y * hero_scale, z * hero_scale
                else:
                    for pixel in range(first, last):
                        row = row_base + row_step * (pixel - first)
                        x = y = z = 0.0
                        for wl in range(n_wavelengths):
                            radiance = radiance_from(m, wl, k_a, mode, diffuse_fresnel, plain, weights, pixel - first,
                                                     reflectance, row, f0, ior_n, ior_k, light_spd, ambient_spd)
                            x += radiance * cmf_weights[wl, 0]
                            y += radiance * cmf_weights[wl, 1]
                            z += radiance * cmf_weights[wl, 2]
                            if keep_spectral and bands[wl] >= 0:
                                spectral_out[pixel, bands[wl]] += radiance * band_scale[bands[wl]]
                        xyz_out[pixel, 0], xyz_out[pixel, 1], xyz_out[pixel, 2] = x, y, z
                first = last


@jit(inline=True)
def factorized_run(m, first, count, coefficients, weights, ambient_term, diffuse_term, diffuse_schlick_term,
                   specular_term, specular_schlick_term, diffuse_fresnel_table, specular_fresnel_table, out):
    """Every output functional of pixels first + i, i < count, of material m, from their weights
    (see shade_factorized). The branches on the W mode sit outside the loops over the run; a
    scalar W or Schlick's sums output by output over the run's pixels (the loop vectorises),
    the exact tables pixel by pixel, each light's position in them found once and its C outputs
    summed along the contiguous rows of ``out`` and the tables (which vectorise; strided columns do not)."""
    k_a, mode, diffuse_fresnel, _ = material_constants(coefficients, m)
    n_outputs = out.shape[1]
    for c in range(n_outputs):
        ambient = k_a * ambient_term[m, c]
        for i in range(count):
            out[np.uint64(first + i), c] = ambient
    if mode == SPECULAR_EXACT:
        last_cosine = specular_fresnel_table.shape[2] - 1
        for i in range(count):
            row = np.uint64(first + i)
            for p in range(weights.shape[1]):
                body_weight, lobe_weight = weights[0, p, i], weights[1, p, i]
                # Linear interpolation in the cos θ tables, sampled uniformly on [0, 1].
                position = min(max(weights[2, p, i], 0.0), 1.0) * last_cosine
                index = min(int(position), last_cosine - 1)
                t = position - index
                if diffuse_fresnel:
                    for c in range(n_outputs):
                        body = diffuse_fresnel_table[m, p, index, c] * (1.0 - t) + diffuse_fresnel_table[m, p, index + 1, c] * t
                        lobe = specular_fresnel_table[m, p, index, c] * (1.0 - t) + specular_fresnel_table[m, p, index + 1, c] * t
                        out[row, c] += body_weight * body + lobe_weight * lobe
                else:
                    for c in range(n_outputs):
                        lobe = specular_fresnel_table[m, p, index, c] * (1.0 - t) + specular_fresnel_table[m, p, index + 1, c] * t
                        out[row, c] += body_weight * diffuse_term[m, p, c] + lobe_weight * lobe
        return
    for p in range(weights.shape[1]):
        for c in range(n_outputs):
            diffuse, specular = diffuse_term[m, p, c], specular_term[m, p, c]
            diffuse_schlick, specular_schlick = diffuse_schlick_term[m, p, c], specular_schlick_term[m, p, c]
            if mode == SPECULAR_SCHLICK:
                for i in range(count):
                    q = 1.0 - min(max(weights[2, p, i], 0.0), 1.0)
                    q5 = q * q * q * q * q
                    # 1 − F = (1 − F0)(1 − q^5)
                    body = diffuse_schlick * (1.0 - q5) if diffuse_fresnel else diffuse
                    out[np.uint64(first + i), c] += weights[0, p, i] * body + weights[1, p, i] * (specular + q5 * specular_schlick)
            else:
                for i in range(count):
                    out[np.uint64(first + i), c] += weights[0, p, i] * diffuse + weights[1, p, i] * specular


@jit(inline=True)
def textured_run(m, texture, first, count, coefficients, weights, run_coefficients, rank, texture_ambient, texture_diffuse,
                 texture_diffuse_schlick, texture_diffuse_fresnel_table, out):
    """Adds the O_d terms of a textured run to ``out`` (factorized_run gave the rest, its O_d being 0):
    with the pixel's coefficients c_k, Σ_k c_k times the functionals of k_a I_a B_k and, per light,
    of I_p B_k (× (1 − F) where diffuse_fresnel) weighted by S f_att k_d (N·L)."""
    k_a, mode, diffuse_fresnel, _ = material_constants(coefficients, m)
    n_outputs = out.shape[1]
    last_cosine = texture_diffuse_fresnel_table.shape[3] - 1
    for i in range(count):
        row = np.uint64(first + i)
        for c in range(n_outputs):
            total = 0.0
            for k in range(rank):
                total += run_coefficients[i, k] * texture_ambient[texture, k, c]
            out[row, c] += k_a * total
        for p in range(weights.shape[1]):
            body = weights[0, p, i]
            if body == 0.0:
                continue
            if diffuse_fresnel and mode == SPECULAR_EXACT:
                position = min(max(weights[2, p, i], 0.0), 1.0) * last_cosine
                index = min(int(position), last_cosine - 1)
                t = position - index
                for c in range(n_outputs):
                    total = 0.0
                    for k in range(rank):
                        total += run_coefficients[i, k] * (texture_diffuse_fresnel_table[texture, k, p, index, c] * (1.0 - t)
                                                           + texture_diffuse_fresnel_table[texture, k, p, index + 1, c] * t)
                    out[row, c] += body * total
                continue
            table = texture_diffuse
            if diffuse_fresnel and mode == SPECULAR_SCHLICK:
                q = 1.0 - min(max(weights[2, p, i], 0.0), 1.0)
                body *= 1.0 - q * q * q * q * q
                table = texture_diffuse_schlick
            for c in range(n_outputs):
                total = 0.0
                for k in range(rank):
                    total += run_coefficients[i, k] * table[texture, k, p, c]
                out[row, c] += body * total


@jit
def shade_factorized(geometry, constants, terms, maps, out, worker, workers):
    """Factorized method of ``render``; oracle: shade_sampled on the 1 nm grid.

    The equation is linear in the spectra, so each output functional c (XYZ, then
    spectral bands) of a pixel is a sum of precomputed functionals of spectral
    products weighted by the per-pixel scalars: terms.ambient (M, C) = k_a-free
    I_a O_d; terms.diffuse (M, P, C) = I_p O_d; terms.specular (M, P, C) = I_p (constant
    W) or I_p F0 (Schlick); terms.*_schlick = I_p O_d (1 − F0) and I_p (1 − F0), the
    parts weighted by (1 − cos θ)^5; terms.*_fresnel_table (M, P, T, C) the same for the
    exact Fresnel F(cos θ, λ), T samples of cos θ in [0, 1]. ``out`` (N, C). A textured
    material's O_d is 0 here; shade_factorized_textures adds its terms after, so that a scene
    without textures does not compile them.
    """
    material_id, normal, to_viewer, to_light, light_distance, visibility, triangle, barycentric, uv, footprint = borrowed(geometry)
    coefficients, attenuation = borrowed(constants)
    (ambient, diffuse, diffuse_schlick, specular, specular_schlick, diffuse_fresnel_table, specular_fresnel_table,
     band_centres, table_error, texture_ambient, texture_diffuse, texture_diffuse_schlick,
     texture_diffuse_fresnel_table) = borrowed(terms)
    layout, texels = borrowed(maps)
    (out,) = borrowed((out,))
    n_pixels, n_lights = material_id.shape[0], to_light.shape[1]
    block_size = (n_pixels + PARALLEL_TASKS - 1) // PARALLEL_TASKS  # one contiguous block per task
    blocks, tasks = block_layout(n_pixels, block_size)
    for task in range(worker, tasks, workers):
        weights = np.empty((3, n_lights, block_size))
        scratch = np.empty((2, block_size))
        for block in range(task, blocks, tasks):
            first, stop = block * block_size, min((block + 1) * block_size, n_pixels)
            while first < stop:
                last = run_end(material_id, first, stop)
                m = material_id[first]
                if m < 0:
                    zero_rows(out, first, last)
                else:
                    run_weights(m, first, last - first, coefficients, attenuation, normal, to_viewer, to_light,
                                light_distance, visibility, weights, scratch)
                    factorized_run(m, first, last - first, coefficients, weights, ambient, diffuse,
                                   diffuse_schlick, specular, specular_schlick, diffuse_fresnel_table,
                                   specular_fresnel_table, out)
                first = last


@jit
def shade_factorized_textures(geometry, constants, terms, maps, out, worker, workers):
    """Adds the O_d terms of every textured run to ``out`` after shade_factorized (textured_run, with
    terms.texture_* the functionals of each texture's basis spectra in place of O_d), over the same
    contiguous blocks, so that a thread adds to what it shaded."""
    material_id, normal, to_viewer, to_light, light_distance, visibility, triangle, barycentric, uv, footprint = borrowed(geometry)
    coefficients, attenuation = borrowed(constants)
    (ambient, diffuse, diffuse_schlick, specular, specular_schlick, diffuse_fresnel_table, specular_fresnel_table,
     band_centres, table_error, texture_ambient, texture_diffuse, texture_diffuse_schlick,
     texture_diffuse_fresnel_table) = borrowed(terms)
    layout, texels = borrowed(maps)
    (out,) = borrowed((out,))
    n_pixels, n_lights = material_id.shape[0], to_light.shape[1]
    block_size = (n_pixels + PARALLEL_TASKS - 1) // PARALLEL_TASKS
    blocks, tasks = block_layout(n_pixels, block_size)
    for task in range(worker, tasks, workers):
        weights = np.empty((3, n_lights, block_size))
        scratch = np.empty((2, block_size))
        run_coefficients = np.empty((block_size, texels.shape[1]))
        for block in range(task, blocks, tasks):
            first, stop = block * block_size, min((block + 1) * block_size, n_pixels)
            while first < stop:
                last = run_end(material_id, first, stop)
                m = material_id[first]
                if m >= 0 and coefficients[m, TEXTURE] >= 0:
                    texture = int(coefficients[m, TEXTURE])
                    run_weights(m, first, last - first, coefficients, attenuation, normal, to_viewer, to_light,
                                light_distance, visibility, weights, scratch)
                    run_texels(layout, texels, texture, uv, footprint, first, last - first, run_coefficients)
                    textured_run(m, texture, first, last - first, coefficients, weights, run_coefficients,
                                 int(layout[texture, TEXTURE_RANK]), texture_ambient, texture_diffuse,
                                 texture_diffuse_schlick, texture_diffuse_fresnel_table, out)
                first = last
