"""Imports only point backwards along the pipeline, kernels stay kernels, and methods have one home."""

import ast
from pathlib import Path

import pytest

from spectral_phong.methods import METHODS

PACKAGE = Path(__file__).resolve().parents[1] / "spectral_phong"
VALIDATION = Path(__file__).resolve().parents[1] / "validation"
# Data order: the scene parser sits below the methods, which read a parsed scene (method_names is the leaf that lets it
# check a method's name).
LAYERS = ["_types", "_jit", "_kernels", "_provenance", "_tables", "schema", "scenes", "grid", "spectra", "colorimetry", "texture",
          "fresnel", "illumination", "geometry", "mesh_files", "mesh", "method_names", "scene", "methods", "pipeline", "output",
          "cube", "distributed", "sweep", "validation", "bench", "report", "scene_report", "view", "explore",
          "explore_page", "cli", "__init__"]
METHOD_LAYERS = ["sampling", "quadrature", "factorized", "emitters", "shading", "transport", "path", "strategies", "registry",
                 "auto", "__init__"]
KERNEL_IMPORTS = {"numpy", "math", "cmath", "numba", "typing"}  # typing: the NamedTuples of a kernel's own state
MODULES = sorted(PACKAGE.glob("*.py")) + sorted((PACKAGE / "methods").glob("*.py")) + sorted(VALIDATION.glob("*.py"))


def relative_imports(path: Path) -> list[ast.ImportFrom]:
    """Every relative import, those under ``if TYPE_CHECKING:`` (annotations) included: they too point backwards."""
    return [node for node in ast.walk(ast.parse(path.read_text())) if isinstance(node, ast.ImportFrom) and node.level > 0]


def module_layer(path: Path) -> str:
    return "validation" if path.parent == VALIDATION else "methods" if path.parent.name == "methods" else path.stem


def imported_layers(path: Path) -> list[tuple[str, str]]:
    """(layer, sibling) of each relative import of ``path``: the top-level module it reaches (sibling "": none), or
    its own package's module (layer "")."""
    nested = path.parent in (VALIDATION, PACKAGE / "methods")
    found = []
    for node in relative_imports(path):
        depth = node.level - (1 if nested else 0)
        name = (node.module or "").split(".")[0]
        found.append(("", name) if depth == 0 else (name, ""))
    return found


@pytest.mark.parametrize("path", MODULES, ids=lambda p: f"{p.parent.name}/{p.name}")
def test_module_imports_only_earlier_layers(path):
    layer = LAYERS.index(module_layer(path))
    for target, sibling in imported_layers(path):
        if target:
            assert LAYERS.index(target) < layer, f"{path.name} imports {target}, a later layer"
        elif path.parent.name == "methods":
            assert METHOD_LAYERS.index(sibling) < METHOD_LAYERS.index(path.stem), f"methods/{path.name} imports .{sibling}"


def test_the_methods_package_lists_every_module_in_its_order():
    assert {path.stem for path in (PACKAGE / "methods").glob("*.py")} == set(METHOD_LAYERS)


def test_the_scene_parser_accepts_exactly_the_registrys_methods():
    from spectral_phong.method_names import METHOD_NAMES

    assert METHOD_NAMES == ("auto", *METHODS)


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


def _named_methods(element: ast.expr) -> set[str]:
    """The methods an element of a collection names: itself, the head of a (method, settings) pair, or a list
    of them written as one string ("rgb,grid:10")."""
    if isinstance(element, ast.Tuple) and element.elts:
        element = element.elts[0]
    if isinstance(element, ast.Constant) and isinstance(element.value, str) and " " not in element.value:  # not prose
        return {token.partition(":")[0] for token in element.value.split(",")} & set(METHODS)
    return set()


def method_name_collections(path: Path) -> list[int]:
    """Lines of literal lists, tuples, sets, dict keys and comma-separated strings that name two or more methods."""
    lines = []
    for node in ast.walk(ast.parse(path.read_text())):
        elements = node.keys if isinstance(node, ast.Dict) else getattr(node, "elts", None)
        if isinstance(node, (ast.List, ast.Tuple, ast.Set, ast.Dict)) and elements:
            names = set().union(*(_named_methods(e) for e in elements if e is not None))
        elif isinstance(node, ast.Constant) and isinstance(node.value, str) and "," in node.value:
            names = _named_methods(node)
        else:
            continue
        if len(names) >= 2:
            lines.append(node.lineno)
    return sorted(lines)


@pytest.mark.parametrize("path", [p for p in sorted(PACKAGE.rglob("*.py")) if p.name != "method_names.py"]
                         + sorted(VALIDATION.glob("*.py")), ids=lambda p: p.name)
def test_every_method_name_comes_from_the_registry(path):
    assert method_name_collections(path) == [], f"{path.name} lists methods by name; use spectral_phong.methods.METHODS"


def test_a_second_method_list_is_detected(tmp_path):
    planted = tmp_path / "planted.py"
    planted.write_text('SPECTRAL = ("reference", "grid")\nif method in {"hero": 1, "rgb": 2}:\n    pass\n'
                       'CHARTED = [("rgb", {}), ("grid", {"step_nm": 5.0})]\nDEFAULT = "rgb,grid:10"\n')
    assert method_name_collections(planted) == [1, 2, 4, 5]


def kernel_unpackings():
    """(kernel file, argument, names) of every ``a, b, … = argument`` (or ``= borrowed(argument)``) unpacking
    of a kernel input."""
    from spectral_phong._kernels.path import Channels
    from spectral_phong._kernels.transport import FineLeaves
    from spectral_phong.geometry import GeometryBuffer, MeshArrays, TraceScene
    from spectral_phong.illumination import ShadingConstants
    from spectral_phong.methods import FactorizedTerms, PathConstants, PathNodes, SpectralSampling
    from spectral_phong.methods.emitters import Emitters
    from spectral_phong.methods.path import PathTracing
    from spectral_phong.texture import TextureMaps

    inputs = {"scene": TraceScene, "mesh": MeshArrays, "out": GeometryBuffer, "geometry": GeometryBuffer,
              "constants": ShadingConstants, "sampling": SpectralSampling, "terms": FactorizedTerms, "maps": TextureMaps,
              "paths": PathConstants, "nodes": PathNodes, "leaves": FineLeaves, "emitters": Emitters, "tracing": PathTracing,
              "channels": Channels}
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
                                                               "terms", "maps", "paths", "nodes", "leaves", "emitters",
                                                               "tracing", "channels"}
    for path, argument, names, fields in unpackings:
        assert names == fields, (path, argument)
