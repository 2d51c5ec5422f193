"""numba kernels only: arrays and scalars in, arrays out (see STYLE.md §2)."""
