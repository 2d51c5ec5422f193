"""Spectra: an immutable sampled spectrum with optional emission lines, and the library.

Conventions
-----------
- Wavelengths are in nm, strictly increasing and finite; values are finite.
- Between samples a spectrum is linear; outside its sampled range it is zero.
  Nothing is extrapolated: a reflectance known on 380–780 nm contributes nothing
  on 360–379 nm of the reference grid (the CMFs there weigh < 1e-3 of Y).
- A monochromatic line is a Dirac delta of given power (kept exactly, not sampled).
  On a grid of step Δλ it becomes the "hat" pair P(1 − t)/Δλ and P t/Δλ on the two
  samples around it, so that Σ v Δλ = P on every grid (its energy never changes)
  and Σ v f Δλ is f linearly interpolated at the line (it never vanishes).
- Library emitters (``illuminant:``, ``blackbody:``, ``monochromatic:``) are scaled
  to unit luminance, Σ S ȳ Δλ = Σ ȳ Δλ on the reference grid (CIE 1931 2°): a
  perfect white diffuser lit by any of them at intensity 1 has Y = 1. Reflectances
  (``colorchecker:``) are as published, in 0–1.

Library names: ``illuminant:<colour-science key>``, ``colorchecker:<patch>``
(ColorChecker N Ohta), ``blackbody:<kelvin>``, ``constant:<value>``,
``monochromatic:<nm>``, ``csv:<path>``.
"""

from __future__ import annotations

import copyreg
import difflib
import hashlib
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import lru_cache
from importlib import resources
from importlib.resources.abc import Traversable
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np

from ._tables import CMFS, COLORCHECKER, ILLUMINANTS, canonical_name, stored_index, stored_spectrum
from ._types import FloatArray
from .grid import REFERENCE_GRID, WavelengthGrid
from .schema import InputError

__all__ = [
    "PROVENANCE_KEYS",
    "Spectrum",
    "SpectrumError",
    "data_file",
    "data_files",
    "library_names",
    "load_spectrum",
    "spectrum",
    "srgb_to_reflectance",
]

# Spectra and IORs keep their provenance read-only (a MappingProxyType), which pickle cannot
# send: a scene goes to a cluster's workers with its provenance as a plain dict, read-only again there.
def _read_only(items: dict[str, Any]) -> Mapping[str, Any]:
    return MappingProxyType(items)


copyreg.pickle(MappingProxyType, lambda proxy: (_read_only, (dict(proxy),)))

PROVENANCE_KEYS = (
    "name",
    "quantity",
    "units",
    "sampling",
    "source",
    "url_or_doi",
    "retrieved",
    "licence",
    "processing",
)
_LUMINANCE_OBSERVER = "CIE 1931 2 Degree Standard Observer"


class SpectrumError(InputError):
    """A spectrum name, file or array that cannot be used, with the reason."""


def _frozen(array: Any, what: str) -> FloatArray:
    values = np.array(array, dtype=np.float64)
    if values.ndim != 1:
        raise SpectrumError(f"{what} must be one-dimensional, got shape {values.shape}")
    if not np.all(np.isfinite(values)):
        raise SpectrumError(f"{what} must be finite, got {values[~np.isfinite(values)][:3]}")
    values.setflags(write=False)
    return values


