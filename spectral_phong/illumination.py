"""Lights, materials and attenuation of the Phong illumination model.

Notation (kernel symbol → public name): k_a, k_d, k_s → PhongMaterial.k_a/k_d/k_s;
n → PhongMaterial.shininess; O_d → PhongMaterial.diffuse; I_a → AmbientLight;
I_p → PointLight/DirectionalLight spectrum × intensity; f_att → Attenuation.
Coefficients k_a, k_d, k_s are in 0–1; intensities are ≥ 0 multipliers of the
(unit-luminance) library spectra.

    I_λ = I_aλ k_a O_dλ + Σ_p S_p f_att,p I_pλ [k_d O_dλ (N·L_p) + k_s (R_p·V)^n]

([Phong1975]; [Foley1990] §16.1, with W(θ) = k_s; the lecture, "Phong illumination model".)
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ._kernels import phong as _phong
from ._types import FloatArray
from .spectra import Spectrum

__all__ = [
    "ATTENUATION_MODELS",
    "AmbientLight",
    "Attenuation",
    "DirectionalLight",
    "PhongMaterial",
    "PointLight",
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
        return np.array([ATTENUATION_MODELS[self.model], self.c1, self.c2, self.c3], dtype=np.float64)


@dataclass(frozen=True)
class PhongMaterial:
    """A Phong material: O_d (reflectance, 0–1), k_a, k_d, k_s in 0–1, n = shininess ≥ 0."""

    name: str
    diffuse: Spectrum
    k_a: float = 1.0
    k_d: float = 0.7
    k_s: float = 0.3
    shininess: float = 40.0
    specular: str = "constant"
    model: str = "classic"

    def coefficients(self) -> FloatArray:
        return np.array([self.k_a, self.k_d, self.k_s, self.shininess], dtype=np.float64)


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
