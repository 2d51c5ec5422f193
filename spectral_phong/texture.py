"""Textures: a spatially varying diffuse reflectance O_dλ(u, v) (docs/scene.md, "Textures").

Every texture is held in a linear basis: O_dλ(texel) = Σ_k c_k B_k(λ), the basis spectra
B_k ordered by how much of the texture they carry (an SVD of its texels), so that the
first K of them give the best rank-K approximation. Lookup is bilinear in the
coefficients, hence in reflectance: the reflectance between texels is the bilinear blend
of theirs. Where a ray's footprint covers more than a texel, it is trilinear in a mip pyramid of
the coefficients (``mip_levels``; a checker is box-filtered in closed form instead: _kernels/texture.py).
The sampled methods use every basis function (exact to float rounding);
``factorized`` uses the first K, with K the smallest whose projection error stays within
the render's tolerance (``Texture.rank_for``).

Sources:
- an sRGB image (8- or 16-bit PNG, JPEG or TIFF, read with imagecodecs): decoded to
  linear sRGB, then uplifted per texel by Mallett & Yuksel 2019 [Mallett2019], whose
  reflectance is linear in linear sRGB, r B_r + g B_g + b B_b with B_r + B_g + B_b = 1,
  so it lies in [0, 1] and an image spans at most three basis spectra;
- a reflective spectral EXR: channels ``T.<λ>nm`` of [Fichet2021] (a comma or a point as
  the decimal separator), any wavelengths, each texel a spectrum linear between them;
- a procedural checker of two spectra (nearest-texel lookup, box-filtered over the footprint).

Texture coordinates (u, v) span one copy of the texture over [0, 1)² and repeat beyond
it; v = 0 is the image's bottom row and v = 1 its top (the convention of mesh files).
"""

from __future__ import annotations

import io
import math
import os
import re
import struct
import sys
import tempfile
import warnings
import weakref
import zlib
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import NamedTuple

import numpy as np

from ._kernels import texture as _texture
from ._tables import MALLETT2019, stored_spectrum
from ._types import FloatArray
from .colorimetry import delta_e_2000, srgb_to_linear
from .grid import REFERENCE_GRID
from .schema import InputError
from .spectra import Spectrum

__all__ = ["Texture", "TextureError", "TextureMaps", "cached_rank", "checker_texture", "image_texture", "spectral_exr_texture",
           "mip_levels", "texture_file", "texture_maps",
           "texture_palette"]

# An image's decoded RGB is then at most 192 MiB at 8 bits; and PIL, which reads a JPEG's or TIFF's size, warns of a
# decompression bomb only above it.
MAX_TEXTURE_PIXELS = 8192 * 8192

_SIGNATURES = {"PNG": (b"\x89PNG\r\n\x1a\n",), "JPEG": (b"\xff\xd8\xff",), "TIFF": (b"II*\x00", b"MM\x00*", b"II+\x00", b"MM\x00+"),
               "OpenEXR": (b"v/1\x01",)}
_REFLECTIVE_CHANNEL = re.compile(r"^T\.(\d+(?:[.,]\d*)?)nm$")
_RANK_TOLERANCE = 1e-12  # Gram eigenvalues (squared singular values) below this fraction of the largest are rounding
_WORST_FIRST = 4096  # texels with the largest residuals, checked first when a rank is tried
_PALETTE_TEXELS = 4096  # distinct texels of a texture up to which it gets a palette: at most 4096 × 471 × 8 B = 15 MB


class TextureError(InputError):
    """A texture that cannot be used, with the reason."""


