"""Writes the built-in ``cornell`` scene's data from the published Cornell box tables.

    python spectral_phong/scenes/models/cornell.py CORNELL_BOX.json

CORNELL_BOX.json holds the tables of the Cornell Program of Computer Graphics' Cornell box data page
(https://www.graphics.cornell.edu/online/box/data.html) as published: the wavelengths, the white, red and
green reflectances, the light's emission spectrum, the quads of the walls, the light and the two blocks (mm),
and the camera. This writes

- spectra/cornell_white.csv, cornell_red.csv, cornell_green.csv, cornell_light.csv: the spectra, each with
  its provenance header (the library names ``cornell:white``, …);
- cornell_white.ply (floor, ceiling, back wall and both blocks), cornell_red.ply (the left wall),
  cornell_green.ply (the right wall) and cornell_light.ply (the light, 0.5 mm below the ceiling so that the
  two do not coincide): each quad as the triangles 0-1-2 and 0-2-3, wound so that a wall's normal faces the
  inside of the box and a block's its outside.
"""

import json
import sys
from pathlib import Path

import numpy as np
import pyvista

HERE = Path(__file__).resolve().parent
SPECTRA = HERE.parents[2] / "spectra"
SOURCE = ("Cornell University Program of Computer Graphics, Cornell Box data page (measured geometry, reflectances "
          "and light emission)")
URL = "https://www.graphics.cornell.edu/online/box/data.html"
LIGHT_DROP_MM = 0.5
_HEADER = ["name", "quantity", "units", "sampling", "source", "url_or_doi", "retrieved", "licence", "processing"]


def _write_spectrum(name: str, quantity: str, unit: str, wavelengths: list[float], values: list[float], processing: str) -> None:
    header = {"name": f"cornell:{name}", "quantity": quantity, "units": f"wavelength nm; {unit}",
              "sampling": f"{wavelengths[0]:g}-{wavelengths[-1]:g} nm, step {wavelengths[1] - wavelengths[0]:g} nm",
              "source": SOURCE, "url_or_doi": URL, "retrieved": "2026-12-22 (the published tables)",
              "licence": "published for use by the Cornell Program of Computer Graphics; no licence stated on the page",
              "processing": processing}
    lines = [f"# {key}: {header[key]}" for key in _HEADER]
    lines.append(f"wavelength_nm,{quantity.split()[0]}")
    lines += [f"{w:g},{v:g}" for w, v in zip(wavelengths, values, strict=True)]
    (SPECTRA / f"cornell_{name}.csv").write_text("\n".join(lines) + "\n", encoding="utf-8")


def _triangles(quads: list[np.ndarray], facing: np.ndarray, inward: bool) -> tuple[np.ndarray, np.ndarray]:
    """The quads as triangles 0-1-2, 0-2-3, each wound so that its normal points towards ``facing`` (inward) or
    away from it."""
    vertices, triangles = [], []
    for quad in quads:
        base = len(vertices)
        vertices += list(quad)
        for tri in ((0, 1, 2), (0, 2, 3)):
            a, b, c = (quad[i] for i in tri)
            towards = np.dot(np.cross(b - a, c - a), facing - a) > 0.0
            triangles.append([base + i for i in (tri if towards == inward else tri[::-1])])
    return np.array(vertices, dtype=np.float64), np.array(triangles)


def _write_mesh(name: str, vertices: np.ndarray, triangles: np.ndarray) -> None:
    faces = np.hstack([np.full((len(triangles), 1), 3), triangles]).ravel()
    pyvista.PolyData(vertices, faces).save(HERE / name, binary=False)


def main(path: Path) -> None:
    data = json.loads(path.read_text(encoding="utf-8"))
    wavelengths = data["wavelengths"]
    for name, values in data["reflectance"].items():
        _write_spectrum(name, "reflectance", "reflectance 0-1", wavelengths, values,
                        "none: the published values; zero outside 400-700 nm, where the data ends")
    light = data["light_emission"]
    _write_spectrum("light", "spd relative", "relative spectral radiance (published scale)", light["wavelengths"],
                    light["values"], "none: the published values; linear between them, zero outside 400-700 nm")
    quads = {name: np.array(quad["vertices"], dtype=np.float64) for name, quad in data["quads"].items()}
    quads["light"][:, 1] -= LIGHT_DROP_MM
    box_centre = np.mean(np.concatenate([quads[n] for n in ("floor", "ceiling")]), axis=0)
    walls = {"cornell_white.ply": ["floor", "ceiling", "back_wall"], "cornell_red.ply": ["left_wall"],
             "cornell_green.ply": ["right_wall"], "cornell_light.ply": ["light"]}
    for file, names in walls.items():
        vertices, triangles = _triangles([quads[n] for n in names], box_centre, inward=True)
        if file == "cornell_white.ply":
            for block in data["blocks"].values():
                block_quads = [np.array(q, dtype=np.float64) for q in block["quads"]]
                block_vertices, block_triangles = _triangles(block_quads, np.mean(np.concatenate(block_quads), axis=0),
                                                             inward=False)
                triangles = np.concatenate([triangles, block_triangles + len(vertices)])
                vertices = np.concatenate([vertices, block_vertices])
        _write_mesh(file, vertices, triangles)


if __name__ == "__main__":
    if len(sys.argv) != 2:
        sys.exit(__doc__.split("\n\n")[1])
    main(Path(sys.argv[1]))
