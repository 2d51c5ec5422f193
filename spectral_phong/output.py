"""Image files: a float32 EXR (XYZ and linear sRGB), a spectral EXR, and an 8-bit sRGB PNG.

The spectral EXR follows Fichet, Pacanowski & Wilkie, "An OpenEXR Layout for
Spectral Images", JCGT 10(3), 2021 [Fichet2021], §3: emissive channels named
``S0.<wavelength>nm`` with a comma as the decimal separator (``S0.550,000000nm``),
header attribute ``spectralLayoutVersion`` = "1.0", and R, G, B preview channels
(linear sRGB). The attribute ``spectralUnits`` says what the bands are (``SPECTRAL_UNITS``);
``emissiveUnits`` = "W.m^-2.sr^-1", which [Fichet2021] reserves for absolute radiance, is
there only where ``render.units = "absolute"``. Every file is written to a temporary
name in the target folder (``.<name>.<pid>-<random><suffix>``) and renamed into
place, so a failed or interrupted write leaves no partial file and never replaces
a finished one. Before writing, a writer removes the temporaries of its own output
left by processes that no longer run (a render killed with SIGKILL).
"""

from __future__ import annotations

import os
import re
import shutil
import time
import uuid
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import OpenEXR
from PIL import Image

from ._jit import in_parallel, workers
from ._kernels import layout as _layout
from .pipeline import RenderResult
from .scene import DEFAULT_EXR_COMPRESSION, EXR_COMPRESSIONS, OUTPUTS, SPECTRAL_DTYPES, RenderSettings
from .schema import InputError

__all__ = ["EMISSIVE_UNITS", "SPECTRAL_UNITS", "atomic_path", "png_pixels", "remove_stale_temporaries",
           "spectral_channel_name", "write_exr", "write_outputs", "write_png", "write_spectral_exr"]

SPECTRAL_UNITS = {
    "relative": "relative spectral radiance: a white diffuser lit by the scene's white reads the white's spectrum "
                "scaled to a luminance-weighted mean of 1 (Y = 1), the scale of the XYZ channels",
    "absolute": "spectral radiance in W.m^-2.sr^-1.nm^-1, from lights in W.m^-2.nm^-1 (directional) or "
                "W.sr^-1.nm^-1 (point) and emission and background in W.m^-2.sr^-1.nm^-1",
}
EMISSIVE_UNITS = "W.m^-2.sr^-1"  # [Fichet2021]'s one value, per nm of the bands
_HALF_MAX = float(np.finfo(np.float16).max)


