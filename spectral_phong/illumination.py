"""Lights, materials and attenuation of the Phong illumination model.

Notation (kernel symbol → public name): k_a, k_d, k_s → PhongMaterial.k_a/k_d/k_s;
n → PhongMaterial.shininess; O_d → PhongMaterial.diffuse; I_a → AmbientLight;
I_p → PointLight/DirectionalLight spectrum × intensity; f_att → Attenuation;
W(θ, λ) → PhongMaterial.specular with PhongMaterial.ior (see spectral_phong.fresnel).
Coefficients k_a, k_d, k_s are in 0–1; intensities are ≥ 0 multipliers of the
(unit-luminance) library spectra.

    I_λ = I_aλ k_a O_dλ + Σ_p S_p f_att,p I_pλ [k_d O_dλ (N·L_p) + W_p(θ, λ) (R_p·V)^n]

([Phong1975]; [Foley1990] §16.1; the lecture, "Phong illumination model".) The
``normalized`` model multiplies the lobe by (N·L)(n + 2)/2: the modified Phong BRDF
f = k_d/π + k_s (n + 2)/(2π) cos^n α of [LafortuneWillems1994] and [Lewis1994], whose
directional albedo never exceeds k_d + k_s (the π is absorbed into I_p as in the
classic form). ``diffuse_fresnel`` models light that is reflected at the surface
not entering the body: it weights the diffuse term by 1 − F(θ_i) on the way in
only; it does not model the exit Fresnel loss, internal reflection or the
coupling of the two, so it is not reciprocal.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from ._kernels import phong as _phong
from ._types import FloatArray
from .fresnel import RefractiveIndex, normal_incidence_reflectance
from .grid import WavelengthGrid
from .schema import Rule, RuleError, check_fields, rule
from .spectra import Spectrum
from .texture import Texture

__all__ = [
    "ATTENUATION_MODELS",
    "AmbientLight",
    "Attenuation",
    "DirectionalLight",
    "LOBE_MODELS",
    "PhongMaterial",
    "SPECULAR_MODES",
    "Background",
    "PointLight",
    "ShadingConstants",
]

ATTENUATION_MODELS = {
    "none": _phong.ATTENUATION_NONE,  # f_att = 1 (distant lights)
    "offset": _phong.ATTENUATION_OFFSET,  # 1/(C + U), the lecture's ad-hoc form
    "inverse_square": _phong.ATTENUATION_INVERSE_SQUARE,  # 1/U², a physical point source
    "foley": _phong.ATTENUATION_FOLEY,  # min(1, 1/(c1 + c2 U + c3 U²)), [Foley1990] §16.1
}


@dataclass(frozen=True)
class Attenuation:
    """Distance attenuation f_att(U); ``c1`` is the offset C of the ``offset`` form."""

    model: str = rule("model", "choice", "none", "none, offset, inverse_square or foley", choices=tuple(ATTENUATION_MODELS))
    c1: float = rule("c1", "number", 0.0, "foley: the constant term (offset: see c)", low=0.0)
    c2: float = rule("c2", "number", 0.0, "foley: the linear term", low=0.0)
    c3: float = rule("c3", "number", 0.0, "foley: the quadratic term", low=0.0)

    def __post_init__(self) -> None:
        check_fields(self)

    def as_row(self) -> FloatArray:
        """The kernels' attenuation row (columns ATTENUATION_* of _kernels/phong.py)."""
        row = np.zeros(_phong.ATTENUATION_COLUMNS)
        row[_phong.ATTENUATION_MODEL] = ATTENUATION_MODELS[self.model]
        row[_phong.ATTENUATION_C1], row[_phong.ATTENUATION_C2], row[_phong.ATTENUATION_C3] = self.c1, self.c2, self.c3
        return row


SPECULAR_MODES = {
    "constant": _phong.SPECULAR_CONSTANT,  # W = k_s, the lecture's Phong
    "schlick": _phong.SPECULAR_SCHLICK,  # W = k_s F_schlick(θ, λ)
    "dielectric": _phong.SPECULAR_EXACT,  # W = k_s F(θ, λ), real IOR
    "conductor": _phong.SPECULAR_EXACT,  # W = k_s F(θ, λ), complex IOR
}
LOBE_MODELS = {"classic": _phong.MODEL_CLASSIC, "normalized": _phong.MODEL_NORMALIZED}


