"""Texture lookup: a texel's coefficients c_k at texture coordinates (u, v), filtered over a ray's footprint.

Kernel input: ``maps`` a spectral_phong.texture.TextureMaps — layout (T, TEXTURE_COLUMNS),
one row per texture with the columns TEXTURE_* below, and texels (N, K) the coefficients
of every texture's texels and of its mip levels, each level's rows from its offset, row-major from its top row.

The footprint is the width, in texture coordinates, of the ray cone where it meets the surface
[AkenineMoller2019]. An image is read trilinearly between the two levels of its mip pyramid around
λ = log2(footprint √(W H)), the footprint in texels; where λ ≤ 0 (magnification) level 0 alone, bilinearly,
as without filtering. A checker is box-filtered over the footprint in closed form [Pharr2016] §10.5.3.
"""

import math

from .._jit import jit

# Columns of a texture's layout row: its first texel, width and height in texels, the basis functions used, 1 for a
# checker (a 2 × 2 texture, nearest texel, box-filtered), its mip levels (level 0 the texture itself), then per level
# l ≥ 1 its first texel, width and height at TEXTURE_MIP + 3 (l − 1).
TEXTURE_OFFSET, TEXTURE_WIDTH, TEXTURE_HEIGHT, TEXTURE_RANK, TEXTURE_CHECKER, TEXTURE_LEVELS, TEXTURE_MIP = range(7)
MAX_LEVELS = 32  # a 2³¹-texel side
TEXTURE_COLUMNS = TEXTURE_MIP + 3 * (MAX_LEVELS - 1)


@jit(inline=True)
def mip_level(levels, width, height, checker, footprint):
    """(level, blend) of a lookup over ``footprint`` (texture coordinates) in a texture of ``levels`` mip levels and
    width × height texels: (1 − blend) × level + blend × (level + 1), with λ = log2(footprint √(W H)) clamped to
    [0, levels − 1]; (0, 0) at magnification (λ ≤ 0), and for a checker, which filters level 0 itself."""
    texels = footprint * math.sqrt(width * height)
    if checker or not texels > 1.0:
        return 0, 0.0
    lod = math.log2(texels)
    if lod >= levels - 1:
        return max(levels - 1, 0), 0.0
    level = int(lod)
    return level, lod - level


@jit(inline=True)
def _odd_integral(x):
    """∫₀ˣ of the indicator of the odd texels ⌊t⌋ mod 2 = 1: a square wave's integral."""
    pairs = math.floor(0.5 * x)
    return pairs + min(max(x - 2.0 * pairs - 1.0, 0.0), 1.0)


@jit(inline=True)
def _checker_weight(x, box):
    """The share of a box of ``box`` texels centred at x that falls on odd texels (columns or rows 1 of a 2 × 2
    checker); exactly 0 or 1 where the box lies within one texel."""
    low, high = x - 0.5 * box, x + 0.5 * box
    if math.floor(low) == math.floor(high):
        return float(min(int(x), 1))  # x in [0, 2]: the nearest texel, as x = 2 (u just below a wrap) rounds
    return (_odd_integral(high) - _odd_integral(low)) / box


@jit(inline=True)
def texel_corners(offset, width, height, checker, u, v, box):
    """The flat texel indices i00, i01, i10, i11 (row, column) that a texture level (its offset, width, height and
    checker flag, as scalars: an inlined helper's array arguments cost a reference count each call) blends at (u, v),
    wrapped into [0, 1)², and the blend's tx, ty: the value there is
    (1 − ty) ((1 − tx) x00 + tx x01) + ty ((1 − tx) x10 + tx x11), bilinear between the four nearest texel
    centres. A checker's four texels are its own, tx and ty the shares of odd columns and rows in a box of ``box``
    texels about (u, v), the box filter in closed form (the nearest texel where the box lies in one). v = 1 is the
    top row (row 0)."""
    u = u if math.isfinite(u) else 0.0
    v = v if math.isfinite(v) else 0.0
    x, y = (u - math.floor(u)) * width, (1.0 - (v - math.floor(v))) * height
    if checker:
        box = max(box, 0.0)
        return offset, offset + 1, offset + 2, offset + 3, _checker_weight(x, box), _checker_weight(y, box)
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
def level_column(level):
    """The layout column of mip level ``level``'s first texel (its width and height follow)."""
    return TEXTURE_OFFSET if level == 0 else TEXTURE_MIP + 3 * (level - 1)


@jit(inline=True)
def level_corners(layout, t, level, u, v, footprint):
    """texel_corners of mip level ``level`` of texture t at (u, v), over ``footprint`` (texture coordinates)."""
    column = level_column(level)
    width = int(layout[t, column + 1])
    return texel_corners(int(layout[t, column]), width, int(layout[t, column + 2]), layout[t, TEXTURE_CHECKER] > 0.0,
                         u, v, footprint * width)


@jit(inline=True)
def texture_level(layout, t, footprint):
    """mip_level of texture t over ``footprint``."""
    return mip_level(int(layout[t, TEXTURE_LEVELS]), layout[t, TEXTURE_WIDTH], layout[t, TEXTURE_HEIGHT],
                     layout[t, TEXTURE_CHECKER] > 0.0, footprint)


@jit(inline=True)
def texel_coefficients(layout, texels, t, u, v, footprint, out, i):
    """out[i, :rank] = the coefficients of texture t at (u, v), wrapped into [0, 1)², filtered over ``footprint``
    (texture coordinates): trilinear between two mip levels, bilinear in each (texel_corners), or a checker's box
    filter. v = 1 is the top row (row 0), v = 0 the bottom."""
    rank = int(layout[t, TEXTURE_RANK])
    level, blend = texture_level(layout, t, footprint)
    i00, i01, i10, i11, tx, ty = level_corners(layout, t, level, u, v, footprint)
    for k in range(rank):
        out[i, k] = bilinear(texels[i00, k], texels[i01, k], texels[i10, k], texels[i11, k], tx, ty)
    if blend > 0.0:
        i00, i01, i10, i11, tx, ty = level_corners(layout, t, level + 1, u, v, footprint)
        for k in range(rank):
            out[i, k] = (1.0 - blend) * out[i, k] + blend * bilinear(texels[i00, k], texels[i01, k], texels[i10, k],
                                                                     texels[i11, k], tx, ty)
