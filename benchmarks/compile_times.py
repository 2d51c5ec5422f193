"""Numba compile time per kernel of a cold CLI render, at one or more git revisions, interleaved.

    python benchmarks/compile_times.py REV [REV ...] [--repeats K] [--scene NAME] [ARGS ...]

Each run is a fresh process with an empty numba cache that renders a built-in scene (default:
the default scene) with the revision's own CLI (as ``compare_revisions.py --cold`` does), with
any further render ARGS (e.g. ``--method reference --size 1333x749``), and reads every kernel's
``compiler_lock`` timer from numba's compile metadata: a kernel's includes the helpers it
compiled out of line. The render runs on one thread (NUMBA_NUM_THREADS=1), where numba records
those timers (it does not for a compile on a worker thread); ``compare_revisions.py --cold``
times the whole job on every core. Prints, per revision, the median seconds of each kernel that
compiled, and of the whole run.
"""

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from collections import defaultdict
from pathlib import Path

from compare_revisions import ROOT_OF, export

_RUN = """
import importlib, importlib.util, json, sys
from numba.core.registry import CPUDispatcher
name, package, outdir = sys.argv[1:4]
spec = importlib.util.spec_from_file_location(name, package + "/__init__.py", submodule_search_locations=[package])
sys.modules[name] = importlib.util.module_from_spec(spec)
spec.loader.exec_module(sys.modules[name])
importlib.import_module(name + ".cli").main(["render", "-o", outdir, "--quiet", *sys.argv[4:]])
seconds = {}
for module_name, module in list(sys.modules.items()):
    if module_name.startswith(name + "._kernels"):
        for attribute, kernel in vars(module).items():
            if isinstance(kernel, CPUDispatcher) and kernel.__module__ == module_name:
                for compiled in kernel.overloads.values():
                    key = module_name.rsplit(".", 1)[1] + "." + attribute
                    # No compiler_lock timer: the kernel was loaded from a cache.
                    seconds[key] = seconds.get(key, 0.0) + compiled.metadata["timers"].get("compiler_lock", 0.0)
print(json.dumps(seconds))
"""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("revisions", nargs="+")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--scene", default="default", help="the built-in scene to render (default: default)")
    args, render_args = parser.parse_known_args()
    render_args = ["--scene", args.scene, *render_args] if args.scene != "default" else render_args
    samples: dict[str, dict[str, list[float]]] = {revision: defaultdict(list) for revision in args.revisions}
    with tempfile.TemporaryDirectory() as folder:
        (Path(folder) / "spectra").symlink_to(Path(__file__).resolve().parents[1] / "spectra")
        names = {revision: f"revision_{index}" for index, revision in enumerate(args.revisions)}
        for revision, name in names.items():
            export(revision, name, Path(folder))
        for _ in range(args.repeats):
            for revision, name in names.items():
                with tempfile.TemporaryDirectory() as cache, tempfile.TemporaryDirectory() as outdir:
                    started = time.perf_counter()
                    ran = subprocess.run([sys.executable, "-c", _RUN, name, str(ROOT_OF[name]), outdir, *render_args], check=True,
                                         capture_output=True, text=True, env=dict(os.environ, NUMBA_CACHE_DIR=cache,
                                                                                  NUMBA_NUM_THREADS="1"))
                    samples[revision]["whole run"].append(time.perf_counter() - started)
                    for kernel, seconds in json.loads(ran.stdout.strip().splitlines()[-1]).items():
                        samples[revision][kernel].append(seconds)
    for revision, kernels in samples.items():
        print(f"{revision} (median of {args.repeats}):")
        for kernel, values in sorted(kernels.items(), key=lambda item: -statistics.median(item[1])):
            print(f"  {kernel:32} {statistics.median(values):6.2f} s  (range {min(values):.2f}–{max(values):.2f})")


if __name__ == "__main__":
    main()
