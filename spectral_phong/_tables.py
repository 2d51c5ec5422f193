"""The colour-science tables a render reads, from the package data rather than colour-science itself.

``spectral_phong.data`` (the spectra/ folder) holds colour_tables.npz, colour-science's arrays as they are,
and colour_tables.json, their names and provenance; spectra/generate.py writes both from colour-science.
Importing colour-science costs about a second (its plotting subpackage loads matplotlib); reading these, milliseconds.
"""

from __future__ import annotations

import json
import re
import unicodedata
from functools import lru_cache
from importlib import resources
from typing import Any

import numpy as np

from ._types import FloatArray

__all__ = ["CMFS", "COLORCHECKER", "ILLUMINANTS", "MALLETT2019", "canonical_name", "stored_array", "stored_index", "stored_spectrum"]

CMFS, ILLUMINANTS, COLORCHECKER, MALLETT2019 = "cmfs", "illuminants", "colorchecker", "mallett2019"


@lru_cache(maxsize=1)
def _arrays() -> dict[str, np.ndarray]:
    with resources.files("spectral_phong.data").joinpath("colour_tables.npz").open("rb") as stream, np.load(stream) as npz:
        return {key: npz[key] for key in npz.files}


@lru_cache(maxsize=1)
def stored_index() -> dict[str, Any]:
    """colour_tables.json: the colour-science version, each family's names in order and each table's source."""
    return json.loads(resources.files("spectral_phong.data").joinpath("colour_tables.json").read_text(encoding="utf-8"))


def stored_spectrum(family: str, name: str) -> tuple[FloatArray, FloatArray]:
    """(wavelengths in nm, values) of ``name`` in ``family``, as colour-science has them (copies: callers own them)."""
    arrays = _arrays()
    offsets = arrays[f"{family}.offsets"]
    position = stored_index()[family]["names"].index(name)
    rows = slice(offsets[position], offsets[position + 1])
    return arrays[f"{family}.wavelengths"][rows].copy(), arrays[f"{family}.values"][rows].copy()


def stored_array(key: str) -> FloatArray:
    """A stored array by key: ``srgb.matrix_XYZ_to_RGB``, ``srgb.whitepoint`` (xy) or ``bradford.matrix``."""
    return _arrays()[key].copy()


def _slug(text: str) -> str:
    """colour.utilities.slugify: ASCII, lower case, runs of spaces and dashes as one dash."""
    ascii_text = unicodedata.normalize("NFKD", text).encode("ascii", "ignore").decode("ascii")
    return re.sub(r"[-\s]+", "-", re.sub(r"[^\w\s-]", "", ascii_text.lower())).strip("-_")


def canonical_name(key: str, names: list[str]) -> str | None:
    """The name ``key`` looks up in colour-science's CanonicalMapping of ``names`` (as given, lower case, slugified,
    or slugified without dashes and underscores), or None."""
    if key in names:
        return key
    for variant, form in ((key.lower(), str.lower), (key, _slug), (key, lambda name: re.sub("-|_", "", _slug(name)))):
        found = [name for name in names if form(name) == variant]
        if found:
            return found[-1]  # the last, as colour-science's dict of variants keeps it
    return None