@dataclass(frozen=True, eq=False)
class Texture:
    """A texture in its basis (see the module docstring).

    name : where it came from; basis : (R,) spectra B_k, the most significant first;
    coefficients : (H, W, R) c_k of each texel, row 0 the top; distinct : flat indices of the texels
    where errors are measured (one of each distinct texel, or all of them); distinct_index : (H × W,) each
    texel's position in ``distinct`` (its value's: the kernels' palette, ``texture_palette``); nearest : a checker's
    2 × 2 texels, read nearest-texel and box-filtered over the footprint instead of bilinear in a mip pyramid;
    plane_repeat, surface_repeat : copies of the texture per unit of a
    plane's, and of a sphere's or mesh's, texture coordinates (a checker's squares).
    """

    name: str
    basis: tuple[Spectrum, ...]
    coefficients: FloatArray
    distinct: np.ndarray
    distinct_index: np.ndarray
    nearest: bool = False
    plane_repeat: float = 1.0
    surface_repeat: float = 1.0

    @property
    def rank(self) -> int:
        return len(self.basis)

    @property
    def shape(self) -> tuple[int, int]:
        return self.coefficients.shape[0], self.coefficients.shape[1]

    def reflectance(self, row: int, column: int, wavelengths: FloatArray) -> FloatArray:
        """The reflectance of one texel at ``wavelengths`` nm."""
        return self.coefficients[row, column] @ np.array([b.at(wavelengths) for b in self.basis])

    def projection_error(self, rank: int, emitters: Sequence[FloatArray], white_xyz: FloatArray,
                         enough: float = math.inf) -> float:
        """Largest ΔE2000, over the distinct texels and the ``emitters`` ((L, 3) XYZ weights of each light
        times its spectrum on the 1 nm grid), between a texel and its projection on the first ``rank``
        basis spectra; 0 at the full rank. The texels with the largest residuals are tried first, and
        once the error passes ``enough`` the rest are not: a rank that fails is rejected at once."""
        if rank >= self.rank:
            return 0.0
        flat = self.coefficients.reshape(-1, self.rank)[self.distinct]
        residual = np.einsum("ij,ij->i", flat[:, rank:], flat[:, rank:])
        split = min(_WORST_FIRST, residual.size - 1)
        order = np.argpartition(-residual, split)  # the largest residuals first, unsorted
        basis = np.array([b.on_grid(REFERENCE_GRID) for b in self.basis])
        worst = 0.0
        for chunk in (order[:split + 1], order[split + 1:]):
            if not chunk.size:
                continue
            for weights in emitters:
                basis_xyz = basis @ weights
                exact = flat[chunk] @ basis_xyz
                projected = flat[chunk, :rank] @ basis_xyz[:rank]
                worst = max(worst, float(np.max(delta_e_2000(projected, exact, white_xyz))))
            if worst > enough:
                break
        return worst

    def rank_for(self, tolerance: float, emitters: Sequence[FloatArray], white_xyz: FloatArray) -> tuple[int, float]:
        """The smallest rank whose projection error is within ``tolerance``, and that error."""
        for rank in range(1, self.rank):
            error = self.projection_error(rank, emitters, white_xyz, enough=tolerance)
            if error <= tolerance:
                return rank, error
        return self.rank, 0.0


def _decompose(name: str, texels: FloatArray, channels: FloatArray, wavelengths: FloatArray, shape: tuple[int, int],
               found: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None) -> Texture:
    """The texture whose texel reflectances are texels (D, J) @ channels (J, S), sampled at ``wavelengths``
    (S,): every texel of the image, row-major, or (``found``: np.unique's first index, inverse and
    count of the image's texels) each distinct one.

    With channelsᵀ = Q R (QR), each texel is its row of texels Rᵀ in the orthonormal Q; the
    eigenvectors V of the texel-count-weighted Gram matrix of those rows give the basis (Q V)ᵀ
    and the coefficients texels Rᵀ V: the SVD of the image's texels, exact at full rank."""
    first, inverse, counts = found if found is not None else (np.arange(texels.shape[0]), None, np.ones(texels.shape[0]))
    q, r = np.linalg.qr(channels.T)
    rows = texels @ r.T
    gram = rows.T @ (rows * counts[:, None])
    values, vectors = np.linalg.eigh(gram)
    order = np.argsort(values)[::-1]
    values, vectors = values[order], vectors[:, order]
    rank = max(1, int(np.count_nonzero(values > _RANK_TOLERANCE * max(values[0], 0.0))))
    vectors = vectors[:, :rank]
    coefficients = rows @ vectors
    signs = np.where(coefficients.T @ counts < 0.0, -1.0, 1.0)  # mostly positive coefficients: a stable sign
    coefficients, basis_values = coefficients * signs, (q @ vectors).T * signs[:, None]
    basis = tuple(Spectrum(wavelengths, values, name=f"{name} basis {k}") for k, values in enumerate(basis_values))
    full = np.ascontiguousarray((coefficients if inverse is None else coefficients[inverse.ravel()]).reshape(*shape, rank))
    full.setflags(write=False)
    index = np.arange(texels.shape[0]) if inverse is None else inverse.ravel()
    return Texture(name, basis, full, first, index)


