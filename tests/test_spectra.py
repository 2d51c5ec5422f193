import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import spectral_phong as sp
from spectral_phong.grid import WavelengthGrid
from spectral_phong.spectra import SpectrumError, load_spectrum

from .strategies import uniform_grids
from .tolerances import INTEGRATION_REL


def test_spectrum_is_immutable():
    s = sp.Spectrum([400, 500, 600], [0.1, 0.2, 0.3])
    with pytest.raises(ValueError):
        s.values[0] = 1.0
    with pytest.raises(AttributeError):
        s.values = np.zeros(3)


@pytest.mark.parametrize(
    "wavelengths, values",
    [([500, 400], [1, 2]), ([400, 400], [1, 2]), ([400, 500], [1, np.nan]), ([400, np.inf], [1, 2]), ([400], [1]), ([400, 500], [1])],
)
def test_spectrum_rejects_bad_samples(wavelengths, values):
    with pytest.raises(SpectrumError):
        sp.Spectrum(wavelengths, values)


def test_spectrum_is_linear_between_samples_and_zero_outside():
    s = sp.Spectrum([400, 500], [1.0, 3.0])
    assert s.at([399.0, 400.0, 450.0, 500.0, 501.0]).tolist() == [0.0, 1.0, 2.0, 3.0, 0.0]


@given(grid=uniform_grids(), fraction=st.floats(0.0, 1.0), power=st.floats(0.01, 100.0))
def test_monochromatic_line_keeps_its_energy_on_any_grid(grid, fraction, power):
    g = WavelengthGrid(*grid)
    position = g.start_nm + fraction * (g.stop_nm - g.start_nm)
    line = sp.Spectrum.line(position, power)
    values = line.on_grid(g)
    assert np.count_nonzero(values) >= 1
    assert values.sum() * g.step_nm == pytest.approx(power, rel=INTEGRATION_REL)
    # First moment: the hat pair is centred on the line, so Σ λ v Δλ = P λ0.
    assert (values * g.wavelengths).sum() * g.step_nm == pytest.approx(power * position, rel=INTEGRATION_REL)


def test_monochromatic_line_outside_grid_is_an_error():
    with pytest.raises(SpectrumError, match="outside the grid"):
        sp.Spectrum.line(900.0).on_grid(sp.REFERENCE_GRID)


def test_product_of_line_and_reflectance_scales_the_line():
    line = sp.Spectrum.line(550.0, 2.0)
    reflectance = sp.Spectrum([500, 600], [0.2, 0.4])
    product = line * reflectance
    assert product.line_powers.tolist() == pytest.approx([2.0 * 0.3])
    assert product.wavelengths.size == 0


def test_product_of_dense_spectra_is_pointwise_on_the_overlap():
    a = sp.Spectrum([400, 500, 600], [1.0, 2.0, 3.0])
    b = sp.Spectrum([450, 550, 650], [2.0, 2.0, 2.0])
    product = a * b
    assert product.wavelengths.tolist() == [450, 500, 550, 600]
    assert product.values.tolist() == pytest.approx([3.0, 4.0, 5.0, 6.0])


def test_library_illuminants_have_unit_luminance():
    for name in ["illuminant:D65", "illuminant:A", "illuminant:FL11", "blackbody:3000", "monochromatic:600"]:
        xyz = sp.spectral_to_xyz(sp.spectrum(name).on_grid(), sp.REFERENCE_GRID.wavelengths)
        assert xyz[1] == pytest.approx(1.0, rel=INTEGRATION_REL), name


def test_colorchecker_patch_matches_colour_science():
    import colour

    patch = colour.SDS_COLOURCHECKERS["ColorChecker N Ohta"]["red"]
    ours = sp.spectrum("colorchecker:red")
    np.testing.assert_array_equal(ours.wavelengths, patch.wavelengths)
    np.testing.assert_array_equal(ours.values, patch.values)
    assert sp.spectrum("colorchecker:white").name.startswith("colorchecker:white 9.5")


def test_constant_spectrum_covers_the_grid():
    assert np.all(sp.spectrum("constant:0.5").on_grid() == 0.5)


@pytest.mark.parametrize(
    "name, hint",
    [("illuminant:D66", "D65"), ("colorchecker:redd", "red"), ("illuminnt:D65", "illuminant"), ("blackbody:-5", "> 0"),
     ("monochromatic:900", "360–830"), ("constant:abc", "number"), ("D65", "illuminant:D65")],
)
def test_unknown_spectrum_names_suggest_the_closest(name, hint):
    with pytest.raises(SpectrumError, match=hint):
        sp.spectrum(name)


def _write(tmp_path, text):
    path = tmp_path / "s.csv"
    path.write_text(text)
    return path


def test_csv_spectrum_reads_values_and_provenance(tmp_path):
    path = _write(tmp_path, "# name: test\n# source: here\nwavelength_nm,reflectance\n400,0.1\n500,0.2\n")
    s = sp.spectrum(f"csv:{path.name}", base_dir=tmp_path)
    assert s.values.tolist() == [0.1, 0.2]
    assert s.provenance["source"] == "here" and len(s.provenance["sha256"]) == 64


@pytest.mark.parametrize(
    "text, message",
    [
        ("wavelength_nm,r\n500,0.1\n400,0.2\n", "strictly increasing"),
        ("wavelength_nm,r\n400,0.1\n500,nan\n", "NaN"),
        ("wavelength_nm,r\n400,0.1\n500\n", "expected 2 columns"),
        ("wavelength_nm,r\n400,abc\n500,1\n", "not a number"),
        ("# broken header\nwavelength_nm,r\n", "key: value"),
    ],
)
def test_csv_spectrum_errors_name_file_and_line(tmp_path, text, message):
    path = _write(tmp_path, text)
    with pytest.raises(SpectrumError, match=message) as error:
        load_spectrum(path)
    assert str(path) in str(error.value)


def test_csv_spectrum_missing_file(tmp_path):
    with pytest.raises(SpectrumError, match="cannot read"):
        load_spectrum(tmp_path / "missing.csv")
