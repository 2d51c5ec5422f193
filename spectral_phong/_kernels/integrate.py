"""CMF contraction of spectral images."""

import numpy as np

from .._jit import jit, span


@jit
def contract_spectra(values, weights, out, worker, workers):
    """out[i] = Σ_l values[i, l] weights[l, :3] in float64, whatever the input precision.

    Serves colorimetry.spectral_to_xyz; oracle: colour.sd_to_XYZ / msds_to_XYZ
    ("Integration") in tests. One pass over the spectra, the worker's span of pixels; twelve
    independent partial sums (X, Y, Z × l mod 4) keep the FPU busy without fastmath, which
    may not reorder one sum into several itself.
    """
    n = values.shape[1]
    stop = n - n % 4
    for i in range(*span(worker, workers, values.shape[0])):
        x0 = y0 = z0 = x1 = y1 = z1 = x2 = y2 = z2 = x3 = y3 = z3 = 0.0
        for l in range(0, stop, 4):
            a, b = np.float64(values[i, l]), np.float64(values[i, l + 1])
            c, d = np.float64(values[i, l + 2]), np.float64(values[i, l + 3])
            x0 += a * weights[l, 0]
            y0 += a * weights[l, 1]
            z0 += a * weights[l, 2]
            x1 += b * weights[l + 1, 0]
            y1 += b * weights[l + 1, 1]
            z1 += b * weights[l + 1, 2]
            x2 += c * weights[l + 2, 0]
            y2 += c * weights[l + 2, 1]
            z2 += c * weights[l + 2, 2]
            x3 += d * weights[l + 3, 0]
            y3 += d * weights[l + 3, 1]
            z3 += d * weights[l + 3, 2]
        for l in range(stop, n):
            a = np.float64(values[i, l])
            x0 += a * weights[l, 0]
            y0 += a * weights[l, 1]
            z0 += a * weights[l, 2]
        out[i, 0], out[i, 1], out[i, 2] = (x0 + x1) + (x2 + x3), (y0 + y1) + (y2 + y3), (z0 + z1) + (z2 + z3)
