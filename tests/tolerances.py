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

# The exact-Fresnel tables are built to this absolute error in F (methods.FRESNEL_TABLE_ERROR,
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
