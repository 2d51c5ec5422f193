"""Plain-numpy oracle for the reference Phong kernel: the equation of DESIGN.md, vectorised."""

import numpy as np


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
    normal, to_viewer, to_light, visibility, f_att, k_a, k_d, k_s, n, diffuse, light_spd, ambient_spd
):
    """(N, L) radiance of N pixels of one material: (N,3), (N,3), (N,P,3), (N,P), (N,P), scalars, (L,), (P,L), (L,)."""
    n_dot_l = np.einsum("ic,ipc->ip", normal, to_light)
    mirror = 2.0 * n_dot_l[..., None] * normal[:, None, :] - to_light
    r_dot_v = np.clip(np.einsum("ipc,ic->ip", mirror, to_viewer), 0.0, None)
    lit = (n_dot_l > 0.0) * visibility * f_att
    diffuse_weight = lit * k_d * np.clip(n_dot_l, 0.0, None)
    specular_weight = lit * k_s * r_dot_v**n
    ambient = ambient_spd * k_a * diffuse
    return ambient + diffuse_weight @ light_spd * diffuse + specular_weight @ light_spd
