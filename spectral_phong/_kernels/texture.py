"""Texture lookup: a texel's coefficients c_k at texture coordinates (u, v).

Kernel input: ``maps`` a spectral_phong.texture.TextureMaps — layout (T, TEXTURE_COLUMNS),
one row per texture with the columns TEXTURE_* below, and texels (N, K) the coefficients
of every texture's texels, each texture's rows from its offset, row-major from its top row.
"""

import math

from .._jit import jit

# Columns of a texture's layout row: its first texel, width and height in texels, the basis
# functions used, and 1 for nearest-texel lookup (else bilinear).
TEXTURE_OFFSET, TEXTURE_WIDTH, TEXTURE_HEIGHT, TEXTURE_RANK, TEXTURE_NEAREST = range(5)
TEXTURE_COLUMNS = 5


@jit(inline=True)
def texel_corners(offset, width, height, nearest, u, v):
    """The flat texel indices i00, i01, i10, i11 (row, column) that a texture (its layout row's offset, width,
    height and nearest flag, as scalars: an inlined helper's array arguments cost a reference count each call)
    blends at (u, v), wrapped into [0, 1)², and the blend's tx, ty: the value there is
    (1 − ty) ((1 − tx) x00 + tx x01) + ty ((1 − tx) x10 + tx x11), bilinear between the four nearest texel
    centres; nearest-texel lookup gives that texel four times, tx = ty = 0. v = 1 is the top row (row 0). The
    same texels and weights as texel_coefficients, which keeps its own copy of the arithmetic: the direct-light
    kernels inline that one into their per-texel loops, and routing it through this function gained nothing
    measurable."""
    u = u if math.isfinite(u) else 0.0
    v = v if math.isfinite(v) else 0.0
    x, y = (u - math.floor(u)) * width, (1.0 - (v - math.floor(v))) * height
    if nearest:
        column, row = min(int(x), width - 1), min(int(y), height - 1)
        first = offset + row * width + column
        return first, first, first, first, 0.0, 0.0
    x, y = x - 0.5, y - 0.5
    left, top = math.floor(x), math.floor(y)
    column0, row0 = int(left) % width, int(top) % height
    column1, row1 = (column0 + 1) % width, (row0 + 1) % height
    a, b = offset + row0 * width, offset + row1 * width
    return a + column0, a + column1, b + column0, b + column1, x - left, y - top


@jit(inline=True)
def bilinear(x00, x01, x10, x11, tx, ty):
    """The blend texel_corners describes of the values x00, x01, x10, x11 at its four texels."""
    return (x00 * (1.0 - tx) + x01 * tx) * (1.0 - ty) + (x10 * (1.0 - tx) + x11 * tx) * ty


@jit(inline=True)
def texel_coefficients(layout, texels, t, u, v, out, i):
    """out[i, :rank] = the coefficients of texture t at (u, v), wrapped into [0, 1)²: bilinear between the
    four nearest texel centres, or the nearest texel's. v = 1 is the top row (row 0), v = 0 the bottom."""
    offset, width, height = int(layout[t, TEXTURE_OFFSET]), int(layout[t, TEXTURE_WIDTH]), int(layout[t, TEXTURE_HEIGHT])
    rank = int(layout[t, TEXTURE_RANK])
    u = u if math.isfinite(u) else 0.0
    v = v if math.isfinite(v) else 0.0
    x, y = (u - math.floor(u)) * width, (1.0 - (v - math.floor(v))) * height
    if layout[t, TEXTURE_NEAREST] > 0.0:
        column, row = min(int(x), width - 1), min(int(y), height - 1)
        first = offset + row * width + column
        for k in range(rank):
            out[i, k] = texels[first, k]
        return
    x, y = x - 0.5, y - 0.5
    left, top = math.floor(x), math.floor(y)
    tx, ty = x - left, y - top
    column0, row0 = int(left) % width, int(top) % height
    column1, row1 = (column0 + 1) % width, (row0 + 1) % height
    a, b = offset + row0 * width, offset + row1 * width
    for k in range(rank):
        upper = texels[a + column0, k] * (1.0 - tx) + texels[a + column1, k] * tx
        lower = texels[b + column0, k] * (1.0 - tx) + texels[b + column1, k] * tx
        out[i, k] = upper * (1.0 - ty) + lower * ty
