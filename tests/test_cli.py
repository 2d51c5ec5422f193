"""The command line end to end, in a temporary folder, as a user runs it."""

import json
import os
import re
import subprocess
import sys
import time

import OpenEXR
import pytest

SMALL_SCENE = """
[render]
width = 32
height = 24
spectral_step = 10

[ambient]
intensity = 0.1

[[lights]]
type = "point"
position = [3, 3, 6]

[[materials]]
name = "plastic"
diffuse = "colorchecker:red"

[[objects]]
type = "sphere"
center = [0, 0, 0]
radius = 1.2
material = "plastic"
"""


def run_cli(*args, cwd):
    env = {key: value for key, value in os.environ.items() if key != "CI"}
    return subprocess.run([sys.executable, "-m", "spectral_phong.cli", *args], cwd=cwd, capture_output=True, text=True, env=env)


def test_cli_renders_a_scene_file_into_three_images(tmp_path):
    (tmp_path / "ball.toml").write_text(SMALL_SCENE)
    completed = run_cli("render", "ball.toml", "-o", "images", cwd=tmp_path)
    assert completed.returncode == 0, completed.stderr
    names = sorted(p.name for p in (tmp_path / "images").iterdir())
    assert names == ["ball.exr", "ball.png", "ball_spectral.exr"]
    summary = completed.stdout.strip().splitlines()[-1]
    assert summary.startswith("ball: factorized (auto: factorized, exact") and "32×24" in summary
    with OpenEXR.File(str(tmp_path / "images" / "ball_spectral.exr"), separate_channels=True) as exr:
        assert len([c for c in exr.channels() if c.startswith("S0.")]) == 41


def test_cli_renders_the_builtin_default_scene(tmp_path):
    completed = run_cli("render", "-o", str(tmp_path), cwd=tmp_path)
    assert completed.returncode == 0, completed.stderr
    assert (tmp_path / "default.png").stat().st_size > 1000
    assert "512×512" in completed.stdout


def test_cli_lists_builtin_scenes(tmp_path):
    completed = run_cli("scenes", cwd=tmp_path)
    names = [line.split("\t")[0] for line in completed.stdout.splitlines()]
    assert completed.returncode == 0 and names == sorted(names) and {"cornell", "default"} <= set(names)


BAD_SCENES = {
    "unknown_name.toml": (SMALL_SCENE.replace("colorchecker:red", "colorchecker:redd"), "materials[0].diffuse"),
    "bad_k.toml": (SMALL_SCENE.replace('name = "plastic"', 'name = "plastic"\nk_d = 2'), "materials[0].k_d"),
    "negative_radius.toml": (SMALL_SCENE.replace("radius = 1.2", "radius = -1"), "objects[0].radius"),
    "nan.toml": (SMALL_SCENE.replace("intensity = 0.1", "intensity = nan"), "ambient.intensity"),
    "zero_up.toml": (SMALL_SCENE + "\n[camera]\nup = [0, 0, 0]\n", "camera.up"),
    "malformed.toml": (SMALL_SCENE.replace("[render]", "[render"), "malformed TOML"),
    "missing_texture.toml": (SMALL_SCENE.replace('"colorchecker:red"', '{ texture = "nowhere.png" }'), "materials[0].diffuse.texture"),
    "texture_not_an_image.toml": (SMALL_SCENE.replace('"colorchecker:red"', '{ texture = "texture_not_an_image.toml" }'),
                                  "expected a .png, .jpg, .tif or .exr file"),
}


@pytest.mark.parametrize("name", BAD_SCENES)
def test_cli_bad_scene_gives_one_line_exit_2_and_no_file(tmp_path, name):
    text, key = BAD_SCENES[name]
    (tmp_path / name).write_text(text)
    completed = run_cli("render", name, "-o", "images", cwd=tmp_path)
    assert completed.returncode == 2
    lines = completed.stderr.strip().splitlines()
    assert len(lines) == 1 and key in lines[0] and name in lines[0], completed.stderr
    assert "Traceback" not in completed.stderr
    assert not (tmp_path / "images").exists()


def test_cli_missing_scene_file(tmp_path):
    completed = run_cli("render", "nope.toml", cwd=tmp_path)
    assert completed.returncode == 2 and "file not found" in completed.stderr


