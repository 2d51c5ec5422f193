"""What textures cost: the built-in ``textured`` scene at 1 MP against the same geometry untextured,
and the set-up of a 1024² image texture.

    python benchmarks/texture_cost.py [--width 1336] [--height 750] [--rounds 7]

1. Render time with ``factorized`` (and ``reference`` for its error), textured against the scene
   with every texture replaced by a constant spectrum: warm, interleaved rounds (each round renders
   both once, so the host's drift falls on both), the median of each. The textured render's set-up
   (texture maps, the basis rank each texture needs, the factorized terms) is inside its time.
2. Set-up of a 1024² sRGB image: decoding, uplift and basis (``image_texture``), then the choice of
   rank under the scene's lamps (``methods.texture_ranks``) and the kernels' maps
   (``texture.texture_maps``): for random noise (every texel a new colour: the worst case) and a
   smooth gradient. Cold (the first call) and warm (median of 5) separately.
"""

import argparse
import statistics
import tempfile
import time
import tomllib
from dataclasses import replace
from pathlib import Path

import imagecodecs
import numpy as np

import spectral_phong as sp
from spectral_phong.colorimetry import delta_e_2000
from spectral_phong.methods import texture_ranks
from spectral_phong.scenes import builtin_scene_path
from spectral_phong.texture import image_texture, texture_maps


def interleaved(functions, rounds):
    """Median seconds and last value of each function, over rounds that run each once in turn, after a warm-up."""
    values = [function() for function in functions]
    times = [[] for _ in functions]
    for _ in range(rounds):
        for index, function in enumerate(functions):
            started = time.perf_counter()
            values[index] = function()
            times[index].append(time.perf_counter() - started)
    return [(statistics.median(spent), value) for spent, value in zip(times, values)]


def scenes(width, height):
    path = builtin_scene_path("textured")
    data = tomllib.loads(path.read_text())
    data["render"].update(width=width, height=height, spectral_step=0)
    plain = {**data, "materials": [{**m, "diffuse": "constant:0.5"} if isinstance(m.get("diffuse"), dict) else m
                                   for m in data["materials"]]}
    return (sp.Scene.from_dict(data, str(path), path.parent), sp.Scene.from_dict(plain, str(path), path.parent))


def timed(function, repeats=5):
    started = time.perf_counter()
    value = function()
    cold = time.perf_counter() - started
    warm = []
    for _ in range(repeats):
        started = time.perf_counter()
        function()
        warm.append(time.perf_counter() - started)
    return cold, statistics.median(warm), value


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--width", type=int, default=1336)
    parser.add_argument("--height", type=int, default=750)
    parser.add_argument("--rounds", type=int, default=7)
    args = parser.parse_args()
    textured, plain = scenes(args.width, args.height)
    megapixels = args.width * args.height / 1e6
    (textured_s, textured_result), (plain_s, _) = interleaved(
        [lambda: sp.render(textured, "factorized", spectral=False), lambda: sp.render(plain, "factorized", spectral=False)],
        args.rounds)
    ranks, error = texture_ranks(textured)
    reference = sp.render(textured, "reference", spectral=False).xyz
    measured = delta_e_2000(textured_result.xyz, reference, textured.white_xyz())
    print(f"textured scene, {args.width}×{args.height} ({megapixels:.2f} MP), factorized, warm median of {args.rounds} "
          f"interleaved rounds:")
    print(f"  textured {textured_s:.3f} s, untextured (same geometry) {plain_s:.3f} s: {textured_s / plain_s:.2f}×")
    print(f"  basis spectra used per texture {ranks} of {tuple(t.rank for t in textured.textures)}; stated projection "
          f"error ΔE2000 ≤ {error:.3g}; measured against reference: mean {measured.mean():.2g}, max {measured.max():.3g}")
    rng = np.random.default_rng(1)
    y, x = np.mgrid[0:1024, 0:1024] / 1023.0
    images = {"random noise": rng.integers(0, 256, (1024, 1024, 3), dtype=np.uint8),
              "smooth gradient": np.round(255 * np.stack([x, y, 1 - x * y], axis=-1)).astype(np.uint8)}
    with tempfile.TemporaryDirectory() as scratch:
        for name, pixels in images.items():
            path = Path(scratch) / "image.png"
            path.write_bytes(imagecodecs.png_encode(pixels))
            cold, warm, texture = timed(lambda: image_texture(path))
            scene = sp.Scene.from_dict({
                "lights": [{"type": "directional", "direction": [0, 0, 1], "spectrum": "illuminant:D65"},
                           {"type": "directional", "direction": [0, 1, 1], "spectrum": "illuminant:FL11"}],
                "materials": [{"name": "m", "diffuse": {"texture": str(path)}}],
                "objects": [{"type": "plane", "point": [0, 0, 0], "normal": [0, 0, 1], "material": "m"}]})
            scene = replace(scene, materials=(replace(scene.materials[0], texture=texture),))
            rank_cold = timed(lambda: texture_ranks(scene), repeats=1)[0]  # later calls are cached lookups
            maps_cold, maps_warm, _ = timed(lambda: texture_maps(scene.textures, texture_ranks(scene)[0]))
            print(f"1024² {name}: image_texture cold {cold:.3f} s, warm {warm:.3f} s; "
                  f"rank choice {rank_cold:.3f} s (rank {texture_ranks(scene)[0][0]} of {texture.rank}); "
                  f"maps {maps_warm:.3f} s; set-up total (cold) {cold + rank_cold + maps_cold:.3f} s")


if __name__ == "__main__":
    main()
