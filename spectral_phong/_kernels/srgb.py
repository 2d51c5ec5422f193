"""XYZ → sRGB in one pass: a 3×3 matrix, then the sRGB transfer function.

The encoding's L^(1/2.4) is the pass's cost: libm's pow takes 12 ns, three times a pixel.
``_power_5_12`` is faster, to a few units in the last place: with L = m 2^e, m in [1, 2),
L^a = m_j^a (1 + d)^a 2^(a e) (a = 1/2.4), where m_j is m's knot among 256 on [1, 2),
d = m / m_j − 1 < 2^−8 (the binomial series to d^6 leaves < 1e−18), and m_j^a and 2^(a e)
come from tables.
"""

import numpy as np

from .._jit import bits_float, float_bits, jit, span

_EXPONENT = 5.0 / 12.0
_KNOTS = 1.0 + np.arange(256) / 256.0
_INVERSE_KNOTS = 1.0 / _KNOTS
_KNOT_POWERS = _KNOTS**_EXPONENT
# 2^(a e) for every exponent e of a normal float, from extended precision where the platform has it.
_EXPONENT_POWERS = np.exp2(np.longdouble(_EXPONENT) * np.arange(-1022, 1024, dtype=np.longdouble)).astype(np.float64)
# (1 + d)^a = Σ C(a, i) d^i
_C1 = _EXPONENT
_C2 = _C1 * (_EXPONENT - 1.0) / 2.0
_C3 = _C2 * (_EXPONENT - 2.0) / 3.0
_C4 = _C3 * (_EXPONENT - 3.0) / 4.0
_C5 = _C4 * (_EXPONENT - 4.0) / 5.0
_C6 = _C5 * (_EXPONENT - 5.0) / 6.0


@jit(inline=True)
def _power_5_12(value):
    """value^(5/12) = value^(1/2.4) for a finite value ≥ 2^−1022 (a normal float)."""
    bits = float_bits(value)
    exponent = np.int64(bits >> np.uint64(52)) - 1023
    knot = np.int64((bits >> np.uint64(44)) & np.uint64(255))
    mantissa = bits_float((bits & np.uint64(0x000FFFFFFFFFFFFF)) | np.uint64(0x3FF0000000000000))
    d = (mantissa - _KNOTS[knot]) * _INVERSE_KNOTS[knot]
    series = 1.0 + d * (_C1 + d * (_C2 + d * (_C3 + d * (_C4 + d * (_C5 + d * _C6)))))
    return _KNOT_POWERS[knot] * series * _EXPONENT_POWERS[exponent + 1022]


@jit
def xyz_to_srgb(xyz, matrix, encode, clip, out, worker, workers):
    """out[i] = matrix · xyz[i] (linear sRGB), then where ``encode`` the IEC 61966-2-1 encoding
    V = 12.92 L for L ≤ 0.0031308, else 1.055 L^(1/2.4) − 0.055 (as colour.cctf_encoding "sRGB":
    negatives stay on the linear segment), then where ``clip`` clipped to [0, 1]. Serves
    colorimetry.xyz_to_srgb; oracle: colour.XYZ_to_sRGB."""
    for i in range(*span(worker, workers, xyz.shape[0])):
        x, y, z = xyz[i, 0], xyz[i, 1], xyz[i, 2]
        for c in range(3):
            value = matrix[c, 0] * x + matrix[c, 1] * y + matrix[c, 2] * z
            if encode:
                if value <= 0.0031308:
                    value = value * 12.92
                elif value < np.inf:
                    value = 1.055 * _power_5_12(value) - 0.055
                else:
                    value = 1.055 * value ** (1.0 / 2.4) - 0.055  # inf and NaN as pow gives them
            if clip:
                value = min(max(value, 0.0), 1.0)
            out[i, c] = value
