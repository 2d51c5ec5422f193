"""The colour-science tables the package ships (spectra/colour_tables.*) are colour-science's to the last bit,
are what spectra/generate.py writes now, and what is derived from them matches colour-science's own result."""

import json

import colour
import numpy as np
import pytest
from spectral_phong.data import generate

from spectral_phong import _tables
from spectral_phong.colorimetry import OBSERVERS, _xyz_to_linear_srgb_matrix, srgb_to_linear
from spectral_phong.spectra import data_file

FAMILIES = {_tables.CMFS: colour.MSDS_CMFS, _tables.ILLUMINANTS: colour.SDS_ILLUMINANTS,
            _tables.COLORCHECKER: colour.SDS_COLOURCHECKERS["ColorChecker N Ohta"],
            _tables.MALLETT2019: {"sRGB": colour.recovery.MSDS_BASIS_FUNCTIONS_sRGB_MALLETT2019}}


def test_the_shipped_files_are_what_the_generator_writes_now(tmp_path):
    generate.main(tmp_path)
    assert (tmp_path / "colour_tables.json").read_text() == data_file("colour_tables.json").read_text()
    with np.load(tmp_path / "colour_tables.npz") as fresh, data_file("colour_tables.npz").open("rb") as stream, \
            np.load(stream) as shipped:
        assert sorted(fresh.files) == sorted(shipped.files)
        for key in fresh.files:
            assert fresh[key].dtype == shipped[key].dtype and np.array_equal(fresh[key], shipped[key]), key


def test_the_index_names_every_table_the_package_offers_and_its_provenance():
    index = json.loads(data_file("colour_tables.json").read_text())
    assert index["colour-science"] == colour.__version__
    assert index[_tables.CMFS]["names"] == list(OBSERVERS)
    assert index[_tables.ILLUMINANTS]["names"] == list(colour.SDS_ILLUMINANTS)
    assert index[_tables.COLORCHECKER]["names"] == list(FAMILIES[_tables.COLORCHECKER])
    for family in (*FAMILIES, "srgb", "bradford"):
        assert index[family]["colour"].startswith("colour.") and index[family]["references"]


@pytest.mark.parametrize("family", FAMILIES)
def test_every_spectral_table_equals_colour_sciences_to_the_last_bit(family):
    names = _tables.stored_index()[family]["names"]
    assert names
    for name in names:
        wavelengths, values = _tables.stored_spectrum(family, name)
        theirs = FAMILIES[family][name]
        assert wavelengths.dtype == values.dtype == np.float64
        assert np.array_equal(wavelengths, theirs.wavelengths), name
        assert np.array_equal(values, theirs.values), name


def test_the_srgb_and_bradford_arrays_equal_colour_sciences():
    srgb = colour.RGB_COLOURSPACES["sRGB"]
    assert np.array_equal(_tables.stored_array("srgb.matrix_XYZ_to_RGB"), srgb.matrix_XYZ_to_RGB)
    assert np.array_equal(_tables.stored_array("srgb.whitepoint"), srgb.whitepoint)
    assert np.array_equal(_tables.stored_array("bradford.matrix"), colour.adaptation.CAT_BRADFORD)


def _colour_matrix(white_xy):
    return np.asarray(colour.XYZ_to_RGB(np.eye(3), "sRGB", illuminant=None if white_xy is None else np.array(white_xy),
                                        chromatic_adaptation_transform=None if white_xy is None else "Bradford",
                                        apply_cctf_encoding=False)).T


def test_the_adapted_srgb_matrix_is_colour_sciences_to_rounding():
    assert np.array_equal(_xyz_to_linear_srgb_matrix(None), _colour_matrix(None))
    whites = [(0.3457, 0.3585), (0.44757, 0.40745), (1 / 3, 1 / 3), (0.3127, 0.329)]
    whites += [tuple(xy) for xy in np.random.default_rng(5).uniform((0.25, 0.25), (0.5, 0.45), (50, 2))]
    for white_xy in whites:
        theirs = _colour_matrix(white_xy)
        # The same formula in another order of operations (einsum against matmul): a few ulps of the largest entry.
        np.testing.assert_allclose(_xyz_to_linear_srgb_matrix(white_xy), theirs, rtol=0, atol=2e-15 * np.abs(theirs).max())


@pytest.mark.parametrize("levels", [255, 65535])
def test_the_srgb_decoding_is_colour_sciences_to_the_last_bit(levels):
    encoded = np.arange(levels + 1) / levels
    assert np.array_equal(srgb_to_linear(encoded), colour.cctf_decoding(encoded, function="sRGB"))


def test_illuminant_keys_resolve_as_colour_sciences_canonical_mapping_resolves_them():
    table = colour.SDS_ILLUMINANTS
    names = _tables.stored_index()[_tables.ILLUMINANTS]["names"]
    keys = ["d 65", "FL3-1", "nope", "ISO-7589", ""]
    for name in names:
        slug = colour.utilities.slugify(name)
        keys += [name, name.lower(), name.upper(), slug, slug.replace("-", "").replace("_", "")]
    for key in keys:
        found = _tables.canonical_name(key, names)
        assert (found is not None) == (key in table), key
        if found is not None:
            assert table[found] is table[key], key
