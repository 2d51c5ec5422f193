"""spectral_phong: per-wavelength Phong illumination, CIE colorimetry and spectral images."""

from .colorimetry import spectral_to_xyz, xyz_to_srgb
from .grid import REFERENCE_GRID, WavelengthGrid
from .render import RenderResult, render
from .scene import Scene, SceneError, load_scene
from .spectra import Spectrum, SpectrumError, load_spectrum, spectrum

__all__ = [
    "REFERENCE_GRID",
    "RenderResult",
    "Scene",
    "SceneError",
    "Spectrum",
    "SpectrumError",
    "WavelengthGrid",
    "load_scene",
    "load_spectrum",
    "render",
    "spectral_to_xyz",
    "spectrum",
    "xyz_to_srgb",
]
