"""Which sRGB → reflectance uplift an image texture should use, by measurement.

    python benchmarks/uplift_choice.py

For the 24 ColorChecker N Ohta patches: the measured reflectance's linear sRGB under D65
(clipped to [0, 1], as an 8-bit texture holds it), uplifted back to a reflectance by each of
colour-science's recoveries, then measured four ways:

- round trip: ΔE2000 between the uplift's colour under D65 and the texel's (CIELAB of D65);
- metamerism: ΔE2000 between the uplift and the measured patch under FL11 (CIELAB of FL11),
  how wrong an RGB texture goes under a fluorescent lamp;
- smoothness: the mean |second difference| of the reflectance per nm² on the 1 nm grid;
- bounds and cost: the reflectance's range, and the seconds per texel.
"""

import time

import colour
import numpy as np

from spectral_phong.colorimetry import delta_e_2000
from spectral_phong.grid import REFERENCE_GRID
from spectral_phong.report import PATCHES
from spectral_phong.scene import Scene
from spectral_phong.spectra import spectrum

SHAPE = colour.SpectralShape(REFERENCE_GRID.start_nm, REFERENCE_GRID.stop_nm, REFERENCE_GRID.step_nm)
CMFS = colour.MSDS_CMFS["CIE 1931 2 Degree Standard Observer"].copy().align(SHAPE)


def xyz_under(reflectance: np.ndarray, lamp: str) -> np.ndarray:
    """XYZ (Y = 1 for the perfect diffuser) of a reflectance on the 1 nm grid under a library lamp."""
    light = spectrum(f"illuminant:{lamp}").on_grid(REFERENCE_GRID)
    weights = light[:, None] * CMFS.values
    return reflectance @ weights / weights[:, 1].sum()


def white(lamp: str) -> np.ndarray:
    return Scene.from_dict({"lights": [{"type": "directional", "direction": [0, 0, 1], "spectrum": f"illuminant:{lamp}"}]}).white_xyz()


def jakob2019(rgb: np.ndarray) -> np.ndarray:
    xyz = colour.RGB_to_XYZ(rgb, "sRGB")
    sd = colour.recovery.XYZ_to_sd_Jakob2019(xyz, cmfs=CMFS, illuminant=colour.SDS_ILLUMINANTS["D65"].copy().align(SHAPE))
    return sd.copy().align(SHAPE).values


def mallett2019(rgb: np.ndarray) -> np.ndarray:
    return colour.recovery.RGB_to_sd_Mallett2019(rgb).copy().align(SHAPE).values


def main() -> None:
    measured = np.array([spectrum(f"colorchecker:{patch}").on_grid(REFERENCE_GRID) for patch in PATCHES])
    texels = np.clip(colour.XYZ_to_RGB(xyz_under(measured, "D65"), "sRGB", apply_cctf_encoding=False), 0.0, 1.0)
    d65, fl11 = white("D65"), white("FL11")
    print(f"{len(PATCHES)} ColorChecker patches, their linear sRGB under D65 uplifted back (ΔE2000 mean / max):")
    print(f"{'uplift':<14} {'round trip D65':>16} {'vs measured, FL11':>18} {'smoothness':>11} {'range':>14} {'s/texel':>8}")
    for name, uplift in (("Jakob 2019", jakob2019), ("Mallett 2019", mallett2019)):
        started = time.perf_counter()
        spectra = np.array([uplift(rgb) for rgb in texels])
        seconds = (time.perf_counter() - started) / len(texels)
        texel_xyz = colour.RGB_to_XYZ(texels, "sRGB")
        round_trip = delta_e_2000(xyz_under(spectra, "D65"), texel_xyz, d65)
        metamerism = delta_e_2000(xyz_under(spectra, "FL11"), xyz_under(measured, "FL11"), fl11)
        smoothness = float(np.abs(np.diff(spectra, 2, axis=1)).mean())
        print(f"{name:<14} {round_trip.mean():7.3f} / {round_trip.max():6.3f} {metamerism.mean():8.2f} / {metamerism.max():6.2f} "
              f"{smoothness:11.2e} {spectra.min():6.3f}–{spectra.max():5.3f} {seconds:8.4f}")


if __name__ == "__main__":
    main()
