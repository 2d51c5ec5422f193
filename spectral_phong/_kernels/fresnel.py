"""Fresnel reflectance kernels (air → material).

Notation: cos_i cosine of the angle of incidence θ (between L and N);
eta = n + ik the material's complex refractive index; f0 the reflectance at 0°.
"""

import cmath

from .._jit import jit, span


@jit
def fresnel_exact(cos_i, n, k):
    """Unpolarised reflectance ½(|r_s|² + |r_p|²) of air → n + ik; oracle: spectral_phong.validation.numpy_fresnel.

    Serves fresnel.fresnel_reflectance. Grazing (cos_i ≤ 0) returns 1, the limit.
    """
    if cos_i <= 0.0:
        return 1.0
    if cos_i > 1.0:
        cos_i = 1.0
    eta = complex(n, k)
    # Snell: sin θ_t = sin θ_i / η, so cos θ_t = √(1 − (1 − cos²θ_i)/η²) (complex for conductors).
    cos_t = cmath.sqrt(1.0 - (1.0 - cos_i * cos_i) / (eta * eta))
    r_s = (cos_i - eta * cos_t) / (cos_i + eta * cos_t)
    r_p = (eta * cos_i - cos_t) / (eta * cos_i + cos_t)
    return 0.5 * (r_s.real * r_s.real + r_s.imag * r_s.imag + r_p.real * r_p.real + r_p.imag * r_p.imag)  # |r|² without hypot


@jit
def fresnel_schlick(cos_i, f0):
    """Schlick's approximation F0 + (1 − F0)(1 − cos θ)^5 [Schlick1994], §5.1."""
    if cos_i <= 0.0:
        return 1.0
    m = 1.0 - min(cos_i, 1.0)
    return f0 + (1.0 - f0) * m * m * m * m * m


@jit
def fresnel_exact_array(cos_i, n, k, out, worker, workers):
    """Elementwise fresnel_exact over the worker's span of flat arrays; serves fresnel.fresnel_reflectance."""
    for i in range(*span(worker, workers, out.size)):
        out[i] = fresnel_exact(cos_i[i], n[i], k[i])


@jit
def fresnel_schlick_array(cos_i, f0, out):
    """Elementwise fresnel_schlick over flat arrays; serves fresnel.schlick_reflectance."""
    for i in range(out.size):
        out[i] = fresnel_schlick(cos_i[i], f0[i])