@contextmanager
def _native_stderr() -> Iterator[list[str]]:
    """What native code writes to the stderr descriptor meanwhile (libpng's warnings, OpenEXR's complaints), kept
    off the terminal: its lines, once the block has ended."""
    lines: list[str] = []
    sys.stderr.flush()
    saved = os.dup(2)
    try:
        with tempfile.TemporaryFile() as sink:
            os.dup2(sink.fileno(), 2)
            try:
                yield lines
            finally:
                os.dup2(saved, 2)
                sink.seek(0)
                text = "".join(c if c.isprintable() or c == "\n" else "?" for c in sink.read().decode(errors="replace"))
                lines += [line.strip() for line in text.splitlines() if line.strip()]
    finally:
        os.close(saved)


def _file_start(path: Path, size: int | None = None) -> bytes:
    """The first ``size`` bytes of a texture file (all of it by default), which must exist and not be empty."""
    if not path.exists():
        raise TextureError(f"texture {path}: file not found")
    if not path.is_file():
        raise TextureError(f"texture {path}: {'a directory' if path.is_dir() else 'not a regular file'}, not an image file")
    with path.open("rb") as file:
        data = file.read(-1 if size is None else size)
    if not data:
        raise TextureError(f"texture {path}: the file is empty (0 bytes)")
    return data


def _image_format(path: Path, data: bytes) -> str:
    """The image format whose signature ``data`` starts with."""
    found = next((name for name, signatures in _SIGNATURES.items() if data.startswith(signatures)), None)
    if found is None or found == "OpenEXR":
        raise TextureError(f"texture {path}: not a PNG, JPEG or TIFF image" + (
            "; it is an OpenEXR image (name it .exr)" if found else f" (it starts with {data[:8]!r})"))
    if found == "PNG":
        _check_png(path, data)
    return found


def _check_png(path: Path, data: bytes) -> None:
    """TextureError unless the PNG's chunks are whole, undamaged and hold an image of at least one pixel (libpng
    warns on the terminal and then fails, or silently skips what is damaged)."""
    if data[12:16] != b"IHDR" or len(data) < 33:
        raise TextureError(f"texture {path}: the PNG does not begin with its header chunk (IHDR)")
    width, height = struct.unpack_from(">II", data, 16)
    if width == 0 or height == 0:
        raise TextureError(f"texture {path}: the PNG is {width} × {height} pixels")
    _check_size(path, width, height)
    position, kinds = 8, set()
    while "IEND" not in kinds:
        if position + 12 > len(data):
            raise TextureError(f"texture {path}: the PNG ends after {len(data)} bytes, before its IEND chunk: is it cut short?")
        length, kind = struct.unpack_from(">I4s", data, position)
        if not kind.isalpha():
            raise TextureError(f"texture {path}: the PNG's chunk at byte {position} has no type (four letters): the file is damaged")
        name = kind.decode()
        if position + 12 + length > len(data):
            raise TextureError(f"texture {path}: PNG chunk {name} at byte {position} runs past the end of the file "
                               f"({len(data)} bytes): is it cut short?")
        if zlib.crc32(data[position + 4:position + 8 + length]) != struct.unpack_from(">I", data, position + 8 + length)[0]:
            raise TextureError(f"texture {path}: PNG chunk {name} at byte {position} fails its checksum: the file is damaged")
        kinds.add(name)
        position += 12 + length
    if "IDAT" not in kinds:
        raise TextureError(f"texture {path}: the PNG has no image data (IDAT chunk)")


def _check_size(path: Path, width: int, height: int) -> None:
    """TextureError for an image of more than MAX_TEXTURE_PIXELS, before it is decoded into memory."""
    if width * height > MAX_TEXTURE_PIXELS:
        raise TextureError(f"texture {path}: {width} × {height} pixels, more than {MAX_TEXTURE_PIXELS} (8192²)")


