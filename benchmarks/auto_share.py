"""What auto's choice costs against the render it chooses for, on each built-in scene at its own size.

    python benchmarks/auto_share.py [--repeats K] [--scenes NAME,...]

Per scene, warm (one render first compiles and fills the caches), the fastest of K renders
through ``auto``: the method it picks, the whole render's wall time, the time spent choosing
(``RenderResult.seconds["auto"]``: its probe renders and pure-term checks) and that share.
"""

import argparse
import time

import spectral_phong as sp
from spectral_phong.scene import builtin_scene_names, builtin_scene_path, load_scene


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--scenes", default=",".join(builtin_scene_names()))
    args = parser.parse_args()
    print(f"{'scene':<10} {'size':>9} {'method':<11} {'render s':>9} {'auto s':>8} {'share':>6}")
    for name in args.scenes.split(","):
        scene = load_scene(builtin_scene_path(name))
        sp.render(scene)
        runs = []
        for _ in range(args.repeats):
            tick = time.perf_counter()
            result = sp.render(scene)
            runs.append((time.perf_counter() - tick, result))
        wall, result = min(runs, key=lambda run: run[0])
        size = f"{scene.render.width}×{scene.render.height}"
        print(f"{name:<10} {size:>9} {result.method:<11} {wall:9.3f} {result.seconds['auto']:8.3f} "
              f"{100 * result.seconds['auto'] / wall:5.0f}%")


if __name__ == "__main__":
    main()
