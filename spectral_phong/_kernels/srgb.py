"""XYZ → sRGB in one pass: a 3×3 matrix, then the sRGB transfer function."""

from .._jit import jit, span


@jit
def xyz_to_srgb(xyz, matrix, encode, out, worker, workers):
    """out[i] = matrix · xyz[i] (linear sRGB), then where ``encode`` the IEC 61966-2-1 encoding
    V = 12.92 L for L ≤ 0.0031308, else 1.055 L^(1/2.4) − 0.055 (as colour.cctf_encoding "sRGB":
    negatives stay on the linear segment). Serves colorimetry.xyz_to_srgb; oracle: colour.XYZ_to_sRGB."""
    for i in range(*span(worker, workers, xyz.shape[0])):
        x, y, z = xyz[i, 0], xyz[i, 1], xyz[i, 2]
        for c in range(3):
            value = matrix[c, 0] * x + matrix[c, 1] * y + matrix[c, 2] * z
            if encode:
                value = value * 12.92 if value <= 0.0031308 else 1.055 * value ** (1.0 / 2.4) - 0.055
            out[i, c] = value