def _read_image(path: Path) -> np.ndarray:
    import imagecodecs
    from PIL import Image

    data = _file_start(path)
    kind = _image_format(path, data)
    if kind != "PNG":  # a PNG's size was read from its header; PIL reads a JPEG's or TIFF's without decoding it
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", Image.DecompressionBombWarning)
                with Image.open(io.BytesIO(data)) as header:
                    size = header.size
        except Image.DecompressionBombError:  # PIL's own limit, above ours
            raise TextureError(f"texture {path}: more than {MAX_TEXTURE_PIXELS} (8192²) pixels") from None
        except Exception:  # a header PIL cannot read: the decoder below names what is wrong
            size = (0, 0)
        _check_size(path, *size)
    decode = {"PNG": imagecodecs.png_decode, "JPEG": imagecodecs.jpeg_decode, "TIFF": imagecodecs.tiff_decode}[kind]
    try:
        with _native_stderr():
            pixels = decode(data)
    except Exception as error:  # each codec raises its own error
        reason = str(error).strip().splitlines()
        raise TextureError(f"texture {path}: cannot decode the {kind} image: {reason[0] if reason else type(error).__name__}") from None
    if pixels.dtype not in (np.uint8, np.uint16):
        raise TextureError(f"texture {path}: expected 8- or 16-bit sRGB, got {pixels.dtype} samples")
    if pixels.ndim == 2:
        pixels = np.repeat(pixels[:, :, None], 3, axis=2)
    if pixels.ndim != 3 or pixels.shape[2] not in (1, 2, 3, 4):
        raise TextureError(f"texture {path}: expected an RGB or grey image, got an array of shape {pixels.shape}")
    if pixels.shape[0] == 0 or pixels.shape[1] == 0:
        raise TextureError(f"texture {path}: the image is {pixels.shape[1]} × {pixels.shape[0]} pixels")
    if pixels.shape[2] <= 2:  # grey, or grey and alpha
        pixels = np.repeat(pixels[:, :, :1], 3, axis=2)
    return pixels[:, :, :3]


@lru_cache(maxsize=1)
def _mallett_basis() -> tuple[FloatArray, FloatArray]:
    wavelengths, basis = stored_spectrum(MALLETT2019, "sRGB")
    return wavelengths, basis.T


def image_texture(path: str | Path) -> Texture:
    """An sRGB image uplifted per texel by [Mallett2019] (see the module docstring)."""
    path = Path(path)
    pixels = _read_image(path)
    height, width, _ = pixels.shape
    levels = int(np.iinfo(pixels.dtype).max)
    decoded = srgb_to_linear(np.arange(levels + 1) / levels)
    linear = decoded[pixels.reshape(-1, 3)]  # every texel: the error of a rank is checked worst first, duplicates cost little
    wavelengths, basis = _mallett_basis()
    return _decompose(f"image {path.name}", linear, basis, wavelengths, (height, width))


def _channel_wavelength(name: str) -> float | None:
    match = _REFLECTIVE_CHANNEL.match(name)
    return float(match.group(1).replace(",", ".")) if match else None


def spectral_exr_texture(path: str | Path) -> Texture:
    """A reflective spectral EXR (``T.<λ>nm`` channels of [Fichet2021]) as a texture."""
    import OpenEXR

    path = Path(path)
    if not _file_start(path, 4).startswith(_SIGNATURES["OpenEXR"]):
        raise TextureError(f"texture {path}: not an OpenEXR file (it does not start with EXR's signature)")
    try:
        with _native_stderr() as complaints, OpenEXR.File(str(path), separate_channels=True) as exr:
            channels = {name: np.asarray(channel.pixels, dtype=np.float64) for name, channel in exr.channels().items()}
    except Exception as error:  # the bindings raise RuntimeError or ValueError for damaged files
        reason = complaints[0].removeprefix(f"{path}: ") if complaints else str(error).strip().replace("\n", " ")
        raise TextureError(f"texture {path}: cannot read the EXR: {reason}") from None
    reflective = {name: _channel_wavelength(name) for name in channels if name.startswith("T.")}
    bad = [name for name, wavelength in reflective.items() if wavelength is None]
    if bad:
        raise TextureError(f"texture {path}: channel {bad[0]!r} is not T.<wavelength>nm (e.g. T.550,000000nm)")
    if len(reflective) < 2:
        emissive = any(name.startswith("S0.") for name in channels)
        raise TextureError(f"texture {path}: expected reflective channels T.<wavelength>nm (at least two), found "
                           + ("emissive S0. channels only: a texture is a reflectance" if emissive else
                              f"{', '.join(sorted(channels)) or 'none'}"))
    names = sorted(reflective, key=lambda name: reflective[name])  # type: ignore[arg-type,return-value]
    wavelengths = np.array([reflective[name] for name in names], dtype=np.float64)
    if np.any(np.diff(wavelengths) <= 0.0):
        raise TextureError(f"texture {path}: two channels name the same wavelength")
    cube = np.stack([channels[name] for name in names], axis=-1)
    height, width, _ = cube.shape
    texels = cube.reshape(-1, len(names))
    broken = ~np.all(np.isfinite(texels), axis=1)
    if np.any(broken):
        row, column = divmod(int(np.argmax(broken)), width)
        raise TextureError(f"texture {path}: texel (row {row}, column {column}) is NaN or infinite")
    outside = np.any((texels < 0.0) | (texels > 1.0), axis=1)
    if np.any(outside):
        row, column = divmod(int(np.argmax(outside)), width)
        raise TextureError(f"texture {path}: texel (row {row}, column {column}) has a reflectance outside [0, 1] "
                           f"({texels[row * width + column].min():.4g} to {texels[row * width + column].max():.4g})")
    unique, *found = np.unique(texels, axis=0, return_index=True, return_inverse=True, return_counts=True)
    return _decompose(f"spectral EXR {path.name}", unique, np.eye(len(names)), wavelengths, (height, width), tuple(found))


