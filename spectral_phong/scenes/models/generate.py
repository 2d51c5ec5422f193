"""Writes the closed meshes of the built-in ``glass`` scene.

    python spectral_phong/scenes/models/generate.py

- prism.ply: a right prism on an equilateral triangle of unit side (apex angle 60°) in the
  x–z plane, its apex towards −x and its base face's normal +x, from y = 0 to y = 1;
- slit.ply: a box 0.005 × 1 × 0.005 from y = 0 (the emissive slit);
- panel.ply: a box 1 × 1 × 0.02 centred on the origin (the mirror).

Every triangle winds anticlockwise seen from outside, so its normal points out.
"""

from pathlib import Path

import numpy as np
import pyvista

HERE = Path(__file__).resolve().parent


def _write(name: str, vertices: np.ndarray, triangles: np.ndarray) -> None:
    a, b, c = (vertices[triangles[:, i]] for i in range(3))
    if np.einsum("ij,ij->", a, np.cross(b, c)) <= 0.0:
        raise AssertionError(f"{name}: triangles wind inwards")
    faces = np.hstack([np.full((len(triangles), 1), 3), triangles]).ravel()
    pyvista.PolyData(vertices, faces).save(HERE / name, binary=False)


def prism() -> tuple[np.ndarray, np.ndarray]:
    radius = 1.0 / np.sqrt(3.0)  # circumradius of the unit-side triangle
    angles = np.radians([180.0, 300.0, 60.0])  # apex at −x, the base face at +x
    ring = np.stack([radius * np.cos(angles), radius * np.sin(angles)], axis=1)
    vertices = np.array([(x, y, z) for y in (0.0, 1.0) for x, z in ring])
    triangles = [(0, 1, 2), (3, 5, 4)]
    for i in range(3):
        j = (i + 1) % 3
        triangles += [(i, i + 3, j + 3), (i, j + 3, j)]
    return vertices, np.array(triangles)


def box(size: tuple[float, float, float], low_y: float) -> tuple[np.ndarray, np.ndarray]:
    sx, sy, sz = size
    vertices = np.array([(x * sx / 2, low_y + y * sy, z * sz / 2) for x in (-1, 1) for y in (0, 1) for z in (-1, 1)], float)
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    triangles = np.array([tri for a, b, c, d in quads for tri in ((a, b, c), (a, c, d))])
    return vertices, triangles


def _outward(vertices: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """The triangles wound so that each normal points away from the centre of the (convex) solid."""
    centre = vertices.mean(axis=0)
    a, b, c = (vertices[triangles[:, i]] for i in range(3))
    inward = np.einsum("ij,ij->i", np.cross(b - a, c - a), a - centre) < 0.0
    triangles = triangles.copy()
    triangles[inward] = triangles[inward][:, ::-1]
    return triangles


if __name__ == "__main__":
    for name, (vertices, triangles) in {"prism.ply": prism(), "slit.ply": box((0.005, 1.0, 0.005), 0.0),
                                        "panel.ply": box((1.0, 1.0, 0.02), -0.5)}.items():
        _write(name, vertices, _outward(vertices, triangles))
