"""Packs the sampled shading kernel's named inputs from plain arrays, for kernel-level tests."""

import numpy as np

from spectral_phong._jit import in_parallel
from spectral_phong._kernels import phong
from spectral_phong._kernels.texture import TEXTURE_COLUMNS
from spectral_phong.geometry import GeometryBuffer
from spectral_phong.methods import SpectralSampling
from spectral_phong.texture import TextureMaps


def shade_points(normal, to_viewer, to_light, light_distance, visibility, coefficients, attenuation, diffuse, f0, ior_n,
                 ior_k, light_spd, ambient_spd, weights, bands=None, band_scale=None, n_bands=0):
    """XYZ (N, 3) and float32 bands (N, n_bands) of N points of material 0 through ``phong.shade_sampled``."""
    n_points, n_samples = normal.shape[0], light_spd.shape[1]
    geometry = GeometryBuffer(np.zeros(n_points, np.int32), normal, to_viewer, to_light, light_distance, visibility,
                              np.full(n_points, -1, np.int64), np.zeros((n_points, 2)), np.zeros((n_points, 2)),
                              np.zeros(n_points))
    bands = np.full(n_samples, -1, np.int64) if bands is None else np.asarray(bands, np.int64)
    band_scale = np.empty(0) if band_scale is None else band_scale
    sampling = SpectralSampling(np.arange(n_samples, dtype=float), weights, diffuse, f0, ior_n, ior_k, light_spd,
                                ambient_spd, np.arange(n_bands, dtype=float), bands, band_scale, np.zeros((0, 0, n_samples)))
    no_textures = TextureMaps(np.zeros((0, TEXTURE_COLUMNS)), np.zeros((0, 0)))
    xyz, spectral = np.empty((n_points, 3)), np.empty((n_points, n_bands), np.float32)
    in_parallel(phong.shade_sampled, tuple(geometry), (coefficients, attenuation), tuple(sampling), tuple(no_textures), xyz,
                spectral)
    return xyz, spectral