def checker_texture(first: Spectrum, second: Spectrum, scale: float) -> Texture:
    """Squares of ``first`` and ``second``: of ``scale`` units of a plane's texture coordinates, or 1/``scale``
    of a sphere's or mesh's texture; a square of ``first`` at the origin."""
    if not (math.isfinite(scale) and scale > 0.0):
        raise TextureError(f"checker scale must be a positive number, got {scale}")
    for spectrum in (first, second):
        if spectrum.has_lines or (spectrum.values.size and (spectrum.values.min() < 0.0 or spectrum.values.max() > 1.0)):
            raise TextureError(f"checker spectrum {spectrum.name or 'inline'} is not a reflectance in [0, 1]")
    # Row 0 is the top (v just below 1): the square at the origin, v in [0, ½), is in row 1.
    pattern = np.array([[[0.0, 1.0], [1.0, 0.0]], [[1.0, 0.0], [0.0, 1.0]]])
    pattern.setflags(write=False)
    return Texture(f"checker {first.name or 'inline'} / {second.name or 'inline'}", (first, second), pattern,
                   np.array([0, 1]), np.array([0, 1, 1, 0]), nearest=True, plane_repeat=1.0 / (2.0 * scale), surface_repeat=scale / 2.0)


def texture_file(path: str | Path) -> Texture:
    """The texture of an image or a spectral EXR, by the file's extension."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix == ".exr":
        return spectral_exr_texture(path)
    if suffix in (".png", ".jpg", ".jpeg", ".tif", ".tiff"):
        return image_texture(path)
    raise TextureError(f"texture {path}: expected a .png, .jpg, .tif or .exr file, got '{suffix or 'no extension'}'")


class TextureMaps(NamedTuple):
    """Every texture's coefficients, as the kernels read them (_kernels/texture.py): layout (T,
    TEXTURE_COLUMNS) offset, width, height, basis functions used, checker flag and mip levels per texture;
    texels (N, K) the coefficients of all their texels and mip levels (``mip_levels``), zero past a texture's rank."""

    layout: FloatArray
    texels: FloatArray


