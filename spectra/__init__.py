"""Spectral data files (CSV, each with a provenance header), installed as the package data
``spectral_phong.data`` and read through importlib.resources."""
