"""Image files: a float32 EXR (XYZ and linear sRGB), a spectral EXR, and an 8-bit sRGB PNG.

The spectral EXR follows Fichet, Pacanowski & Wilkie, "An OpenEXR Layout for
Spectral Images", JCGT 10(3), 2021 [Fichet2021], §3: emissive channels named
``S0.<wavelength>nm`` with a comma as the decimal separator (``S0.550,000000nm``),
header attributes ``spectralLayoutVersion`` = "1.0" and ``emissiveUnits``, and
R, G, B preview channels (linear sRGB). Every file is written to a temporary
name in the target folder (``.<name>.<pid>-<random><suffix>``) and renamed into
place, so a failed or interrupted write leaves no partial file and never replaces
a finished one. Before writing, a writer removes the temporaries of its own output
left by processes that no longer run (a render killed with SIGKILL).
"""

from __future__ import annotations

import os
import re
import uuid
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import OpenEXR
from PIL import Image

from .colorimetry import xyz_to_srgb
from .pipeline import RenderResult

__all__ = ["remove_stale_temporaries", "spectral_channel_name", "write_exr", "write_png", "write_spectral_exr"]

EMISSIVE_UNITS = "W.m^-2.sr^-1"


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
            candidate.unlink(missing_ok=True)
            removed.append(candidate)
    return removed


@contextmanager
def _atomic(path: Path) -> Iterator[Path]:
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


def _write(path: Path, header: dict[str, object], channels: dict[str, np.ndarray]) -> None:
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage, **header}
    planes = {name: np.ascontiguousarray(values, dtype=np.float32) for name, values in channels.items()}
    with _atomic(path) as temporary:
        with OpenEXR.File(header, planes) as exr:
            exr.write(str(temporary))


def _linear_srgb(result: RenderResult) -> np.ndarray:
    return xyz_to_srgb(result.xyz, encode=False)


def write_exr(path: str | Path, result: RenderResult) -> Path:
    """Float32 EXR with channels XYZ.X/Y/Z (CIE XYZ, Y = 1 white) and R, G, B (linear sRGB)."""
    rgb = _linear_srgb(result)
    channels = {f"XYZ.{c}": result.xyz[..., i] for i, c in enumerate("XYZ")}
    channels |= {c: rgb[..., i] for i, c in enumerate("RGB")}
    _write(Path(path), {"renderMethod": result.method}, channels)
    return Path(path)


def write_spectral_exr(path: str | Path, result: RenderResult) -> Path:
    """Spectral EXR of ``result.spectral`` (see the module docstring)."""
    if result.spectral is None:
        raise ValueError("the render kept no spectral image (render.spectral_step = 0)")
    rgb = _linear_srgb(result)
    channels = {c: rgb[..., i] for i, c in enumerate("RGB")}
    channels |= {spectral_channel_name(w): result.spectral[..., i] for i, w in enumerate(result.wavelengths)}
    header = {"spectralLayoutVersion": "1.0", "emissiveUnits": EMISSIVE_UNITS, "renderMethod": result.method}
    _write(Path(path), header, channels)
    return Path(path)


def write_png(path: str | Path, result: RenderResult) -> Path:
    """8-bit sRGB PNG of ``result.srgb`` (already encoded and clipped)."""
    pixels = np.round(result.srgb * 255.0).astype(np.uint8)
    path = Path(path)
    with _atomic(path) as temporary:
        Image.fromarray(pixels).save(temporary, format="PNG")
    return path


WRITERS: dict[str, tuple[str, Callable[[str | Path, RenderResult], Path]]] = {
    "exr": (".exr", write_exr),
    "spectral_exr": ("_spectral.exr", write_spectral_exr),
    "png": (".png", write_png),
}
