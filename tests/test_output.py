"""EXR and PNG files read back: channel names, header attributes, values."""

import dataclasses
import os
import stat

import numpy as np
import OpenEXR
import pytest
from PIL import Image

import spectral_phong as sp
from spectral_phong.output import _planes, spectral_channel_name, write_exr, write_outputs, write_png, write_spectral_exr
from spectral_phong.scene import EXR_COMPRESSIONS
from spectral_phong.schema import InputError

from .tolerances import FLOAT32_REL

SCENE = {
    "render": {"width": 24, "height": 16, "spectral_step": 50, "spectral_range": [400, 700]},
    "ambient": {"intensity": 0.1},
    "lights": [{"type": "point", "position": [2, 2, 5]}],
    "materials": [{"name": "m", "diffuse": "colorchecker:yellow"}],
    "objects": [{"type": "sphere", "center": [0, 0, 0], "radius": 1.5, "material": "m"}],
}


@pytest.fixture(scope="module")
def result():
    return sp.render(sp.Scene.from_dict(SCENE), "reference")


def test_spectral_channel_name_follows_fichet_layout():
    assert spectral_channel_name(550.0) == "S0.550,000000nm"
    assert spectral_channel_name(632.8) == "S0.632,800000nm"


def test_exr_has_labelled_xyz_and_linear_srgb(tmp_path, result):
    path = write_exr(tmp_path / "image.exr", result)
    with OpenEXR.File(str(path), separate_channels=True) as exr:
        channels = exr.channels()
        assert set(channels) == {"XYZ.X", "XYZ.Y", "XYZ.Z", "R", "G", "B"}
        for i, name in enumerate(("XYZ.X", "XYZ.Y", "XYZ.Z")):
            assert channels[name].pixels.dtype == np.float32
            np.testing.assert_allclose(channels[name].pixels, result.xyz[..., i], rtol=FLOAT32_REL, atol=1e-30)
        linear = sp.xyz_to_srgb(result.xyz, encode=False)
        np.testing.assert_allclose(channels["G"].pixels, linear[..., 1], rtol=FLOAT32_REL, atol=1e-30)


def test_spectral_exr_has_fichet_channels_and_header(tmp_path, result):
    path = write_spectral_exr(tmp_path / "spectral.exr", result)
    with OpenEXR.File(str(path), separate_channels=True) as exr:
        header, channels = exr.header(), exr.channels()
        assert header["spectralLayoutVersion"] == "1.0"
        assert "emissiveUnits" not in header and header["spectralUnits"].startswith("relative spectral radiance")
        expected = {f"S0.{w},000000nm" for w in (400, 450, 500, 550, 600, 650, 700)}
        assert expected | {"R", "G", "B"} == set(channels)
        np.testing.assert_array_equal(channels["S0.550,000000nm"].pixels, result.spectral[..., 3])


@pytest.mark.parametrize("compression", EXR_COMPRESSIONS)
def test_every_exr_compression_is_lossless(tmp_path, result, compression):
    path = write_spectral_exr(tmp_path / "spectral.exr", result, compression=compression)
    with OpenEXR.File(str(path), separate_channels=True) as exr:
        assert exr.header()["compression"] == getattr(OpenEXR, "NO_COMPRESSION" if compression == "none"
                                                      else f"{compression.upper()}_COMPRESSION")
        for i, w in enumerate(result.wavelengths):
            np.testing.assert_array_equal(exr.channels()[spectral_channel_name(w)].pixels, result.spectral[..., i])


def test_half_spectral_exr_rounds_each_band_to_nearest_half(tmp_path, result):
    path = write_spectral_exr(tmp_path / "spectral.exr", result, dtype="half")
    with OpenEXR.File(str(path), separate_channels=True) as exr:
        channels = exr.channels()
        for i, w in enumerate(result.wavelengths):
            pixels = channels[spectral_channel_name(w)].pixels
            assert pixels.dtype == np.float16
            # numpy's float32 → float16 cast rounds to nearest, ties to even: bit for bit the same.
            np.testing.assert_array_equal(pixels.view(np.uint16), result.spectral[..., i].astype(np.float16).view(np.uint16))
        assert channels["R"].pixels.dtype == np.float32  # the preview stays float32


def test_half_spectral_exr_refuses_values_beyond_half_range(tmp_path, result):
    bright = dataclasses.replace(result, spectral=result.spectral * 1e6)
    with pytest.raises(InputError, match="65504"):
        write_spectral_exr(tmp_path / "spectral.exr", bright, dtype="half")
    assert list(tmp_path.iterdir()) == []


def test_channel_planes_equal_numpys_transpose_for_every_dtype():
    image = np.random.default_rng(5).normal(size=(37, 29, 11)).astype(np.float32)
    image[0, 0, :4] = [np.inf, -np.inf, 1e-8, -6e-5]  # overflow-free specials and half subnormals
    for dtype in (np.float32, np.float16):
        planes = _planes(image, dtype)
        assert len(planes) == 11 and all(p.flags.c_contiguous and p.dtype == dtype for p in planes)
        np.testing.assert_array_equal(np.stack(planes), np.moveaxis(image, -1, 0).astype(dtype))
    np.testing.assert_array_equal(np.stack(_planes(image.astype(np.float64), np.float32)), np.moveaxis(image, -1, 0))


def test_png_is_8_bit_srgb_of_the_render(tmp_path, result):
    path = write_png(tmp_path / "image.png", result)
    pixels = np.asarray(Image.open(path))
    assert pixels.dtype == np.uint8 and pixels.shape == (16, 24, 3)
    np.testing.assert_array_equal(pixels, np.round(result.srgb * 255).astype(np.uint8))


def test_failed_write_leaves_no_file(tmp_path, result, monkeypatch):
    def explode(*args, **kwargs):
        raise OSError("disk full")

    monkeypatch.setattr(OpenEXR.File, "write", explode)
    with pytest.raises(OSError):
        write_exr(tmp_path / "image.exr", result)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("umask", [0o022, 0o077])
def test_written_files_get_the_umask_mode(tmp_path, result, umask):
    previous = os.umask(umask)
    try:
        paths = [write_png(tmp_path / "image.png", result), write_exr(tmp_path / "image.exr", result),
                 write_spectral_exr(tmp_path / "spectral.exr", result)]
    finally:
        os.umask(previous)
    assert [stat.S_IMODE(p.stat().st_mode) for p in paths] == [0o666 & ~umask] * 3


def test_outputs_are_all_written_or_none_when_half_cannot_hold_the_image(tmp_path, result):
    settings = dataclasses.replace(sp.Scene.from_dict(SCENE).render, spectral_dtype="half")
    bright = dataclasses.replace(result, spectral=result.spectral * 1e6)
    with pytest.raises(InputError, match="render.spectral_dtype"):
        write_outputs(tmp_path, "image", bright, settings)
    assert list(tmp_path.iterdir()) == []
    written = write_outputs(tmp_path, "image", result, settings)
    assert sorted(p.name for p in written) == ["image.exr", "image.png", "image_spectral.exr"]
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(p.name for p in written)