def _process_runs(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True  # it runs, as another user
    return True


def remove_stale_temporaries(path: Path) -> list[Path]:
    """Remove the temporaries of ``path`` whose writing process no longer runs; return them.

    Only names of the form ``.<stem>.<pid>-<32 hex digits><suffix>`` beside ``path`` are
    candidates, so unrelated files, and the temporaries of a live render, are left alone.
    """
    pattern = re.compile(rf"\.{re.escape(path.stem)}\.(\d+)-[0-9a-f]{{32}}{re.escape(path.suffix)}")
    removed = []
    for candidate in path.parent.iterdir() if path.parent.is_dir() else ():
        match = pattern.fullmatch(candidate.name)
        if match and not _process_runs(int(match[1])):
            if candidate.is_dir():  # a Zarr store
                shutil.rmtree(candidate, ignore_errors=True)
            else:
                candidate.unlink(missing_ok=True)
            removed.append(candidate)
    return removed


@contextmanager
def atomic_path(path: Path) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; rename it over ``path`` on success, remove it on any failure
    or interruption (KeyboardInterrupt and the CLI's signal exceptions are BaseExceptions)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    remove_stale_temporaries(path)
    temporary = path.parent / f".{path.stem}.{os.getpid()}-{uuid.uuid4().hex}{path.suffix}"
    # Not tempfile.mkstemp: its files are 0600, and the output should get the umask's mode.
    os.close(os.open(temporary, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666))
    try:
        yield Path(temporary)
        os.replace(temporary, path)
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise


def spectral_channel_name(wavelength_nm: float) -> str:
    """``S0.550,000000nm``: C's %f of the wavelength with ',' for '.' ([Fichet2021] §3.1)."""
    return "S0." + f"{wavelength_nm:f}".replace(".", ",") + "nm"


def _compression(name: str) -> object:
    """OpenEXR's constant for a ``render.exr_compression`` name."""
    if name not in EXR_COMPRESSIONS:
        raise ValueError(f"compression must be one of {', '.join(EXR_COMPRESSIONS)}, got {name!r}")
    return OpenEXR.NO_COMPRESSION if name == "none" else getattr(OpenEXR, f"{name.upper()}_COMPRESSION")


def _write(path: Path, header: dict[str, object], channels: dict[str, np.ndarray], compression: str) -> None:
    if OpenEXR.global_thread_count() == 0:
        OpenEXR.set_global_thread_count(workers())  # compress on every core (its default is on the caller's thread)
    header = {"compression": _compression(compression), "type": OpenEXR.scanlineimage, **header}
    planes = {name: np.ascontiguousarray(values) for name, values in channels.items()}
    with atomic_path(path) as temporary:
        with OpenEXR.File(header, planes) as exr:
            exr.write(str(temporary))


def _planes(image: np.ndarray, dtype: type) -> list[np.ndarray]:
    """The channels of an (H, W, C) image as contiguous (H, W) planes of float32 or float16, in one pass."""
    height, width, channels = image.shape
    pixels = np.ascontiguousarray(image).reshape(-1, channels)
    if dtype is np.float16:
        bits = np.empty((channels, height * width), np.uint16)
        in_parallel(_layout.half_planes, np.ascontiguousarray(pixels, dtype=np.float32).view(np.uint32), bits)
        out = bits.view(np.float16)
    else:
        out = np.empty((channels, height * width), dtype)
        # float32 in as well: one specialisation of the kernel to compile, and the contiguous cast is cheap.
        in_parallel(_layout.planes, np.ascontiguousarray(pixels, dtype=np.float32), out)
    return list(out.reshape(channels, height, width))


def _check_half_range(spectral: np.ndarray) -> None:
    largest = float(np.max(np.abs(spectral), initial=0.0))
    if largest > _HALF_MAX:
        raise InputError(f'render.spectral_dtype = "half": the spectral image reaches {largest:.4g}, beyond '
                         f'half\'s largest value {_HALF_MAX:g}; use "float32"')


def write_exr(path: str | Path, result: RenderResult, compression: str = DEFAULT_EXR_COMPRESSION) -> Path:
    """Float32 EXR with channels XYZ.X/Y/Z (CIE XYZ, Y = 1 white) and R, G, B (linear sRGB)."""
    xyz, rgb = _planes(result.xyz, np.float32), _planes(result.linear_srgb, np.float32)
    channels = {f"XYZ.{c}": xyz[i] for i, c in enumerate("XYZ")} | {c: rgb[i] for i, c in enumerate("RGB")}
    _write(Path(path), {"renderMethod": result.method}, channels, compression)
    return Path(path)


def write_spectral_exr(path: str | Path, result: RenderResult, compression: str = DEFAULT_EXR_COMPRESSION,
                       dtype: str = "float32") -> Path:
    """Spectral EXR of ``result.spectral`` (see the module docstring), its spectral channels in ``dtype``
    ("float32", or "half": half the size, 11 significant bits, values up to 65504)."""
    if result.spectral is None:
        raise ValueError("the render kept no spectral image (render.spectral_step = 0)")
    if dtype not in SPECTRAL_DTYPES:
        raise ValueError(f"dtype must be one of {', '.join(SPECTRAL_DTYPES)}, got {dtype!r}")
    if dtype == "half":
        _check_half_range(result.spectral)
    rgb = _planes(result.linear_srgb, np.float32)
    bands = _planes(result.spectral, np.float16 if dtype == "half" else np.float32)
    channels = {c: rgb[i] for i, c in enumerate("RGB")}
    channels |= {spectral_channel_name(w): bands[i] for i, w in enumerate(result.wavelengths)}
    header = {"spectralLayoutVersion": "1.0", "spectralUnits": SPECTRAL_UNITS[result.units], "renderMethod": result.method}
    if result.units == "absolute":
        header["emissiveUnits"] = EMISSIVE_UNITS
    _write(Path(path), header, channels, compression)
    return Path(path)


def png_pixels(result: RenderResult) -> np.ndarray:
    """(H, W, 3) uint8: ``result.srgb`` (already encoded and clipped) as the PNG stores it."""
    return np.round(result.srgb * 255.0).astype(np.uint8)


def write_png(path: str | Path, result: RenderResult) -> Path:
    """8-bit sRGB PNG of ``result.srgb`` (``png_pixels``)."""
    pixels = png_pixels(result)
    path = Path(path)
    with atomic_path(path) as temporary:
        Image.fromarray(pixels).save(temporary, format="PNG")
    return path


def write_outputs(folder: Path, stem: str, result: RenderResult, settings: RenderSettings,
                  started: Callable[[Path], None] = lambda path: None) -> dict[Path, float]:
    """The files of ``render.outputs`` but zarr (docs/cli.md): the EXR, the spectral EXR (where the render
    kept a spectral image) and the PNG as ``folder/stem*``, with ``render.exr_compression`` and
    ``render.spectral_dtype``; ``started`` is told each file before it is written. Returns the seconds
    each file took, its colour conversion included."""
    writers: dict[Path, Callable[[Path], Path]] = {
        folder / f"{stem}.exr": lambda path: write_exr(path, result, settings.exr_compression),
        folder / f"{stem}_spectral.exr": lambda path: write_spectral_exr(path, result, settings.exr_compression,
                                                                         settings.spectral_dtype),
        folder / f"{stem}.png": lambda path: write_png(path, result),
    }
    writers = {path: write for (path, write), output in zip(writers.items(), OUTPUTS) if output in settings.outputs}
    if result.spectral is None:
        writers.pop(folder / f"{stem}_spectral.exr", None)
    elif settings.spectral_dtype == "half":
        _check_half_range(result.spectral)  # before any file: all of them, or none
    seconds = {}
    for path, write in writers.items():
        started(path)
        tick = time.perf_counter()
        write(path)
        seconds[path] = time.perf_counter() - tick
    return seconds
