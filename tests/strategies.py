"""Shared Hypothesis strategies: grids, spectra, unit vectors, materials."""

import numpy as np
from hypothesis import strategies as st

finite = dict(allow_nan=False, allow_infinity=False)


@st.composite
def uniform_grids(draw):
    """Uniform grids inside 360–830 nm with 1–20 nm steps."""
    step = draw(st.sampled_from([1.0, 2.0, 2.5, 5.0, 10.0, 20.0]))
    start = draw(st.integers(0, 20)) * step / 2 + 360.0
    count = draw(st.integers(3, int((830.0 - start) / step) + 1))
    return start, start + (count - 1) * step, step


@st.composite
def nonnegative_spectra(draw, size=None, high=2.0):
    n = size if size is not None else draw(st.integers(2, 40))
    values = draw(st.lists(st.floats(0.0, high, **finite), min_size=n, max_size=n))
    return np.asarray(values)


@st.composite
def unit_vectors(draw):
    v = np.array(draw(st.lists(st.floats(-1.0, 1.0, **finite), min_size=3, max_size=3)))
    if np.linalg.norm(v) < 1e-3:
        v = np.array([0.0, 0.0, 1.0])
    return v / np.linalg.norm(v)


@st.composite
def materials(draw):
    """k_a, k_d, k_s in [0, 1] with k_d + k_s ≤ 1, and a shininess 0–500."""
    k_d = draw(st.floats(0.0, 1.0, **finite))
    k_s = draw(st.floats(0.0, 1.0 - k_d, **finite))
    return draw(st.floats(0.0, 1.0, **finite)), k_d, k_s, draw(st.floats(0.0, 500.0, **finite))
