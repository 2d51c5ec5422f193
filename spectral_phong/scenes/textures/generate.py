"""Writes the ColorChecker textures of the built-in ``textured`` scene and its chart mesh.

    python spectral_phong/scenes/textures/generate.py

- colorchecker.exr: the 24 ColorChecker N Ohta reflectances (colour-science), 380–780 nm every
  5 nm as they are published, as a reflective spectral EXR (``T.<λ>nm`` channels, [Fichet2021]);
- colorchecker.png: the same chart as an 8-bit sRGB image, each patch its colour under D65
  (linear sRGB clipped to [0, 1], encoded, rounded): what a photograph of the chart holds;
- ../models/chart.ply: a quad of the chart's aspect, 1 unit high, with texture coordinates.

Patches are PATCH × PATCH texels on a frame of BORDER texels of reflectance FRAME.
"""

from pathlib import Path

import colour
import imagecodecs
import numpy as np
import OpenEXR
import pyvista

from spectral_phong.colorimetry import integration_weights
from spectral_phong.grid import REFERENCE_GRID
from spectral_phong.output import spectral_channel_name
from spectral_phong.report import PATCHES
from spectral_phong.spectra import spectrum

PATCH, BORDER, FRAME = 16, 4, 0.03
HERE = Path(__file__).resolve().parent


def chart(values: np.ndarray, frame: np.ndarray) -> np.ndarray:
    """(H, W, C) the 6 × 4 chart with one (24, C) row of ``values`` per patch, in reading order."""
    height, width = 4 * (PATCH + BORDER) + BORDER, 6 * (PATCH + BORDER) + BORDER
    image = np.broadcast_to(frame, (height, width, frame.size)).copy()
    for index, value in enumerate(values):
        row, column = divmod(index, 6)
        top, left = BORDER + row * (PATCH + BORDER), BORDER + column * (PATCH + BORDER)
        image[top:top + PATCH, left:left + PATCH] = value
    return image


def main() -> None:
    patches = colour.SDS_COLOURCHECKERS["ColorChecker N Ohta"]
    wavelengths = patches[PATCHES[0]].wavelengths
    reflectances = np.array([patches[name].values for name in PATCHES])
    cube = chart(reflectances, np.full(wavelengths.size, FRAME)).astype(np.float32)
    channels = {spectral_channel_name(w).replace("S0.", "T.", 1): np.ascontiguousarray(cube[:, :, i])
                for i, w in enumerate(wavelengths)}
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage,
              "spectralLayoutVersion": "1.0", "source": "ColorChecker N Ohta (1997) via colour-science"}
    with OpenEXR.File(header, channels) as exr:
        exr.write(str(HERE / "colorchecker.exr"))

    d65 = spectrum("illuminant:D65").on_grid(REFERENCE_GRID)
    weights = d65[:, None] * integration_weights(REFERENCE_GRID, white=d65)  # Y = 1 for the white diffuser
    on_grid = np.array([spectrum(f"colorchecker:{name}").on_grid(REFERENCE_GRID) for name in PATCHES])
    linear = np.clip(colour.XYZ_to_RGB(on_grid @ weights, "sRGB", apply_cctf_encoding=False), 0.0, 1.0)
    encoded = np.round(255.0 * colour.cctf_encoding(chart(linear, np.full(3, FRAME)), function="sRGB"))
    (HERE / "colorchecker.png").write_bytes(imagecodecs.png_encode(encoded.astype(np.uint8)))

    aspect = (6 * (PATCH + BORDER) + BORDER) / (4 * (PATCH + BORDER) + BORDER)
    quad = pyvista.Plane(direction=(0, 0, 1), i_size=aspect, j_size=1.0, i_resolution=1, j_resolution=1)
    quad.texture_map_to_plane(inplace=True)
    quad.save(HERE.parent / "models" / "chart.ply")


if __name__ == "__main__":
    main()
