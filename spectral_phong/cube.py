"""The spectral cube in Zarr, in an xarray layout, written band of rows by band of rows.

``xarray.open_zarr(path)`` gives a Dataset with dims (y, x, wavelength): ``spectral``
(float32 radiance box-averaged into the bands, as the spectral EXR's channels), ``XYZ``
(float32, Y = 1 for the white diffuser) and ``sRGB`` (encoded, clipped to [0, 1], float32)
beside it; the ``wavelength`` coordinate in nm (``standard_name = radiation_wavelength``)
with ``wavelength_bounds``; the method, the white and the scene in the attributes. The store
is Zarr format 2 with consolidated metadata, which every Zarr reader opens. It is written
under a temporary name beside its path and renamed into place when complete, so a failed
or interrupted render leaves no partial store and never replaces a finished one.
"""

from __future__ import annotations

import os
import shutil
import uuid
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ._provenance import commit
from ._types import FloatArray
from .colorimetry import xyz_to_srgb
from .output import SPECTRAL_UNITS, remove_stale_temporaries
from .pipeline import PreparedRender, RenderResult
from .scene import Scene

__all__ = ["CHUNK_BYTES", "ZarrCube", "chunk_rows", "prepared_cube", "write_zarr"]

CHUNK_BYTES = 64 << 20  # a band of rows written at once: its cube, XYZ and sRGB (and a Zarr chunk)


def chunk_rows(scene: Scene, bands: int) -> int:
    """Rows of a band of about CHUNK_BYTES: a render streamed to Zarr holds one or a few at a time."""
    row_bytes = scene.render.width * (4 * bands + 8 * 3 + 4 * 3 + 4 * 3) * scene.render.samples_per_pixel
    return max(1, min(scene.render.height, CHUNK_BYTES // row_bytes))


class ZarrCube:
    """A Zarr store being written: ``write`` bands of rows in any order, then ``commit`` (or ``discard``).

    As a context manager it commits on success and discards on any failure or interruption.
    """

    def __init__(self, path: str | Path, scene: Scene, method: str, reason: str, band_centres: FloatArray,
                 rows_per_chunk: int, changes: Sequence[str] = ()) -> None:
        import dask.array as da
        import xarray as xr

        if band_centres.size == 0:
            raise ValueError("a Zarr cube needs a spectral image (render.spectral_step > 0)")
        self.path, self.scene = Path(path), scene
        settings = scene.render
        height, width, bands = settings.height, settings.width, band_centres.size
        self.path.parent.mkdir(parents=True, exist_ok=True)
        remove_stale_temporaries(self.path)
        self.temporary = self.path.parent / f".{self.path.stem}.{os.getpid()}-{uuid.uuid4().hex}{self.path.suffix}"
        self._adapt_from = None
        if settings.adapt:
            white = scene.white_xyz()
            self._adapt_from = white[:2] / white.sum()

        def lazy(depth: int, dtype: type) -> Any:  # the template: only metadata is written
            return da.zeros((height, width, depth), chunks=(rows_per_chunk, width, depth), dtype=dtype)

        step = settings.spectral_step_nm
        white = scene.white_xyz()
        source = Path(scene.source)
        template = xr.Dataset(
            {
                "spectral": (("y", "x", "wavelength"), lazy(bands, np.float32),
                             {"long_name": f"{settings.units} spectral radiance, box-averaged over each band",
                              "units": "W m-2 sr-1 nm-1" if settings.units == "absolute" else "1",
                              "description": SPECTRAL_UNITS[settings.units]}),
                "XYZ": (("y", "x", "component"), lazy(3, np.float32), {"long_name": "CIE XYZ (Y = 1: the white diffuser)"}),
                "sRGB": (("y", "x", "channel"), lazy(3, np.float32), {"long_name": "sRGB, encoded, clipped to [0, 1]"}),
            },
            coords={
                "wavelength": ("wavelength", band_centres, {"standard_name": "radiation_wavelength", "units": "nm",
                                                            "long_name": "band centre", "bounds": "wavelength_bounds"}),
                "wavelength_bounds": (("wavelength", "bound"), np.stack([band_centres - step / 2, band_centres + step / 2], 1),
                                      {"units": "nm"}),
                "component": ("component", ["X", "Y", "Z"]),
                "channel": ("channel", ["R", "G", "B"]),
            },
            attrs={
                "method": method,
                "reason": reason,
                "white_XYZ": [float(v) for v in white],
                "observer": settings.observer,
                "adapted_to_D65": bool(settings.adapt),
                "scene": scene.source,
                "scene_text": source.read_text(encoding="utf-8") if source.is_file() else "",
                "changes": list(changes),
                "software": f"spectral_phong (commit {commit()})",
            },
        )
        template.to_zarr(self.temporary, compute=False, mode="w", consolidated=True, zarr_format=2)
        import zarr

        self._group = zarr.open_group(self.temporary, mode="r+", zarr_format=2)

    def write(self, row_start: int, xyz: FloatArray, spectral: np.ndarray) -> None:
        """Rows ``row_start`` onwards: XYZ (R, W, 3) and the spectral bands (R, W, B)."""
        rows = slice(row_start, row_start + xyz.shape[0])
        self._group["spectral"][rows] = spectral.astype(np.float32, copy=False)
        self._group["XYZ"][rows] = xyz.astype(np.float32)
        self._group["sRGB"][rows] = xyz_to_srgb(xyz, adapt_from_xy=self._adapt_from, clip=True).astype(np.float32)

    def commit(self) -> Path:
        """Rename the finished store into place (replacing an older one at the path)."""
        old = None
        if self.path.exists():
            old = self.path.parent / f".{self.path.stem}.{os.getpid()}-{uuid.uuid4().hex}{self.path.suffix}"
            os.replace(self.path, old)
        os.replace(self.temporary, self.path)
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
        return self.path

    def discard(self) -> None:
        shutil.rmtree(self.temporary, ignore_errors=True)

    def __enter__(self) -> ZarrCube:
        return self

    def __exit__(self, kind: type | None, *rest: object) -> None:
        if kind is None:
            self.commit()
        else:
            self.discard()


def write_zarr(path: str | Path, result: RenderResult, scene: Scene, changes: Sequence[str] = ()) -> Path:
    """The Zarr store of a finished render (``result`` rendered from ``scene``)."""
    if result.spectral is None:
        raise ValueError("the render kept no spectral image (render.spectral_step = 0)")
    rows = chunk_rows(scene, result.wavelengths.size)
    with ZarrCube(path, scene, result.method, result.reason, result.wavelengths, rows, changes) as cube:
        for start in range(0, result.xyz.shape[0], rows):
            cube.write(start, result.xyz[start:start + rows], result.spectral[start:start + rows])
    return Path(path)


def prepared_cube(path: str | Path, prepared: PreparedRender, rows_per_chunk: int, changes: Sequence[str] = ()) -> ZarrCube:
    """The ZarrCube a render streamed from ``prepared`` writes into."""
    return ZarrCube(path, prepared.scene, prepared.method, prepared.reason, prepared.band_centres, rows_per_chunk, changes)