@dataclass(frozen=True)
class PhongMaterial:
    """A Phong material: O_d (reflectance, 0–1), k_a, k_d, k_s in 0–1, n = shininess ≥ 0.

    ``specular`` picks W(θ, λ) (``SPECULAR_MODES``) with ``ior`` its refractive index;
    ``model`` is ``classic`` or ``normalized`` (energy-conserving modified Phong);
    ``diffuse_fresnel`` weights the diffuse term by 1 − F(θ, λ); ``texture``, where given,
    is O_d(u, v) and ``diffuse`` is then zero. Beyond direct light (docs/equation.md, "Recursion"):
    ``k_r`` a mirror weighted by W_r (1, or F of ``ior``), ``k_t`` a dielectric of refractive index
    ``refraction_ior`` with ``absorption`` σ_λ inside, and ``emission`` × ``emission_intensity`` E_λ.
    """

    name: str = rule("name", "string", help="what objects call it")
    diffuse: Spectrum = rule("diffuse", "spectrum", "constant:0.8", "O_d, the diffuse reflectance spectrum",
                               low=0.0, high=1.0)
    k_a: float = rule("k_a", "number", 1.0, "ambient coefficient", low=0.0, high=1.0)
    k_d: float = rule("k_d", "number", 0.7, "diffuse coefficient", low=0.0, high=1.0)
    k_s: float = rule("k_s", "number", 0.3, "specular coefficient", low=0.0, high=1.0)
    shininess: float = rule("n", "number", 40.0, "specular exponent of (R·V)^n", low=0.0)
    specular: str = rule("specular", "specular", "constant", "W(θ, λ): constant, schlick, or a Fresnel table (below)",
                         field_default="constant")
    model: str = rule("model", "choice", "classic", "classic Phong or the energy-conserving normalized lobe",
                      choices=tuple(LOBE_MODELS))
    ior: RefractiveIndex | None = None
    diffuse_fresnel: bool = rule("diffuse_fresnel", "boolean", False,
                                 "weight the diffuse term by 1 − F(θ, λ) (schlick or dielectric W only)")
    texture: Texture | None = None
    k_r: float = rule("k_r", "number", 0.0, "mirror coefficient: k_r W_r(θ_v, λ) of the mirror ray's radiance", low=0.0, high=1.0)
    k_t: float = rule("k_t", "number", 0.0, "transmission coefficient: a dielectric of refractive index ior", low=0.0, high=1.0)
    refraction_ior: RefractiveIndex | None = rule("ior", "ior", None, "k_t: the dielectric's refractive index n(λ), real "
                                                  "(a library name such as glass:BK7, a number, {cauchy = [A, B, …]} or "
                                                  "{wavelengths, n})", field_default=None)
    absorption: Spectrum | None = rule("absorption", "spectrum", None, "k_t: σ_λ, absorption per scene unit inside "
                                       "(Beer–Lambert; default none)", field_default=None, low=0.0)
    emission: Spectrum | None = rule("emission", "spectrum", None, "E_λ, the radiance it emits (default none)",
                                     field_default=None, low=0.0)
    emission_intensity: float = rule("emission_intensity", "number", 1.0, "multiplier of the emission", low=0.0)

    def __post_init__(self) -> None:
        check_fields(self)
        if self.k_r + self.k_t > 1.0:
            raise RuleError("k_t", f"k_r + k_t must be at most 1, got {self.k_r:g} + {self.k_t:g}")
        if self.k_t > 0.0 and self.refraction_ior is None:
            raise RuleError("ior", "k_t > 0 needs the refractive index of the dielectric")
        if self.refraction_ior is not None and not self.refraction_ior.is_dielectric:
            raise RuleError("ior", f"{self.refraction_ior.name or 'this IOR'} has k > 0: a conductor does not transmit")
        if self.absorption is not None:
            if self.k_t == 0.0:
                raise RuleError("absorption", "absorption is inside a dielectric: it needs k_t > 0")
            if np.any(self.absorption.values < 0.0) or np.any(self.absorption.line_powers < 0.0):
                lowest = float(np.min(np.concatenate([self.absorption.values, self.absorption.line_powers])))
                raise RuleError("absorption", f"must be ≥ 0 at every wavelength, got a minimum of {lowest:g}")
        if self.specular not in SPECULAR_MODES:
            raise RuleError("specular", f"expected one of {', '.join(SPECULAR_MODES)}, got {self.specular!r}")
        if self.specular != "constant" and self.ior is None:
            raise RuleError("specular", f"'{self.specular}' needs an ior")
        if self.diffuse_fresnel and self.specular not in ("schlick", "dielectric"):
            raise RuleError("diffuse_fresnel", "needs specular 'schlick' or { fresnel = \"dielectric\", ior = … }")

    @property
    def exact_fresnel(self) -> bool:
        """Whether W is the exact Fresnel reflectance of the IOR (not a closed form in F0)."""
        return SPECULAR_MODES[self.specular] == _phong.SPECULAR_EXACT

    @property
    def reflectances(self) -> tuple[Spectrum, ...]:
        """The spectra O_d is made of: the diffuse spectrum, or the texture's basis."""
        return self.texture.basis if self.texture is not None else (self.diffuse,)

    def coefficients(self, texture: int = -1) -> FloatArray:
        """The kernels' coefficient row (columns K_A … TEXTURE of _kernels/phong.py); ``texture`` the index of
        its texture among the scene's (-1: none)."""
        row = np.zeros(_phong.COEFFICIENTS)
        row[_phong.TEXTURE] = texture
        row[_phong.K_A], row[_phong.K_D], row[_phong.K_S], row[_phong.SHININESS] = self.k_a, self.k_d, self.k_s, self.shininess
        row[_phong.SPECULAR_MODE], row[_phong.LOBE_MODEL] = SPECULAR_MODES[self.specular], LOBE_MODELS[self.model]
        row[_phong.DIFFUSE_FRESNEL] = float(self.diffuse_fresnel)
        return row

    @property
    def recursive(self) -> bool:
        """Whether the material reflects or transmits a secondary ray, or emits (docs/equation.md, "Recursion")."""
        return self.k_r > 0.0 or self.k_t > 0.0 or self.emits

    @property
    def dispersive(self) -> bool:
        """Whether it refracts each wavelength its own way: k_t > 0 with an n(λ) that is not constant."""
        return self.k_t > 0.0 and self.refraction_ior is not None and bool(np.ptp(self.refraction_ior.n) > 0.0)

    @property
    def emits(self) -> bool:
        return self.emission is not None and self.emission_intensity > 0.0

    def ior_on_grid(self, grid: WavelengthGrid) -> tuple[FloatArray, FloatArray, FloatArray]:
        """(F0, n, k) on ``grid``; zeros for the constant W, which uses none of them."""
        if self.ior is None:
            zeros = np.zeros(grid.size)
            return zeros, zeros, zeros
        n, k = self.ior.on_grid(grid)
        return normal_incidence_reflectance(n, k), n, k


