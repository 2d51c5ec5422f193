"""Pixel-major images to channel planes, the layout image files store.

numpy's transposing copy of a (H, W, C) image gathers with a stride of C values, which these
blocked loops avoid (benchmarks/exr_compression.py times the writers).
"""

import numpy as np

from .._jit import jit

_BLOCK = 1024  # pixels per block: its C output runs stay in cache lines while the block is read


@jit
def planes(pixels, out, worker, workers):
    """out[c, p] = pixels[p, c] (cast to out's type) for the worker's blocks of pixels; (N, C) → (C, N)."""
    n_pixels, n_channels = pixels.shape
    for block in range(worker, (n_pixels + _BLOCK - 1) // _BLOCK, workers):
        first, stop = block * _BLOCK, min(n_pixels, (block + 1) * _BLOCK)
        for channel in range(n_channels):
            for pixel in range(first, stop):
                out[channel, pixel] = pixels[pixel, channel]


@jit(inline=True)
def _half_bits(f):
    """IEEE half bits of the float32 with bits ``f``, rounded to nearest, ties to even: numpy's
    npy_floatbits_to_halfbits (overflow to ±inf, NaN kept quiet, subnormals rounded)."""
    sign = (f & np.uint32(0x80000000)) >> np.uint32(16)
    exponent = f & np.uint32(0x7F800000)
    if exponent >= np.uint32(0x47800000):
        significand = f & np.uint32(0x007FFFFF)
        if exponent == np.uint32(0x7F800000) and significand != 0:
            bits = np.uint32(0x7C00) + (significand >> np.uint32(13))
            return sign + (bits if bits != np.uint32(0x7C00) else np.uint32(0x7C01))
        return sign + np.uint32(0x7C00)
    if exponent <= np.uint32(0x38000000):
        if exponent < np.uint32(0x33000000):
            return sign
        shift = np.uint32(113) - (exponent >> np.uint32(23))
        significand = (np.uint32(0x00800000) + (f & np.uint32(0x007FFFFF))) >> shift
        if (significand & np.uint32(0x3FFF)) != np.uint32(0x1000) or (f & np.uint32(0x7FF)) != 0:
            significand += np.uint32(0x1000)
        return sign + (significand >> np.uint32(13))
    significand = f & np.uint32(0x007FFFFF)
    if (significand & np.uint32(0x3FFF)) != np.uint32(0x1000):
        significand += np.uint32(0x1000)
    return sign + (significand >> np.uint32(13)) + ((exponent - np.uint32(0x38000000)) >> np.uint32(13))


@jit
def half_planes(pixel_bits, out, worker, workers):
    """planes() of float32 pixels (given as their uint32 bits) into half planes (uint16 bits)."""
    n_pixels, n_channels = pixel_bits.shape
    for block in range(worker, (n_pixels + _BLOCK - 1) // _BLOCK, workers):
        first, stop = block * _BLOCK, min(n_pixels, (block + 1) * _BLOCK)
        for channel in range(n_channels):
            for pixel in range(first, stop):
                out[channel, pixel] = np.uint16(_half_bits(pixel_bits[pixel, channel]))
