"""Imports only point backwards along the pipeline (STYLE.md §1), and kernels stay kernels."""

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "spectral_phong"
LAYERS = ["_types", "_jit", "_kernels", "grid", "spectra", "colorimetry", "fresnel", "illumination", "geometry", "mesh",
          "scene", "methods", "shading", "output", "bench", "report", "view", "cli", "__init__"]
KERNEL_IMPORTS = {"numpy", "math", "cmath", "numba"}


def relative_imports(path: Path) -> list[tuple[int, str]]:
    tree = ast.parse(path.read_text())
    return [(node.level, node.module or "") for node in ast.walk(tree) if isinstance(node, ast.ImportFrom) and node.level > 0]


@pytest.mark.parametrize("path", sorted(PACKAGE.glob("*.py")), ids=lambda p: p.name)
def test_module_imports_only_earlier_layers(path):
    layer = LAYERS.index(path.stem)
    for _, module in relative_imports(path):
        target = module.split(".")[0]
        assert LAYERS.index(target) < layer, f"{path.name} imports .{module}, a later layer"


@pytest.mark.parametrize("path", sorted((PACKAGE / "_kernels").glob("*.py")), ids=lambda p: p.name)
def test_kernels_import_only_numpy_math_numba_and_jit(path):
    tree = ast.parse(path.read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            assert {alias.name.split(".")[0] for alias in node.names} <= KERNEL_IMPORTS, path.name
        elif isinstance(node, ast.ImportFrom):
            if node.level == 0:
                assert node.module.split(".")[0] in KERNEL_IMPORTS, (path.name, node.module)
            elif node.level == 2:
                assert node.module == "_jit", (path.name, node.module)
