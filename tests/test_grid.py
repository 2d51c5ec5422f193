import numpy as np
import pytest

from spectral_phong import REFERENCE_GRID, WavelengthGrid


def test_reference_grid_is_the_cie_table_grid():
    assert REFERENCE_GRID.size == 471
    assert REFERENCE_GRID.wavelengths[0] == 360.0 and REFERENCE_GRID.wavelengths[-1] == 830.0
    assert np.all(np.diff(REFERENCE_GRID.wavelengths) == 1.0)


def test_grid_wavelengths_are_read_only():
    with pytest.raises(ValueError):
        REFERENCE_GRID.wavelengths[0] = 0.0


@pytest.mark.parametrize("bounds", [(400, 700, 0), (700, 400, 5), (400, 703, 5), (400, float("nan"), 5)])
def test_grid_rejects_bad_bounds(bounds):
    with pytest.raises(ValueError):
        WavelengthGrid(*bounds)
