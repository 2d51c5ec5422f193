"""The repository stands alone: docs/scene.md matches the schema, nothing points outside it,
and the wheel installs the package (validation and data inside it) and nothing else."""

import os
import re
import shutil
import subprocess
import sys
import venv
import zipfile
from pathlib import Path

import pytest
from spectral_phong.validation import CHECKS

from spectral_phong.scene import SECTIONS
from spectral_phong.schema import REQUIRED

ROOT = Path(__file__).resolve().parents[1]
HEADINGS = {"[render]": "render", "[camera]": "camera", "[ambient]": "ambient", "[background]": "background", "[[lights]]": "lights",
            "lights[].attenuation": "lights.attenuation", "[[materials]]": "materials",
            "materials[].diffuse (a texture)": "materials.diffuse", "materials[].specular (a table)": "materials.specular",
            "[[objects]]": "objects"}


def documented_keys(text):
    """{section: [(key, default as written)]} from the key tables of docs/scene.md."""
    tables, section = {}, None
    for line in text.splitlines():
        if line.startswith("### "):
            section = HEADINGS.get(line[4:].strip())  # None: a heading of prose, such as "Texture coordinates"
            if section:
                tables[section] = []
        elif section and (row := re.match(r"\| `([^`]+)` \| [^|]+ \| ([^|]+) \|", line)):
            tables[section].append((row[1], row[2].strip()))
    return tables


def written(default):
    """A default as the docs write it."""
    if default is REQUIRED:
        return "required"
    if default is None:
        return "—"
    if isinstance(default, bool):
        return "true" if default else "false"
    if isinstance(default, str):
        return f'"{default}"'
    if isinstance(default, tuple):
        return "[" + ", ".join(f'"{x}"' if isinstance(x, str) else f"{x:g}" for x in default) + "]"
    return f"{default:g}" if isinstance(default, float) else str(default)


def test_docs_list_every_schema_key_with_its_default_and_no_other():
    documented = documented_keys((ROOT / "docs" / "scene.md").read_text())
    declared = {section: [(r.key, written(r.default)) for r in rules] for section, rules in SECTIONS.items()}
    assert documented == declared


def test_docs_check_would_see_a_wrong_default():
    text = (ROOT / "docs" / "scene.md").read_text().replace("| `width` | integer | 512 |", "| `width` | integer | 640 |")
    assert documented_keys(text)["render"][0] == ("width", "640")


def tracked_text_files():
    listed = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True)
    if listed.returncode:
        pytest.skip("not a git checkout")
    for name in listed.stdout.splitlines():
        path = ROOT / name
        if path.suffix not in (".png", ".exr", ".ply", ".npz") and path.is_file():
            yield name, path.read_text(errors="replace")


OUTSIDE = re.compile(r"\.\./shared|\b(DESIGN|STYLE)\.md\b|\b[Ii]ssue #?\d+|#\d+'s\b")


def test_no_tracked_file_points_outside_the_repository():
    offenders = [name for name, text in tracked_text_files() if OUTSIDE.search(text)]
    assert offenders == []


def test_the_outside_pattern_catches_what_it_should():
    # Written in pieces, so that this file itself names nothing outside the repository.
    planted = ("see ." + "./shared/x", "Issue " + "#" + "4's target", "issue " + "12", "STYLE" + ".md §2", "DESIGN" + ".md")
    assert all(OUTSIDE.search(text) for text in planted)
    assert not OUTSIDE.search("docs/scene.md, table 3")


@pytest.fixture(scope="module")
def wheel(tmp_path_factory):
    """A wheel built from the tracked files, as a clean clone has them."""
    source = tmp_path_factory.mktemp("clone")
    for name, _ in tracked_text_files():
        (source / name).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(ROOT / name, source / name)
    for name in subprocess.run(["git", "ls-files", "*.ply", "*.npz"], cwd=ROOT, capture_output=True, text=True).stdout.split():
        (source / name).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(ROOT / name, source / name)
    out = tmp_path_factory.mktemp("wheel")
    built = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-w", str(out),
                            str(source)], capture_output=True, text=True)
    assert built.returncode == 0, built.stdout + built.stderr
    assert "warning" not in (built.stdout + built.stderr).lower(), built.stdout + built.stderr
    return next(out.glob("*.whl"))


def test_wheel_holds_validation_and_data_inside_the_package(wheel):
    names = zipfile.ZipFile(wheel).namelist()
    tops = {name.split("/")[0] for name in names if not name.split("/")[0].endswith(".dist-info")}
    assert tops == {"spectral_phong"}
    for expected in ("spectral_phong/validation/__init__.py", "spectral_phong/validation/lambertian_energy.py",
                     "spectral_phong/data/metal_Au.csv", "spectral_phong/data/colour_tables.npz",
                     "spectral_phong/data/colour_tables.json", "spectral_phong/scenes/default.toml",
                     "spectral_phong/scenes/models/torus.ply"):
        assert expected in names


def test_fresh_environment_imports_spectral_phong_validation_and_not_validation(wheel, tmp_path):
    # A fresh venv that sees the dependencies (the test environment's site-packages, added by a
    # .pth file, whose own .pth files, the editable install among them, are not processed).
    env = tmp_path / "env"
    venv.create(env, with_pip=False)
    python = env / "bin" / "python"
    site = Path(subprocess.run([python, "-c", "import sysconfig; print(sysconfig.get_path('purelib'))"],
                               capture_output=True, text=True, check=True).stdout.strip())
    dependencies = next(p for p in map(Path, sys.path) if p.name == "site-packages" and (p / "numpy").is_dir())
    (site / "dependencies.pth").write_text(str(dependencies) + "\n")
    subprocess.run([sys.executable, "-m", "pip", "install", "--no-deps", "--no-index", "--target", str(site), str(wheel)],
                   check=True, capture_output=True)
    code = ("import importlib.util, spectral_phong.validation as v, spectral_phong.spectra as s; "
            "assert importlib.util.find_spec('validation') is None; "
            "assert v.__file__.startswith(%r); s.spectrum('illuminant:D65'); "
            "print(len(v.CHECKS), len(s.data_files()), s.data_files()[0].name)" % str(site))
    environment = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    ran = subprocess.run([python, "-c", code], cwd=tmp_path, capture_output=True, text=True, env=environment)
    assert ran.returncode == 0, ran.stderr
    checks, files, first = ran.stdout.split()
    assert int(checks) == len(CHECKS) and int(files) >= 5 and first.endswith(".csv")
