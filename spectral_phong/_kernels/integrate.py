"""CMF contraction of spectral images."""

import numpy as np

from .._jit import jit, prange


@jit(parallel=True)
def contract_spectra(values, weights, out):
    """out[i] = Σ_l values[i, l] weights[l, :3] in float64, whatever the input precision.

    Serves colorimetry.spectral_to_xyz; oracle: colour.sd_to_XYZ / msds_to_XYZ
    ("Integration") in tests. One pass over the spectra, parallel over pixels; six
    independent partial sums (X, Y, Z × even, odd l) keep the FPU busy without fastmath.
    """
    n = values.shape[1]
    for i in prange(values.shape[0]):
        x0 = y0 = z0 = x1 = y1 = z1 = 0.0
        for l in range(0, n - 1, 2):
            a, b = np.float64(values[i, l]), np.float64(values[i, l + 1])
            x0 += a * weights[l, 0]
            y0 += a * weights[l, 1]
            z0 += a * weights[l, 2]
            x1 += b * weights[l + 1, 0]
            y1 += b * weights[l + 1, 1]
            z1 += b * weights[l + 1, 2]
        if n % 2:
            a = np.float64(values[i, n - 1])
            x0 += a * weights[n - 1, 0]
            y0 += a * weights[n - 1, 1]
            z0 += a * weights[n - 1, 2]
        out[i, 0], out[i, 1], out[i, 2] = x0 + x1, y0 + y1, z0 + z1
