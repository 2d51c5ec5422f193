"""Writes colour_tables.npz and colour_tables.json: the colour-science tables a render reads.

    python spectra/generate.py

colour-science stays their source; a render reads this copy so that it need not import colour-science
(about a second of start-up, most of it its plotting subpackage). Each array is colour-science's own float64
values on its own wavelengths; the JSON lists each family's names, in the archive's order, and where each
table comes from. tests/test_tables.py regenerates both and compares them with colour-science's arrays.
"""

import json
import zipfile
from pathlib import Path
from typing import Any

import colour
import numpy as np

HERE = Path(__file__).resolve().parent
OBSERVERS = ("CIE 1931 2 Degree Standard Observer", "CIE 1964 10 Degree Standard Observer")
COLORCHECKER = "ColorChecker N Ohta"


def _spectral(family: str, table: Any, names: list[str], arrays: dict[str, np.ndarray]) -> list[str]:
    """A family's spectra end to end (a few arrays read faster than one per spectrum): spectrum i is rows
    offsets[i]:offsets[i + 1] of ``<family>.wavelengths`` and ``<family>.values``."""
    wavelengths = [np.asarray(table[name].wavelengths, dtype=np.float64) for name in names]
    arrays[f"{family}.wavelengths"] = np.concatenate(wavelengths)
    arrays[f"{family}.values"] = np.concatenate([np.asarray(table[name].values, dtype=np.float64) for name in names])
    arrays[f"{family}.offsets"] = np.cumsum([0] + [w.size for w in wavelengths])
    return names


def tables() -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """The archive's arrays by key, and the JSON index: names, colour-science attribute and references."""
    arrays: dict[str, np.ndarray] = {}
    mallett = colour.recovery.MSDS_BASIS_FUNCTIONS_sRGB_MALLETT2019
    srgb = colour.RGB_COLOURSPACES["sRGB"]
    arrays["srgb.matrix_XYZ_to_RGB"] = np.asarray(srgb.matrix_XYZ_to_RGB, dtype=np.float64)
    arrays["srgb.whitepoint"] = np.asarray(srgb.whitepoint, dtype=np.float64)
    arrays["bradford.matrix"] = np.asarray(colour.adaptation.CAT_BRADFORD, dtype=np.float64)
    index = {
        "generator": "spectra/generate.py",
        "colour-science": colour.__version__,
        "licence": "BSD-3-Clause (colour-science datasets)",
        "cmfs": {"names": _spectral("cmfs", colour.MSDS_CMFS, list(OBSERVERS), arrays),
                 "colour": "colour.MSDS_CMFS", "references": "CIE 015:2018 and CVRL tables, as colour-science ships them"},
        "illuminants": {"names": _spectral("illuminants", colour.SDS_ILLUMINANTS, list(colour.SDS_ILLUMINANTS), arrays),
                        "colour": "colour.SDS_ILLUMINANTS",
                        "references": "CIE 015:2018, CIE 15:2004 tables, ISO 7589:2002 (colour-science's sources)"},
        "colorchecker": {"names": _spectral("colorchecker", colour.SDS_COLOURCHECKERS[COLORCHECKER],
                                            list(colour.SDS_COLOURCHECKERS[COLORCHECKER]), arrays),
                         "colour": f"colour.SDS_COLOURCHECKERS['{COLORCHECKER}']", "references": "Ohta (1997)"},
        "mallett2019": {"names": _spectral("mallett2019", {"sRGB": mallett}, ["sRGB"], arrays), "columns": list(mallett.labels),
                        "colour": "colour.recovery.MSDS_BASIS_FUNCTIONS_sRGB_MALLETT2019",
                        "references": "Mallett & Yuksel (2019), doi:10.2312/SR.20191216"},
        "srgb": {"colour": "colour.RGB_COLOURSPACES['sRGB'] (matrix_XYZ_to_RGB, whitepoint)",
                 "references": "IEC 61966-2-1:1999"},
        "bradford": {"colour": "colour.adaptation.CAT_BRADFORD", "references": "Lindbloom (2009), Chromatic Adaptation"},
    }
    return arrays, index


def write_npz(path: Path, arrays: dict[str, np.ndarray]) -> None:
    """np.savez_compressed with a fixed date on every member, so that the same tables give the same bytes."""
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as archive:
        for key, array in arrays.items():
            member = zipfile.ZipInfo(f"{key}.npy", date_time=(1980, 1, 1, 0, 0, 0))
            member.compress_type = zipfile.ZIP_DEFLATED
            with archive.open(member, "w", force_zip64=True) as stream:
                np.lib.format.write_array(stream, array, allow_pickle=False)


def main(folder: Path = HERE) -> None:
    arrays, index = tables()
    write_npz(folder / "colour_tables.npz", arrays)
    (folder / "colour_tables.json").write_text(json.dumps(index, indent=1, ensure_ascii=False) + "\n")


if __name__ == "__main__":
    main()