@pytest.mark.parametrize("arguments, expected", [
    (["render", "--methd", "reference"], "unrecognized arguments: --methd"),
    (["view", "--scene", "glass"], "unrecognized arguments: --scene"),
    (["view"], "the following arguments are required: scene"),
    (["lobe", "--n", "many"], "argument --n: invalid float value: 'many'"),
])
def test_a_bad_command_line_is_one_line_and_exit_2(tmp_path, arguments, expected):
    completed = run_cli(*arguments, cwd=tmp_path)
    assert completed.returncode == 2 and completed.stderr.count("\n") == 1, completed.stderr
    assert expected in completed.stderr and "--help)" in completed.stderr


def test_cli_bench_quick_writes_table_and_chart(tmp_path):
    completed = run_cli("bench", "--quick", "-o", "reports", cwd=tmp_path)
    assert completed.returncode == 0, completed.stderr
    table = (tmp_path / "reports" / "benchmark.md").read_text()
    for method in ("reference", "factorized", "rgb", "grid step=40", "quadrature samples=16", "hero samples=32"):
        assert f"| {method} |" in table
    for scene in ("default", "ColorChecker/FL11", "ColorChecker/LED-B1", "materials"):
        assert f"| {scene} |" in table
    assert "colour.msds_to_XYZ" in table and "numpy" in table
    assert (tmp_path / "reports" / "benchmark_pareto.png").stat().st_size > 10_000


def test_cli_renders_the_builtin_glass_scene_and_states_its_truncation(tmp_path):
    completed = run_cli("render", "--scene", "glass", "--size", "64x36", "--method", "grid", "-o", "images", cwd=tmp_path)
    assert completed.returncode == 0, completed.stderr
    assert (tmp_path / "images" / "glass.png").stat().st_size > 1000
    assert "recursion to weight 3e-05 (depth ≤ 256), truncation ≤" in completed.stdout


def test_cli_renders_the_builtin_mesh_scene(tmp_path):
    completed = run_cli("render", "--scene", "meshes", "-o", "images", cwd=tmp_path)
    assert completed.returncode == 0, completed.stderr
    assert (tmp_path / "images" / "meshes.png").stat().st_size > 1000
    listing = run_cli("scenes", cwd=tmp_path).stdout
    assert {line.split()[0] for line in listing.splitlines()} == {"cornell", "cornell_local", "default", "glass",
                                                                        "lambert_ambient", "materials", "meshes", "textured"}


def test_cli_summary_accounts_for_the_whole_wall_time(tmp_path):
    # 256² with 81 bands: files take a measurable time, so that one misattributed part shows.
    (tmp_path / "ball.toml").write_text(SMALL_SCENE.replace("width = 32\nheight = 24\nspectral_step = 10",
                                                            "width = 256\nheight = 256\nspectral_step = 5"))
    started = time.monotonic()
    completed = run_cli("render", "ball.toml", "-o", "images", "--quiet", cwd=tmp_path)
    waited = time.monotonic() - started
    assert completed.returncode == 0, completed.stderr
    summary = completed.stdout.strip().splitlines()[-1]
    total = float(re.search(r"; ([\d.]+) s: start-up", summary)[1])
    parts = [float(re.search(rf"{name} ([\d.]+) s", summary)[1]) for name in ("start-up", "scene file", "render", "files",
                                                                                 "other")]
    stages = [float(x) for x in re.findall(r"(?:setup|geometry|illumination|bvh|auto) ([\d.]+) s", summary)]
    files = [float(x) for x in re.findall(r"ball(?:_spectral)?\.(?:exr|png) ([\d.]+) s", summary)]
    # Each figure is rounded to 0.01 s: a sum of n of them may be off from the rounded figure they add up to by
    # (n + 1) × 0.005 (that figure's own rounding too), and by a float's rounding of the difference.
    rounding = 0.005 + 1e-9
    assert abs(sum(parts) - total) <= (len(parts) + 1) * rounding, summary
    assert sum(stages) <= parts[2] + (len(stages) + 1) * rounding, summary
    assert abs(sum(files) - parts[3]) <= (len(files) + 1) * rounding, summary
    compiles = [float(x) for x in re.findall(r"\(numba compile ([\d.]+) s", summary)]
    assert len(compiles) == 2 and compiles[0] <= parts[2] + 0.005 and compiles[1] <= parts[3] + 0.005, summary
    # The total runs from the process's own start (/proc: in clock ticks, 10 ms) to the last file
    # written: inside the wait give or take a tick and the rounding, short of it by no more than
    # the interpreter's start and exit.
    tick = 1.0 / os.sysconf("SC_CLK_TCK")
    assert waited - 1.0 <= total <= waited + tick + 0.005, (total, waited)
    # What no part names (printing) is a sliver of the files' time.
    assert parts[3] >= 0.02 and parts[4] <= 0.1, summary


