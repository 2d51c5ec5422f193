"""Named test tolerances, each with its reason."""

# The contract's bound for our integration vs colour-science's on the same 1 nm data; the
# actual gap is float64 reordering of a 471-term sum, about 1e-15 relative.
INTEGRATION_REL = 1e-9

# Fused per-wavelength kernel vs the plain-numpy oracle: the same products summed in
# a different order (471 wavelengths × a few lights), about L·eps ≈ 1e-13 relative.
KERNEL_REL = 1e-11

# An absolute floor for relative comparisons of quantities that are exactly zero in
# theory (black background, XYZ of an unlit pixel) but carry float64 rounding.
ZERO_ABS = 1e-14

# Unit vectors and distances from the ray caster vs a plain-numpy quadratic solver:
# float64 rounding of a few dozen operations on O(10) coordinates.
GEOMETRY_ABS = 1e-9

# The same XYZ rendered two geometric ways (camera tilted, moved away): the
# geometry changes the rounding of N·L = cos θ, 1e-15, and nothing else.
INVARIANCE_REL = 1e-12

# Shadow boundary: pixels whose sample point is within this many pixel widths of the
# analytic umbra edge are not classified (the edge passes through them).
SHADOW_EDGE_PIXELS = 1.5

# Specular peak position: the brightest pixel is the one whose centre is nearest the
# mirror point, so it lies within one pixel of it (√2 on a diagonal).
PEAK_PIXELS = 1.5

# EXR channels are float32: relative rounding 2^-24 ≈ 6e-8.
FLOAT32_REL = 1.2e-7

# Fresnel reflectance from two algebraic forms (complex vs real arithmetic) of the
# same closed form: float64 rounding of a few dozen operations, ≈ 1e-15.
FRESNEL_ABS = 1e-12

# BK7's dispersion tilts F(θ, λ) by about 4% across the visible (n 1.53 → 1.51), so a
# dielectric highlight's chromaticity departs from the light's: measured 1.9e-3 in xy
# under illuminant A at 35–40°.
DISPERSION_XY = 4e-3

# Midpoint rule on a 600 × 1200 hemisphere grid: the lobe cos^n with n ≤ 100 spans
# ≥ 10 θ cells; measured error < 1e-4, allowed 1e-3.
ALBEDO_QUADRATURE_REL = 1e-3

# factorized vs reference: the same products summed in another order (XYZ of each
# product, then a handful of weighted sums), float64: ≈ 1e-13 relative; the bound the method's exactness is held to.
FACTORIZED_REL = 1e-9

# The exact-Fresnel tables are built to this absolute error in F (fresnel.FRESNEL_TABLE_ERROR,
# linear interpolation in cos θ, its interval count chosen per scene); XYZ of a lobe scales with F ≤ 1.
FRESNEL_TABLE_REL = 1e-4

# Gauss rules integrate degree ≤ 2n − 1 exactly: what remains is float64 rounding of the
# recurrence and eigen-decomposition, ≈ 1e-12 relative.
QUADRATURE_EXACT_REL = 1e-9

# Hero estimates: 4096 pixels of one expectation; 4 standard errors on each of X, Y, Z
# (three tests at once: a false alarm has probability ≈ 3 × 6e-5 per sample count).
HERO_STANDARD_ERRORS = 4.0

# A 256 × 256 pyvista sphere with Phong shading against the analytic sphere,
# mean ΔE2000 over interior pixels (the facets' flat patches shift positions and normals).
MESH_SPHERE_DELTA_E = 0.3

# A texture of one spectrum against the same spectrum untextured: its rank-1 basis times its
# coefficient rebuilds the spectrum to float64 rounding, ≈ 1e-16 relative per sample.
TEXTURE_CONSTANT_ABS = 1e-12

# A texel's colour from the kernels against the one computed in numpy from the texture's
# basis: the same products summed in another order, ≈ 1e-13; the ΔE2000 of that is ≈ 1e-9.
TEXTURE_DELTA_E_ABS = 1e-6

# Recursion, textures and reports (tests/test_planted_bugs.py).

# A render against a closed form of the same spectral sums (XYZ of a spectrum times weights that the test computes
# from the documents' formulas): float64 rounding of 471-term sums and a few products, measured ≤ 4e-15 relative.
CLOSED_FORM_REL = 1e-12

# The truncation bound is the exact weight of the branches not traced times an upper bound of their radiance; what
# a render may exceed it by is float64 rounding of the sums (validation/glass_furnace.py holds it to the same 1e-12).
BOUND_ROUNDING_ABS = 1e-12

# docs/methods.md ("Recursion", adaptive): an interval between two traced 1 nm paths is interpolated only where the
# ends' terms predict the midpoint's traced radiance to 2.5e-3 (relative); the parabola through the three then errs
# by a fraction of that. So a pixel through the dispersive glass stays within it of reference, relative to its Y
# (measured 5e-6 with the renderer's check, 4.7e-3 with the check 100 times looser).
ADAPTIVE_MIDPOINT_REL = 2.5e-3

# The same through-the-prism bound tests/test_transport.py holds adaptive to: a tenth of auto's default tolerance
# (measured 2.7e-4 on the absorption band, 0.39 with the midpoint check 100 times looser).
ADAPTIVE_DELTA_E = 0.01

# A checker landing this close (in squares) to an edge is not classified: the renderer starts each secondary ray a
# small lift past its surface, along the ray, so only rounding moves its landing (the nearest here: 3e-3 squares).
CHECKER_EDGE_SQUARES = 1e-6

# Report tables print 3 significant digits (.3g): a printed value is within half a unit of its third digit.
TABLE_DIGITS_REL = 5e-3

# Others print 2 decimals (.2f): within half a unit of the second.
TABLE_DECIMALS_ABS = 5e-3

# The kernels run as Python (NUMBA_DISABLE_JIT=1) against the same kernels compiled: the same float64 operations in
# the same order (fastmath off, so no contraction into fused multiply-adds), with libm's functions on both sides:
# rounding at most, measured bit for bit equal.
NO_JIT_REL = 1e-12

# Texture filtering (tests/test_texture.py). A checker box-filtered over b squares on each axis has a share of its
# B squares within 1/(2b²) of ½ (each axis's share is within 1/(2b) of ½, and B is where exactly one axis is odd); the
# bound itself is exact, so it is allowed float64 rounding of the render's sums on top, relative to the A–B contrast.
FILTER_ROUNDING = 1e-9

# The floor seen in a mirror ball or through a glass ball where the path lands ≥ 8 units away (minified: the cone
# covers dozens of squares there): the share of B within this of ½. The box filter's bound there is below 1e-4; the
# glass's Fresnel-reflected and internal branches land on the same far floor or in the black sky, so they move it
# little; unfiltered, each such pixel reads one square, a share of 0 or 1, ½ away.
MINIFIED_SHARE = 0.01

# The top of a mip pyramid is the mean of a texture's texels (each level an area average of the one below): a floor
# read there renders as the floor of the texels' mean spectrum, to float64 rounding of 256-texel means and of the
# basis sums (≈ 1e-14 relative).
MIP_MEAN_REL = 1e-9
