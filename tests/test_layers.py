"""Imports only point backwards along the pipeline, kernels stay kernels, and methods have one home."""

import ast
from pathlib import Path

import pytest

from spectral_phong.methods import METHODS

PACKAGE = Path(__file__).resolve().parents[1] / "spectral_phong"
VALIDATION = Path(__file__).resolve().parents[1] / "validation"
LAYERS = ["_types", "_jit", "_kernels", "_provenance", "schema", "scenes", "grid", "spectra", "colorimetry", "texture",
          "fresnel", "illumination", "geometry", "mesh", "methods", "transport", "scene", "pipeline", "output", "cube", "distributed",
          "sweep", "validation", "bench", "report", "scene_report", "view", "cli", "__init__"]
KERNEL_IMPORTS = {"numpy", "math", "cmath", "numba", "typing"}  # typing: the NamedTuples of a kernel's own state


def runtime_imports(path: Path) -> list[ast.ImportFrom]:
    """Relative imports, less those under ``if TYPE_CHECKING:`` (annotations only, never executed)."""
    tree = ast.parse(path.read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and isinstance(node.test, ast.Name) and node.test.id == "TYPE_CHECKING":
            node.body = []
    return [node for node in ast.walk(tree) if isinstance(node, ast.ImportFrom) and node.level > 0]


def module_layer(path: Path) -> str:
    return "validation" if path.parent == VALIDATION else path.stem


@pytest.mark.parametrize("path", sorted(PACKAGE.glob("*.py")) + sorted(VALIDATION.glob("*.py")), ids=lambda p: p.name)
def test_module_imports_only_earlier_layers(path):
    layer = LAYERS.index(module_layer(path))
    for node in runtime_imports(path):
        depth = node.level - (1 if path.parent == VALIDATION else 0)
        if depth == 0:
            continue  # a sibling inside the validation package
        target = (node.module or "").split(".")[0]
        assert LAYERS.index(target) < layer, f"{path.name} imports {'.' * node.level}{node.module}, a later layer"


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


def method_name_collections(path: Path) -> list[int]:
    """Lines of literal lists, tuples, sets and dict keys that name two or more methods."""
    lines = []
    for node in ast.walk(ast.parse(path.read_text())):
        elements = node.keys if isinstance(node, ast.Dict) else getattr(node, "elts", None)
        if isinstance(node, (ast.List, ast.Tuple, ast.Set, ast.Dict)) and elements:
            names = {e.value for e in elements if isinstance(e, ast.Constant) and e.value in METHODS}
            if len(names) >= 2:
                lines.append(node.lineno)
    return lines


@pytest.mark.parametrize("path", sorted(PACKAGE.rglob("*.py")) + sorted(VALIDATION.glob("*.py")), ids=lambda p: p.name)
def test_every_method_name_comes_from_the_registry(path):
    assert method_name_collections(path) == [], f"{path.name} lists methods by name; use spectral_phong.methods.METHODS"


def test_a_second_method_list_is_detected(tmp_path):
    planted = tmp_path / "planted.py"
    planted.write_text('SPECTRAL = ("reference", "grid")\nif method in {"hero": 1, "rgb": 2}:\n    pass\n')
    assert method_name_collections(planted) == [1, 2]


def kernel_unpackings():
    """(kernel file, argument, names) of every ``a, b, … = argument`` (or ``= borrowed(argument)``) unpacking
    of a kernel input."""
    from spectral_phong._kernels.transport import FineLeaves
    from spectral_phong.geometry import GeometryBuffer, MeshArrays, TraceScene
    from spectral_phong.illumination import ShadingConstants
    from spectral_phong.methods import FactorizedTerms, SpectralSampling, TextureMaps
    from spectral_phong.transport import PathConstants, PathNodes

    inputs = {"scene": TraceScene, "mesh": MeshArrays, "out": GeometryBuffer, "geometry": GeometryBuffer,
              "constants": ShadingConstants, "sampling": SpectralSampling, "terms": FactorizedTerms, "maps": TextureMaps,
              "paths": PathConstants, "nodes": PathNodes, "leaves": FineLeaves}
    found = []
    for path in sorted((PACKAGE / "_kernels").glob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            if not (isinstance(node, ast.Assign) and isinstance(node.targets[0], ast.Tuple)):
                continue
            value = node.value
            if isinstance(value, ast.Call) and isinstance(value.func, ast.Name) and value.func.id == "borrowed":
                value = value.args[0]
            if isinstance(value, ast.Name) and value.id in inputs:
                names = tuple(target.id for target in node.targets[0].elts)
                found.append((path.name, value.id, names, inputs[value.id]._fields))
    return found


def test_kernels_unpack_their_inputs_under_the_field_names():
    # Kernels receive the named tuples as plain ones: the names at the unpacking are the contract.
    unpackings = kernel_unpackings()
    assert {argument for _, argument, _, _ in unpackings} == {"scene", "mesh", "out", "geometry", "constants", "sampling",
                                                               "terms", "maps", "paths", "nodes", "leaves"}
    for path, argument, names, fields in unpackings:
        assert names == fields, (path, argument)
