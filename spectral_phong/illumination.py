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

from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from ._kernels import phong as _phong
from ._types import FloatArray
from .fresnel import RefractiveIndex, normal_incidence_reflectance
from .grid import WavelengthGrid
from .spectra import Spectrum

__all__ = [
    "ATTENUATION_MODELS",
    "AmbientLight",
    "Attenuation",
    "DirectionalLight",
    "LOBE_MODELS",
    "PhongMaterial",
    "SPECULAR_MODES",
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

    model: str = "none"
    c1: float = 0.0
    c2: float = 0.0
    c3: float = 0.0

    def __post_init__(self) -> None:
        if self.model not in ATTENUATION_MODELS:
            raise ValueError(f"attenuation model must be one of {sorted(ATTENUATION_MODELS)}, got '{self.model}'")
        if min(self.c1, self.c2, self.c3) < 0 or not np.all(np.isfinite([self.c1, self.c2, self.c3])):
            raise ValueError(f"attenuation constants must be finite and ≥ 0, got {self.c1, self.c2, self.c3}")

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
    ``diffuse_fresnel`` weights the diffuse term by 1 − F(θ, λ).
    """

    name: str
    diffuse: Spectrum
    k_a: float = 1.0
    k_d: float = 0.7
    k_s: float = 0.3
    shininess: float = 40.0
    specular: str = "constant"
    model: str = "classic"
    ior: RefractiveIndex | None = None
    diffuse_fresnel: bool = False

    def __post_init__(self) -> None:
        if self.specular not in SPECULAR_MODES:
            raise ValueError(f"specular must be one of {sorted(SPECULAR_MODES)}, got '{self.specular}'")
        if self.model not in LOBE_MODELS:
            raise ValueError(f"model must be one of {sorted(LOBE_MODELS)}, got '{self.model}'")
        if self.specular != "constant" and self.ior is None:
            raise ValueError(f"specular '{self.specular}' needs an ior")
        if self.diffuse_fresnel and self.specular == "constant":
            raise ValueError("diffuse_fresnel needs a Fresnel specular (schlick or dielectric)")

    @property
    def exact_fresnel(self) -> bool:
        """Whether W is the exact Fresnel reflectance of the IOR (not a closed form in F0)."""
        return SPECULAR_MODES[self.specular] == _phong.SPECULAR_EXACT

    def coefficients(self) -> FloatArray:
        """The kernels' coefficient row (columns K_A … DIFFUSE_FRESNEL of _kernels/phong.py)."""
        row = np.zeros(_phong.COEFFICIENTS)
        row[_phong.K_A], row[_phong.K_D], row[_phong.K_S], row[_phong.SHININESS] = self.k_a, self.k_d, self.k_s, self.shininess
        row[_phong.SPECULAR_MODE], row[_phong.LOBE_MODEL] = SPECULAR_MODES[self.specular], LOBE_MODELS[self.model]
        row[_phong.DIFFUSE_FRESNEL] = float(self.diffuse_fresnel)
        return row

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

    spectrum: Spectrum
    intensity: float = 0.0


@dataclass(frozen=True)
class PointLight:
    """A point source at ``position`` (world units)."""

    position: tuple[float, float, float]
    spectrum: Spectrum
    intensity: float = 1.0
    attenuation: Attenuation = field(default_factory=Attenuation)
    shadows: bool = True


@dataclass(frozen=True)
class DirectionalLight:
    """A distant source; ``direction`` points from the scene towards the light."""

    direction: tuple[float, float, float]
    spectrum: Spectrum
    intensity: float = 1.0
    shadows: bool = True

    @property
    def attenuation(self) -> Attenuation:
        return Attenuation()


class ShadingConstants(NamedTuple):
    """The scalar constants of every shading kernel: coefficients (M, COEFFICIENTS), one
    PhongMaterial.coefficients row per material, and attenuation (P, ATTENUATION_COLUMNS),
    one Attenuation.as_row per light."""

    coefficients: FloatArray
    attenuation: FloatArray

    @classmethod
    def of(cls, materials: tuple[PhongMaterial, ...], lights: tuple[PointLight | DirectionalLight, ...]) -> ShadingConstants:
        return cls(np.array([m.coefficients() for m in materials]).reshape(-1, _phong.COEFFICIENTS),
                   np.array([light.attenuation.as_row() for light in lights]).reshape(-1, _phong.ATTENUATION_COLUMNS))
