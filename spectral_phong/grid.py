"""Uniform wavelength grids.

Every spectral quantity is sampled on a ``WavelengthGrid`` before it enters a
kernel. The reference grid is the CIE 1931 2° table's own: 360–830 nm at 1 nm
(471 samples). Sums over a grid use the rectangle rule Σ f(λ_i) Δλ, the
convention of docs/colorimetry.md.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from ._types import FloatArray

__all__ = ["REFERENCE_GRID", "WavelengthGrid"]


@dataclass(frozen=True)
class WavelengthGrid:
    """Uniform samples start_nm, start_nm + step_nm, …, stop_nm (inclusive)."""

    start_nm: float
    stop_nm: float
    step_nm: float

    def __post_init__(self) -> None:
        values = (self.start_nm, self.stop_nm, self.step_nm)
        if not all(np.isfinite(v) for v in values):
            raise ValueError(f"wavelength grid bounds must be finite, got {values}")
        if self.step_nm <= 0 or self.stop_nm < self.start_nm:
            raise ValueError(
                f"wavelength grid needs step_nm > 0 and stop_nm >= start_nm, got {values}"
            )
        count = (self.stop_nm - self.start_nm) / self.step_nm
        if abs(count - round(count)) > 1e-9 * max(1.0, count):
            raise ValueError(
                f"step_nm={self.step_nm} does not divide {self.start_nm}–{self.stop_nm} nm evenly"
            )

    @cached_property
    def wavelengths(self) -> FloatArray:
        """(L,) sample wavelengths, nm."""
        count = round((self.stop_nm - self.start_nm) / self.step_nm) + 1
        samples = self.start_nm + self.step_nm * np.arange(count, dtype=np.float64)
        samples.setflags(write=False)
        return samples

    @property
    def size(self) -> int:
        return int(self.wavelengths.size)

    def __len__(self) -> int:
        return self.size


REFERENCE_GRID = WavelengthGrid(360.0, 830.0, 1.0)
