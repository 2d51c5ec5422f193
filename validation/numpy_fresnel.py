"""Plain-numpy Fresnel oracles, written in a different form from the kernel's.

Exact: the real-arithmetic a², b² form for air → n + ik ([BornWolf1999] §14.2; the
form used by pbrt-v3's FrConductor). Schlick: F0 + (1 − F0)(1 − cos θ)^5.
"""

import numpy as np


def fresnel_exact(cos_i, n, k):
    cos_i = np.clip(np.asarray(cos_i, dtype=float), 0.0, 1.0)
    n, k = np.asarray(n, dtype=float), np.asarray(k, dtype=float)
    sin2 = 1.0 - cos_i**2
    t0 = n**2 - k**2 - sin2
    a2_plus_b2 = np.sqrt(t0**2 + 4.0 * n**2 * k**2)
    a = np.sqrt(np.maximum(0.5 * (a2_plus_b2 + t0), 0.0))
    rs = (a2_plus_b2 + cos_i**2 - 2.0 * a * cos_i) / (a2_plus_b2 + cos_i**2 + 2.0 * a * cos_i)
    with np.errstate(divide="ignore", invalid="ignore"):
        tan_i = np.sqrt(sin2) / cos_i
        rp = rs * (a2_plus_b2 + sin2 * tan_i**2 - 2.0 * a * np.sqrt(sin2) * tan_i) / (
            a2_plus_b2 + sin2 * tan_i**2 + 2.0 * a * np.sqrt(sin2) * tan_i)
    rp = np.where(cos_i > 0.0, rp, 1.0)
    return np.where(cos_i > 0.0, 0.5 * (rs + rp), 1.0)


def fresnel_schlick(cos_i, n, k=0.0):
    f0 = ((n - 1.0) ** 2 + k**2) / ((n + 1.0) ** 2 + k**2)
    return f0 + (1.0 - f0) * (1.0 - np.clip(cos_i, 0.0, 1.0)) ** 5