@dataclass(frozen=True, eq=False)
class Spectrum:
    """A spectrum: linear between samples, zero outside them, plus Dirac lines.

    Parameters
    ----------
    wavelengths : (N,) nm, strictly increasing (N = 0 only for a pure line spectrum).
    values : (N,) spectral quantity (spd, reflectance, …) at each wavelength.
    lines_nm, line_powers : (K,) positions (nm) and integrated powers of delta lines.
    name, provenance : where the data came from (see ``PROVENANCE_KEYS``).
    """

    wavelengths: FloatArray
    values: FloatArray
    lines_nm: FloatArray = field(default_factory=lambda: np.empty(0))
    line_powers: FloatArray = field(default_factory=lambda: np.empty(0))
    name: str = ""
    provenance: Mapping[str, str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        set_(self, "wavelengths", _frozen(self.wavelengths, "wavelengths"))
        set_(self, "values", _frozen(self.values, "values"))
        set_(self, "lines_nm", _frozen(self.lines_nm, "line wavelengths"))
        set_(self, "line_powers", _frozen(self.line_powers, "line powers"))
        set_(self, "provenance", MappingProxyType(dict(self.provenance)))
        if self.wavelengths.shape != self.values.shape:
            raise SpectrumError(
                f"wavelengths and values differ in length: {self.wavelengths.size} vs {self.values.size}"
            )
        if self.lines_nm.shape != self.line_powers.shape:
            raise SpectrumError("lines_nm and line_powers differ in length")
        if self.wavelengths.size == 1:
            raise SpectrumError("a sampled spectrum needs at least two wavelengths")
        if self.wavelengths.size == 0 and self.lines_nm.size == 0:
            raise SpectrumError("a spectrum needs samples or lines")
        steps = np.diff(self.wavelengths)
        if np.any(steps <= 0):
            bad = int(np.argmax(steps <= 0))
            raise SpectrumError(
                "wavelengths must be strictly increasing: "
                f"{self.wavelengths[bad]} nm is followed by {self.wavelengths[bad + 1]} nm"
            )

    @classmethod
    def line(cls, wavelength_nm: float, power: float = 1.0, name: str = "") -> Spectrum:
        """A monochromatic line: a delta of integrated ``power`` at ``wavelength_nm``."""
        return cls(np.empty(0), np.empty(0), [wavelength_nm], [power], name=name)

    @property
    def has_lines(self) -> bool:
        return bool(self.lines_nm.size)

    def at(self, wavelengths_nm: Any) -> FloatArray:
        """The sampled part, linearly interpolated at ``wavelengths_nm``; zero outside."""
        query = np.asarray(wavelengths_nm, dtype=np.float64)
        if self.wavelengths.size == 0:
            return np.zeros_like(query)
        return np.interp(query, self.wavelengths, self.values, left=0.0, right=0.0)

    def on_grid(self, grid: WavelengthGrid = REFERENCE_GRID) -> FloatArray:
        """(L,) values on ``grid``: the sampled part interpolated, each line as a hat pair."""
        samples = self.at(grid.wavelengths)
        for position, power in zip(self.lines_nm, self.line_powers, strict=True):
            if not grid.start_nm <= position <= grid.stop_nm:
                raise SpectrumError(
                    f"line at {position} nm lies outside the grid {grid.start_nm}–{grid.stop_nm} nm"
                )
            offset = (position - grid.start_nm) / grid.step_nm
            index = min(int(math.floor(offset)), grid.size - 1)
            fraction = offset - index
            samples[index] += power * (1.0 - fraction) / grid.step_nm
            if fraction > 0.0:
                samples[index + 1] += power * fraction / grid.step_nm
        return samples

    def integral(self, grid: WavelengthGrid = REFERENCE_GRID) -> float:
        """Σ S(λ) Δλ on ``grid`` (rectangle rule; lines count their full power)."""
        return float(self.on_grid(grid).sum() * grid.step_nm)

    def scaled(self, factor: float) -> Spectrum:
        return Spectrum(
            self.wavelengths,
            self.values * factor,
            self.lines_nm,
            self.line_powers * factor,
            self.name,
            self.provenance,
        )

    def __mul__(self, other: Spectrum | float) -> Spectrum:
        """Pointwise product, sampled on the union of both sample sets."""
        if not isinstance(other, Spectrum):
            return self.scaled(float(other))
        if self.has_lines and other.has_lines:
            raise SpectrumError("the product of two line spectra is not defined")
        union = np.empty(0)
        if self.wavelengths.size and other.wavelengths.size:
            union = np.union1d(self.wavelengths, other.wavelengths)
            union = union[
                (union >= max(self.wavelengths[0], other.wavelengths[0]))
                & (union <= min(self.wavelengths[-1], other.wavelengths[-1]))
            ]
        dense = self.at(union) * other.at(union)
        lines, powers = (self, other) if self.has_lines else (other, self)
        line_powers = lines.line_powers * powers.at(lines.lines_nm)
        if union.size < 2:
            union, dense = np.empty(0), np.empty(0)
        return Spectrum(union, dense, lines.lines_nm, line_powers, f"{self.name}·{other.name}")

    __rmul__ = __mul__


# ---------------------------------------------------------------- library ---


def data_files() -> list[Traversable]:
    """Every spectral data file the package ships (``spectral_phong.data``, the spectra/ folder)."""
    return sorted((f for f in resources.files("spectral_phong.data").iterdir() if f.name.endswith(".csv")),
                  key=lambda f: f.name)


def data_file(name: str) -> Traversable:
    """One shipped data file by name, e.g. ``data_file("metal_Au.csv")``."""
    return resources.files("spectral_phong.data").joinpath(name)


@lru_cache(maxsize=1)
def _luminance_weights() -> FloatArray:
    wavelengths, cmfs = stored_spectrum(CMFS, _LUMINANCE_OBSERVER)
    return np.interp(REFERENCE_GRID.wavelengths, wavelengths, cmfs[:, 1])


def _unit_luminance(sd: Spectrum, processing: str) -> Spectrum:
    """Scale an emitter so that Σ S ȳ Δλ = Σ ȳ Δλ on the reference grid."""
    y_bar = _luminance_weights()
    luminance = float(sd.on_grid(REFERENCE_GRID) @ y_bar)
    if not luminance > 0.0:
        raise SpectrumError(f"{sd.name} has no luminance on 360–830 nm and cannot be a light")
    scaled = sd.scaled(float(y_bar.sum()) / luminance)
    provenance = dict(sd.provenance)
    provenance["processing"] = processing
    return Spectrum(
        scaled.wavelengths, scaled.values, scaled.lines_nm, scaled.line_powers, sd.name, provenance
    )


def _read_from_colour() -> str:
    return f"read from colour-science {stored_index()['colour-science']} (its tables as the package ships them)"


def _from_table(table: tuple[Any, Any], name: str, quantity: str, source: str) -> Spectrum:
    provenance = {"name": name, "quantity": quantity, "source": source, "licence": "BSD-3-Clause (colour-science datasets)",
                  "processing": _read_from_colour()}
    return Spectrum(*table, name=name, provenance=provenance)


def _closest(word: str, choices: list[str]) -> str:
    matches = difflib.get_close_matches(word, choices, n=5, cutoff=0.4)
    return f"; closest: {', '.join(matches)}" if matches else ""


def _illuminant(key: str) -> Spectrum:
    names = stored_index()[ILLUMINANTS]["names"]
    found = canonical_name(key, names)
    if found is None:
        raise SpectrumError(f"unknown illuminant '{key}'{_closest(key, names)}")
    sd = _from_table(stored_spectrum(ILLUMINANTS, found), f"illuminant:{key}", "relative spd",
                     "CIE illuminant data via colour-science")
    return _unit_luminance(sd, f"{_read_from_colour()}; scaled to unit luminance")


def _colorchecker_patch(key: str) -> Spectrum:
    by_lower = {name.lower(): name for name in stored_index()[COLORCHECKER]["names"]}
    wanted = key.lower()
    # "white" and "neutral 8" name "white 9.5 (.05 D)" and "neutral 8 (.23 D)".
    prefixed = [name for lower, name in by_lower.items() if lower.startswith(wanted + " ")]
    found = by_lower.get(wanted) or (prefixed[0] if len(prefixed) == 1 else None)
    if found is None:
        hint = f"; it could be {', '.join(prefixed)}" if prefixed else _closest(wanted, list(by_lower))
        raise SpectrumError(f"unknown ColorChecker patch '{key}'{hint}")
    return _from_table(stored_spectrum(COLORCHECKER, found), f"colorchecker:{found}", "reflectance",
                       "ColorChecker N Ohta (1997) via colour-science")


def _number(text: str, what: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise SpectrumError(f"{what} must be a number, got '{text}'") from None
    if not math.isfinite(value):
        raise SpectrumError(f"{what} must be finite, got '{text}'")
    return value


def _blackbody(text: str) -> Spectrum:
    kelvin = _number(text, "blackbody temperature")
    if kelvin <= 0:
        raise SpectrumError(f"blackbody temperature must be > 0 K, got {kelvin}")
    import colour  # Planck's law from colour-science, loaded only by a scene that asks for it

    shape = colour.SpectralShape(REFERENCE_GRID.start_nm, REFERENCE_GRID.stop_nm, REFERENCE_GRID.step_nm)
    blackbody = colour.sd_blackbody(kelvin, shape)
    sd = _from_table((blackbody.wavelengths, blackbody.values), f"blackbody:{text}", "spd", "Planck's law (colour.sd_blackbody)")
    return _unit_luminance(sd, "Planck's law sampled at 1 nm; scaled to unit luminance")


def _constant(text: str) -> Spectrum:
    value = _number(text, "constant spectrum value")
    grid = REFERENCE_GRID
    return Spectrum([grid.start_nm, grid.stop_nm], [value, value], name=f"constant:{text}",
                    provenance={"name": f"constant:{text}", "processing": "none"})


def _monochromatic(text: str) -> Spectrum:
    position = _number(text, "monochromatic wavelength")
    if not REFERENCE_GRID.start_nm <= position <= REFERENCE_GRID.stop_nm:
        raise SpectrumError(f"monochromatic wavelength must lie in 360–830 nm, got {position}")
    line = Spectrum.line(position, 1.0, name=f"monochromatic:{text}")
    return _unit_luminance(line, "delta line; scaled to unit luminance")


def _parse_header(lines: list[str], path: Path) -> tuple[dict[str, str], int]:
    provenance: dict[str, str] = {}
    for number, line in enumerate(lines):
        if not line.startswith("#"):
            return provenance, number
        key, sep, value = line[1:].partition(":")
        if not sep:
            raise SpectrumError(f"{path}:{number + 1}: header line must be '# key: value'")
        provenance[key.strip()] = value.strip()
    raise SpectrumError(f"{path}: no data after the header")


def load_spectrum(path: str | Path | Traversable, column: str | None = None) -> Spectrum:
    """Read a spectrum CSV: '# key: value' provenance lines, a header row, then data.

    Parameters
    ----------
    path : the CSV file. The first column is wavelength in nm.
    column : the value column to read (default: the second column).

    Returns
    -------
    Spectrum with ``provenance`` from the header and a ``sha256`` of the file.
    """
    path = Path(path) if isinstance(path, str) else path
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as error:
        raise SpectrumError(f"cannot read spectrum file {path}: {error.strerror}") from None
    lines = text.splitlines()
    provenance, header_row = _parse_header(lines, path)
    names = [name.strip() for name in lines[header_row].split(",")]
    if len(names) < 2:
        raise SpectrumError(f"{path}:{header_row + 1}: header row needs a wavelength and a value column")
    wanted = names[1] if column is None else column
    if wanted not in names[1:]:
        raise SpectrumError(f"{path}: no column '{wanted}'; columns are {names[1:]}")
    index = names.index(wanted)
    wavelengths, values = [], []
    for number, line in enumerate(lines[header_row + 1:], start=header_row + 2):
        if not line.strip():
            continue
        cells = [cell.strip() for cell in line.split(",")]
        if len(cells) != len(names):
            raise SpectrumError(f"{path}:{number}: expected {len(names)} columns, got {len(cells)}")
        try:
            wavelength, value = float(cells[0]), float(cells[index])
        except ValueError:
            raise SpectrumError(f"{path}:{number}: not a number in '{line}'") from None
        if not (math.isfinite(wavelength) and math.isfinite(value)):
            raise SpectrumError(f"{path}:{number}: NaN or infinite value in '{line}'")
        wavelengths.append(wavelength)
        values.append(value)
    provenance["sha256"] = hashlib.sha256(text.encode("utf-8")).hexdigest()
    try:
        return Spectrum(wavelengths, values, name=provenance.get("name", path.stem), provenance=provenance)
    except SpectrumError as error:
        raise SpectrumError(f"{path}: {error}") from None


def _csv(text: str, base_dir: Path | None) -> Spectrum:
    path = Path(text).expanduser()
    if not path.is_absolute():
        path = (base_dir or Path.cwd()) / path
    return load_spectrum(path)


CORNELL_SPECTRA = ("white", "red", "green", "light")


def _cornell(key: str) -> Spectrum:
    """The Cornell box's published spectra (spectra/cornell_*.csv): the walls' reflectances, and its light's emission
    scaled to unit luminance as the illuminants are."""
    if key not in CORNELL_SPECTRA:
        raise SpectrumError(f"unknown Cornell box spectrum '{key}'; known: {', '.join(CORNELL_SPECTRA)}")
    sd = load_spectrum(data_file(f"cornell_{key}.csv"))
    return _unit_luminance(sd, f"{sd.provenance['processing']}; scaled to unit luminance") if key == "light" else sd


_FAMILIES = {
    "illuminant": _illuminant,
    "colorchecker": _colorchecker_patch,
    "cornell": _cornell,
    "blackbody": _blackbody,
    "constant": _constant,
    "monochromatic": _monochromatic,
}


def library_names() -> list[str]:
    """Every fixed library name (families with a free parameter show an example)."""
    names = [f"illuminant:{key}" for key in stored_index()[ILLUMINANTS]["names"]]
    names += [f"colorchecker:{key}" for key in stored_index()[COLORCHECKER]["names"]]
    names += [f"cornell:{key}" for key in CORNELL_SPECTRA]
    return names + ["blackbody:6500", "constant:1", "monochromatic:550", "csv:<path>"]


def spectrum(name: str, base_dir: str | Path | None = None) -> Spectrum:
    """Look a spectrum up by library name, e.g. ``spectrum("illuminant:D65")``.

    Parameters
    ----------
    name : ``family:key`` (see the module docstring).
    base_dir : folder that relative ``csv:`` paths are resolved against (default: cwd).
    """
    family, sep, key = name.partition(":")
    if family in ("metal", "glass"):
        raise SpectrumError(f"'{name}' is a refractive index: use it as a material's specular ior")
    if not sep or family != "csv" and family not in _FAMILIES:
        names = library_names()
        by_key = {candidate.partition(":")[2].lower(): candidate for candidate in names}
        exact = by_key.get((key if sep else name).lower())
        hint = f"; did you mean '{exact}'?" if exact else _closest(name, names)
        raise SpectrumError(
            f"unknown spectrum name '{name}'{hint} (families: {', '.join([*_FAMILIES, 'csv'])})"
        )
    if family == "csv":
        return _csv(key, None if base_dir is None else Path(base_dir))
    return _cached_library_spectrum(family, key.strip())


def srgb_to_reflectance(rgb: Any) -> Spectrum:
    """A smooth reflectance in [0, 1] whose colour under D65 is the linear sRGB ``rgb``.

    Uses colour-science's [Jakob2019] sigmoid-polynomial recovery on the reference
    grid: smooth, bounded and exact to its optimiser's tolerance for in-gamut colours.
    """
    return _uplift(tuple(float(c) for c in rgb))


@lru_cache(maxsize=256)
def _uplift(rgb: tuple[float, float, float]) -> Spectrum:
    import colour  # the recovery's optimiser is colour-science's, loaded only by a scene with rgb spectra

    shape = colour.SpectralShape(REFERENCE_GRID.start_nm, REFERENCE_GRID.stop_nm, REFERENCE_GRID.step_nm)
    xyz = colour.RGB_to_XYZ(np.asarray(rgb), "sRGB")
    sd = colour.recovery.XYZ_to_sd_Jakob2019(
        xyz,
        cmfs=colour.MSDS_CMFS[_LUMINANCE_OBSERVER].copy().align(shape),
        illuminant=colour.SDS_ILLUMINANTS["D65"].copy().align(shape),
    )
    name = f"rgb:{list(rgb)}"
    provenance = {"name": name, "quantity": "reflectance", "source": "Jakob & Hanika 2019 recovery (colour-science)",
                  "processing": f"colour.recovery.XYZ_to_sd_Jakob2019 (colour-science {colour.__version__}), D65, 1 nm"}
    return Spectrum(sd.wavelengths, np.clip(sd.values, 0.0, 1.0), name=name, provenance=provenance)


@lru_cache(maxsize=256)
def _cached_library_spectrum(family: str, key: str) -> Spectrum:
    return _FAMILIES[family](key)
