"""The code passes the project's lint rules (pyproject.toml [tool.ruff])."""

import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_ruff_finds_nothing():
    ruff = shutil.which("ruff") or str(Path(sys.executable).with_name("ruff"))
    completed = subprocess.run(
        [ruff, "check", "--output-format", "concise", "spectral_phong", "validation", "spectra", "tests", "benchmarks", "dev.py"],
        cwd=ROOT,
        capture_output=True,
        text=True,
    )
    assert completed.returncode == 0, completed.stdout + completed.stderr


def test_lint_enforces_line_length_import_order_and_complexity():
    import tomllib

    lint = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["ruff"]
    assert {"E501", "I", "C901"} <= set(lint["lint"]["select"]) and lint["line-length"] == 140
    assert lint["lint"]["mccabe"]["max-complexity"] <= 25


# A function longer than this is split into named stages a reader can follow.
LONGEST_FUNCTION_LINES = 120


def test_no_function_in_the_package_is_longer_than_a_screenful_or_two():
    import ast

    long = []
    for path in sorted((ROOT / "spectral_phong").rglob("*.py")) + sorted((ROOT / "validation").glob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) and node.end_lineno - node.lineno + 1 > LONGEST_FUNCTION_LINES:
                long.append(f"{path.relative_to(ROOT)}:{node.lineno} {node.name}")
    assert long == []