def _halve(values: FloatArray, axis: int) -> FloatArray:
    """``values`` box-filtered from n to max(1, ⌊n/2⌋) along ``axis``: each new texel the area average of the old ones
    under it, n/m of them (2 where n is even; up to 3, in part, where n is odd), so that the mean is kept."""
    n = values.shape[axis]
    m = max(1, n // 2)
    low = np.arange(m) * (n / m)
    first = np.floor(low).astype(np.int64)
    out = np.zeros_like(np.take(values, np.arange(m), axis=axis))
    for tap in range(4):
        j = np.minimum(first + tap, n - 1)
        overlap = np.clip(np.minimum(low + n / m, first + tap + 1) - np.maximum(low, first + tap), 0.0, None) * (m / n)
        shape = [1] * values.ndim
        shape[axis] = m
        out += np.take(values, j, axis=axis) * overlap.reshape(shape)
    return out


def mip_levels(coefficients: FloatArray) -> list[FloatArray]:
    """The mip pyramid of a texture's (H, W, R) coefficients, level 0 first, down to 1 × 1: each level the box
    filter of the one below to half its size [Williams1983] (``_halve``: 2 × 2 averages where a side is even). Its
    texels are convex averages, so their reflectances stay within the texture's, and every level keeps its mean."""
    levels = [coefficients]
    while levels[-1].shape[0] > 1 or levels[-1].shape[1] > 1:
        levels.append(_halve(_halve(levels[-1], 0), 1))
    return levels


def texture_maps(textures: tuple[Texture, ...], ranks: tuple[int, ...] | None = None) -> TextureMaps:
    """The TextureMaps of ``textures``, each with ``ranks`` basis functions (default: all of them)."""
    return _cached_texture_maps(textures, ranks or tuple(t.rank for t in textures))


@lru_cache(maxsize=4)
def _cached_texture_maps(textures: tuple[Texture, ...], ranks: tuple[int, ...]) -> TextureMaps:
    """texture_maps, built once: auto's probes and the render share the copy of the texels."""
    layout = np.zeros((len(textures), _texture.TEXTURE_COLUMNS))
    pyramids = [[t.coefficients] if t.nearest else mip_levels(t.coefficients) for t in textures]
    texels = np.zeros((sum(level.shape[0] * level.shape[1] for levels in pyramids for level in levels),
                       max((t.rank for t in textures), default=0)))
    offset = 0
    for row, texture, rank, levels in zip(layout, textures, ranks, pyramids, strict=True):
        row[_texture.TEXTURE_RANK], row[_texture.TEXTURE_CHECKER] = rank, float(texture.nearest)
        row[_texture.TEXTURE_LEVELS] = len(levels)
        for index, level in enumerate(levels):
            height, width = level.shape[:2]
            column = _texture.TEXTURE_OFFSET if index == 0 else _texture.TEXTURE_MIP + 3 * (index - 1)
            row[column:column + 3] = offset, width, height
            texels[offset:offset + width * height, :texture.rank] = level.reshape(-1, texture.rank)
            offset += width * height
    return TextureMaps(layout, texels)  # shared, not to be modified (writable: numba types read-only arrays apart)


_RANKS: weakref.WeakKeyDictionary[Texture, dict[tuple[float, bytes, bytes], tuple[int, float]]] = weakref.WeakKeyDictionary()


def cached_rank(texture: Texture, key: tuple[float, bytes, bytes], functionals: tuple[FloatArray, ...],
                white: FloatArray) -> tuple[int, float]:
    """Texture.rank_for at the tolerance key[0] under ``functionals``, once per texture and lighting (``key``): auto's
    probes and the render share it."""
    known = _RANKS.setdefault(texture, {})
    if key not in known:
        known[key] = texture.rank_for(key[0], functionals, white)
    return known[key]


def texture_palette(textures: tuple[Texture, ...], texture_basis: FloatArray) -> tuple[np.ndarray, FloatArray]:
    """The texel palette of ``textures`` (texture_maps at full rank) on a method's samples, whose basis spectra there are
    ``texture_basis`` (T, K, S): per texel (N,) int64 its row of the palette (P, S) of distinct reflectances, or -1.

    Where a texture has at most _PALETTE_TEXELS distinct texels (a chart's patches, a checker), a kernel blends
    the reflectances of its four texels at each sample (4 reads) instead of their rank K coefficients and then
    the K basis spectra (5K): the same bilinear blend of the same reflectances, in another order. Its mip levels
    join the palette texel by texel, the coarsest first, while it stays within _PALETTE_TEXELS rows for the
    texture: a lookup whose levels are there reads them from it (8 reads, trilinear)."""
    layout, texels = texture_maps(textures)
    texel_palette = np.full(texels.shape[0], -1, dtype=np.int64)
    rows, count = [], 0
    for t, texture in enumerate(textures):
        if texture.distinct.size <= _PALETTE_TEXELS:
            distinct = texture.coefficients.reshape(-1, texture.rank)[texture.distinct]
            rows.append(distinct @ texture_basis[t, :texture.rank])
            offset = int(layout[t, _texture.TEXTURE_OFFSET])
            texel_palette[offset:offset + texture.distinct_index.size] = count + texture.distinct_index
            count += texture.distinct.size
            room = _PALETTE_TEXELS - texture.distinct.size
            for level in range(int(layout[t, _texture.TEXTURE_LEVELS]) - 1, 0, -1):
                column = _texture.TEXTURE_MIP + 3 * (level - 1)
                offset, size = int(layout[t, column]), int(layout[t, column + 1] * layout[t, column + 2])
                if size > room:
                    break
                rows.append(texels[offset:offset + size, :texture.rank] @ texture_basis[t, :texture.rank])
                texel_palette[offset:offset + size] = count + np.arange(size)
                count, room = count + size, room - size
    palette = np.concatenate(rows) if rows else np.empty((0, texture_basis.shape[2]))
    return texel_palette, palette