@dataclass(frozen=True)
class AmbientLight:
    """Uniform light from all directions, I_a = spectrum × intensity."""

    spectrum: Spectrum = rule("spectrum", "spectrum", "illuminant:D65", "I_a, the ambient spectrum", low=0.0)
    intensity: float = rule("intensity", "number", 0.0, "multiplier of the spectrum", low=0.0)

    def __post_init__(self) -> None:
        check_fields(self)


@dataclass(frozen=True)
class Background:
    """The radiance B_λ = spectrum × intensity of rays that leave the scene (intensity 0: black)."""

    spectrum: Spectrum = rule("spectrum", "spectrum", "illuminant:D65", "B, the spectrum of rays that leave the scene",
                              low=0.0)
    intensity: float = rule("intensity", "number", 0.0, "multiplier of the spectrum (0: black)", low=0.0)

    def __post_init__(self) -> None:
        check_fields(self)


# Keys that point and directional lights share.
_LIGHT_SPECTRUM = Rule("spectrum", "spectrum", "illuminant:D65", "I_p, the light's spectrum", low=0.0)
_LIGHT_INTENSITY = Rule("intensity", "number", 1.0, "multiplier of the spectrum", low=0.0)
_LIGHT_SHADOWS = Rule("shadows", "boolean", True, "cast shadow rays towards it")


@dataclass(frozen=True)
class PointLight:
    """A point source at ``position`` (world units)."""

    position: tuple[float, float, float] = rule("position", "vector", help="where it is (point lights)")
    spectrum: Spectrum = rule(_LIGHT_SPECTRUM)
    intensity: float = rule(_LIGHT_INTENSITY)
    attenuation: Attenuation = rule("attenuation", "attenuation", "none", "f_att: a model name or a table (below)",
                                    factory=Attenuation)
    shadows: bool = rule(_LIGHT_SHADOWS)

    def __post_init__(self) -> None:
        check_fields(self)


@dataclass(frozen=True)
class DirectionalLight:
    """A distant source; ``direction`` points from the scene towards the light."""

    direction: tuple[float, float, float] = rule("direction", "vector", help="towards the light (directional lights)",
                                                 nonzero=True)
    spectrum: Spectrum = rule(_LIGHT_SPECTRUM)
    intensity: float = rule(_LIGHT_INTENSITY)
    shadows: bool = rule(_LIGHT_SHADOWS)

    def __post_init__(self) -> None:
        check_fields(self)

    @property
    def attenuation(self) -> Attenuation:
        return Attenuation()


class ShadingConstants(NamedTuple):
    """The scalar constants of every shading kernel: coefficients (M, COEFFICIENTS), one
    PhongMaterial.coefficients row per material (textures numbered in material order), and
    attenuation (P, ATTENUATION_COLUMNS), one Attenuation.as_row per light."""

    coefficients: FloatArray
    attenuation: FloatArray

    @classmethod
    def of(cls, materials: tuple[PhongMaterial, ...], lights: tuple[PointLight | DirectionalLight, ...]) -> ShadingConstants:
        textured = np.cumsum([m.texture is not None for m in materials]) - 1
        rows = [m.coefficients(int(t) if m.texture is not None else -1) for m, t in zip(materials, textured, strict=True)]
        return cls(np.array(rows).reshape(-1, _phong.COEFFICIENTS),
                   np.array([light.attenuation.as_row() for light in lights]).reshape(-1, _phong.ATTENUATION_COLUMNS))
