"""numba kernels only: arrays and scalars in, arrays out (docs/architecture.md)."""
