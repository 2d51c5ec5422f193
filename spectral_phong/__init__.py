"""spectral_phong: per-wavelength Phong illumination, CIE colorimetry and spectral images.

The names below load their modules on first use, so that ``import spectral_phong`` (and the
command line's help and listings) do not pay for colour-science, numba and the kernels.
"""

from importlib import import_module
from typing import Any

_HOMES = {
    "REFERENCE_GRID": "grid",
    "RenderResult": "pipeline",
    "Scene": "scene",
    "SceneError": "scene",
    "Spectrum": "spectra",
    "SpectrumError": "spectra",
    "WavelengthGrid": "grid",
    "Override": "scene",
    "load_scene": "scene",
    "load_spectrum": "spectra",
    "render": "pipeline",
    "spectral_to_xyz": "colorimetry",
    "spectrum": "spectra",
    "with_lamp": "scene",
    "xyz_to_srgb": "colorimetry",
}
__all__ = sorted(_HOMES)

def __getattr__(name: str) -> Any:
    if name not in _HOMES:
        raise AttributeError(f"module 'spectral_phong' has no attribute {name!r}")
    value = getattr(import_module(f".{_HOMES[name]}", __name__), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_HOMES))
