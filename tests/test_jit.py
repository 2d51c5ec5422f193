"""The numba cache cannot serve a stale kernel: an edit to any kernel source recompiles every kernel."""

import json
import shutil
import subprocess
import sys
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "spectral_phong"

# A kernel that inlines a helper from another kernel module: the case numba's own cache check misses.
PROBE = '''
from .._jit import jit
from .texture import bilinear


@jit
def probe(tx, ty):
    return bilinear(0.0, 1.0, 2.0, 3.0, tx, ty)
'''

RUN = '''
import json, sys
sys.path.insert(0, sys.argv[1])
from spectral_phong._kernels.cache_probe import probe
value = probe(0.25, 0.5)
print(json.dumps({"value": value, "hits": sum(probe.stats.cache_hits.values()), "package": __import__("spectral_phong").__file__}))
'''


def probe_in(copy: Path) -> dict:
    completed = subprocess.run([sys.executable, "-c", RUN, str(copy)], capture_output=True, text=True, check=True,
                               env={"PATH": "/usr/bin:/bin", "HOME": str(copy)})
    return json.loads(completed.stdout.splitlines()[-1])


def test_jit_cache_recompiles_when_an_inlined_helper_module_changes(tmp_path):
    copy = tmp_path / "tree"
    shutil.copytree(PACKAGE, copy / "spectral_phong", ignore=shutil.ignore_patterns("__pycache__"))
    (copy / "spectral_phong" / "_kernels" / "cache_probe.py").write_text(PROBE)
    first, second = probe_in(copy), probe_in(copy)
    assert first["package"].startswith(str(copy))
    assert (first["hits"], second["hits"]) == (0, 1)  # compiled once, then loaded from the cache
    assert second["value"] == first["value"]

    texture = copy / "spectral_phong" / "_kernels" / "texture.py"
    source = texture.read_text()
    edited = source.replace('def bilinear(x00, x01, x10, x11, tx, ty):\n', 'def bilinear(x00, x01, x10, x11, tx, ty):\n    tx = 1.0 - tx\n')
    assert edited != source
    texture.write_text(edited)
    after = probe_in(copy)
    assert after["hits"] == 0
    assert after["value"] != first["value"]
