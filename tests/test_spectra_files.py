"""Every data file in spectra/ has full provenance and clean, increasing data."""

import re
from pathlib import Path

import numpy as np
import pytest

from spectral_phong.spectra import PROVENANCE_KEYS, data_files, load_spectrum

FILES = data_files()


def test_spectra_folder_has_data():
    assert FILES, "no CSV files in spectral_phong.data"


@pytest.mark.parametrize("path", FILES, ids=lambda p: p.name)
def test_spectra_file_has_provenance_and_clean_data(path: Path):
    text = path.read_text()
    header = dict(line[1:].split(":", 1) for line in text.splitlines() if line.startswith("#"))
    header = {key.strip(): value.strip() for key, value in header.items()}
    missing = [key for key in PROVENANCE_KEYS if not header.get(key)]
    assert not missing, f"{path.name} lacks {missing}"
    rows = [line.split(",") for line in text.splitlines() if line and not line.startswith("#")]
    columns = rows[0]
    if "coefficients" in header["quantity"]:
        # A table of dispersion coefficients: one named row each, all finite numbers.
        assert header["sampling"].startswith("not sampled")
        values = np.array([row[1:] for row in rows[1:]], dtype=float)
        assert values.shape[1] == len(columns) - 1 and np.all(np.isfinite(values))
        return
    assert columns[0] == "wavelength_nm"
    for column in columns[1:]:
        s = load_spectrum(path, column)
        assert np.all(np.diff(s.wavelengths) > 0) and np.all(np.isfinite(s.values))
    sampling = re.match(r"(\d+)-(\d+) nm, step (\d+) nm", header["sampling"])
    if sampling:
        start, stop, step = map(float, sampling.groups())
        assert s.wavelengths[0] == start and s.wavelengths[-1] == stop
        np.testing.assert_allclose(np.diff(s.wavelengths), step)
    else:
        assert header["sampling"] == "irregular"