_HEAVY = ("matplotlib", "pyvista", "colour", "numba", "scipy", "spectral_phong._kernels")
_MODULES_AFTER = """
import contextlib, io, json, sys
from spectral_phong.cli import main
with contextlib.redirect_stdout(io.StringIO()):
    try:
        main(sys.argv[1:])
    except SystemExit:
        pass
print(json.dumps(sorted(sys.modules)))
"""


@pytest.mark.parametrize("args", [["--help"], ["scenes"], ["render", "--scene", "nope"], ["render", "nope.toml"]])
def test_help_listing_and_argument_errors_load_no_heavy_module(tmp_path, args):
    # What a command imported shows in sys.modules of its own process.
    completed = subprocess.run([sys.executable, "-c", _MODULES_AFTER, *args], cwd=tmp_path, capture_output=True, text=True)
    assert completed.returncode == 0, completed.stderr
    loaded = json.loads(completed.stdout.splitlines()[-1])
    assert [name for name in loaded if name.split(".")[0] in _HEAVY or name.startswith(_HEAVY)] == []
    assert "spectral_phong.cli" in loaded


@pytest.mark.parametrize("method", [["--method", "factorized"], []])
def test_a_render_loads_neither_colour_science_nor_plotting_nor_meshes(tmp_path, method):
    # colour-science's tables come from the package data, and auto's ΔE2000 is the package's own.
    args = ["render", "-o", str(tmp_path), "--size", "32x32", *method, "--quiet"]
    completed = subprocess.run([sys.executable, "-c", _MODULES_AFTER, *args], cwd=tmp_path, capture_output=True, text=True)
    assert completed.returncode == 0, completed.stderr
    loaded = json.loads(completed.stdout.splitlines()[-1])
    assert (tmp_path / "default.png").is_file() and "spectral_phong.pipeline" in loaded
    assert [name for name in loaded if name.split(".")[0] in ("colour", "matplotlib", "pyvista", "pandas")] == []


def test_import_spectral_phong_loads_nothing_heavy_until_a_name_is_used(tmp_path):
    code = ("import json, sys; import spectral_phong as sp; before = sorted(sys.modules); sp.REFERENCE_GRID; "
            "print(json.dumps([before, 'colour' in sys.modules, callable(sp.render)]))")
    completed = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True)
    before, colour_after_grid, render_callable = json.loads(completed.stdout)
    assert [name for name in before if name.split(".")[0] in _HEAVY] == []
    assert not colour_after_grid  # the wavelength grid needs numpy alone
    assert render_callable


def test_the_first_compile_is_announced_once_and_names_the_recursive_kernel(capsys):
    """What a user on a terminal reads while the kernels compile (the listener render installs there): one line, at the
    first compile event, saying minutes where the recursion's kernel is the one compiling."""
    from numba.core import event as numba_event

    from spectral_phong._kernels import transport
    from spectral_phong.cli import _compile_notice

    def started(function):
        return numba_event.Event("numba:compile", numba_event.EventStatus.START,
                                 data={"dispatcher": type("Dispatcher", (), {"py_func": function})()})

    kernel = getattr(transport.transport_pixels, "py_func", transport.transport_pixels)
    notice = _compile_notice(numba_event)
    notice.notify(started(kernel))
    notice.notify(started(kernel))
    lines = capsys.readouterr().err.splitlines()
    assert lines == ["compiling the recursive kernel (first run only: this takes minutes; later runs load it from the "
                     "numba cache)"]
    _compile_notice(numba_event).notify(started(test_the_first_compile_is_announced_once_and_names_the_recursive_kernel))
    assert capsys.readouterr().err.startswith("compiling the kernels (first run only;")
