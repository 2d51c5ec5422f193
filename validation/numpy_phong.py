"""Plain-numpy Phong equation, vectorised: the oracle of the shading kernels and the naive peer the benchmark times."""

import numpy as np

from .numpy_fresnel import fresnel_exact, fresnel_schlick


def attenuation(model, c1, c2, c3, distance):
    distance = np.asarray(distance, dtype=float)
    if model == "offset":
        return 1.0 / (c1 + distance)
    if model == "inverse_square":
        return 1.0 / distance**2
    if model == "foley":
        return np.minimum(1.0, 1.0 / (c1 + c2 * distance + c3 * distance**2))
    return np.ones_like(distance)


def phong_spectral_radiance(
    normal, to_viewer, to_light, visibility, f_att, k_a, k_d, k_s, n, diffuse, light_spd, ambient_spd,
    specular="constant", ior=None, model="classic", diffuse_fresnel=False,
):
    """(N, L) radiance of N pixels of one material.

    Shapes: normal, to_viewer (N, 3); to_light (N, P, 3); visibility, f_att (N, P);
    diffuse, ambient_spd (L,); light_spd (P, L); ior a pair of (L,) arrays (n, k).
    """
    n_dot_l = np.einsum("ic,ipc->ip", normal, to_light)
    mirror = 2.0 * n_dot_l[..., None] * normal[:, None, :] - to_light
    r_dot_v = np.clip(np.einsum("ipc,ic->ip", mirror, to_viewer), 0.0, None)
    lit = (n_dot_l > 0.0) * visibility * f_att
    diffuse_weight = lit * k_d * np.clip(n_dot_l, 0.0, None)
    specular_weight = lit * k_s * r_dot_v**n
    if model == "normalized":
        specular_weight = specular_weight * np.clip(n_dot_l, 0.0, None) * (n + 2.0) / 2.0
    if specular == "constant":
        fresnel = np.ones(n_dot_l.shape + (diffuse.size,))
    else:
        oracle = fresnel_schlick if specular == "schlick" else fresnel_exact
        fresnel = oracle(n_dot_l[..., None], ior[0], ior[1])
    body = 1.0 - fresnel if diffuse_fresnel else 1.0
    per_light = diffuse_weight[..., None] * diffuse * body + specular_weight[..., None] * fresnel
    return ambient_spd * k_a * diffuse + np.einsum("ipl,pl->il", per_light, light_spd)
