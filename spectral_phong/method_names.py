"""The evaluation methods' names: what ``render.method`` and ``--method`` accept.

A leaf, so that the scene parser validates the name without importing the methods (spectral_phong.methods
defines each one; tests/test_layers.py holds its registry to exactly these, in order).
"""

__all__ = ["METHOD_NAMES"]

METHOD_NAMES = ("auto", "reference", "grid", "adaptive", "quadrature", "hero", "rgb", "factorized")
