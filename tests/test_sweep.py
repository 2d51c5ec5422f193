"""Sweeps in bounds: counted before they are built, a contact sheet of a few hundred, a prompt end on a
signal, and a rerun that renders exactly the variants whose resolved scene changed."""

import csv
import os
import shutil
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from PIL import Image

from spectral_phong import sweep
from spectral_phong.scene import builtin_scene_path, load_scene
from spectral_phong.scenes import builtin_scene_names
from spectral_phong.schema import InputError
from spectral_phong.sweep import (
    MAX_VARIANTS,
    SHEET_THUMBNAILS,
    contact_sheet,
    count_variants,
    parse_axes,
    plan_sweep,
    remove_temporaries,
    scene_digest,
    variants,
)

from .test_cli import SMALL_SCENE, run_cli

SIGNAL_DEADLINE_S = 10  # a sweep ends this soon after SIGTERM (it took minutes with a contact sheet of every variant)


def values(count):
    return ",".join(str(number + 1) for number in range(count))


@pytest.mark.parametrize("sets, extra, count", [
    ([f"materials.0.n={values(MAX_VARIANTS + 1)}"], [], MAX_VARIANTS + 1),
    ([f"materials.0.n={values(400)}", f"lights.0.intensity={values(300)}"], [], 120_000),
    (["materials.0.n=1,2,3"], ["--max-variants", "2"], 3),
], ids=["one axis", "two axes multiplied", "a lowered limit"])
def test_a_sweep_over_the_limit_is_one_line_naming_max_variants_and_writes_nothing(tmp_path, sets, extra, count):
    arguments = [argument for text in sets for argument in ("--set", text)]
    started = time.monotonic()
    completed = subprocess.run([sys.executable, "-m", "spectral_phong.cli", "sweep", "--scene", "default", *arguments, *extra,
                                "--size", "8x8", "-o", "out"], cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert completed.returncode == 2, completed.stderr[-2000:]
    lines = completed.stderr.strip().splitlines()
    assert len(lines) == 1 and f"a sweep of {count} variants" in lines[0] and f"--max-variants {count}" in lines[0], lines
    assert time.monotonic() - started < 30
    assert not (tmp_path / "out").exists()


def test_max_variants_raises_the_limit_and_the_sweep_states_its_count(tmp_path):
    completed = run_cli("sweep", "--scene", "default", "--set", "materials.0.n=1,2,3", "--max-variants", "3", "--size", "8x8",
                        "--method", "grid", "-f", "png", "--quiet", "-o", "out", cwd=tmp_path)
    assert completed.returncode == 0, completed.stderr
    assert completed.stderr.strip().splitlines() == ["sweeping 3 variants of default into out: 3 to render, 0 already complete"]
    assert "3 rendered, 0 already complete" in completed.stdout


def test_the_count_is_checked_before_any_variant_is_built():
    axes = parse_axes([f"materials.0.n={values(1000)}", f"lights.0.intensity={values(1000)}", "camera.fov=20,30,40,50,60"])
    started = time.perf_counter()
    with pytest.raises(InputError, match=r"a sweep of 5000000 variants \(1000 × 1000 × 5 values\) is more than the limit of 1000"):
        count_variants(axes)
    assert count_variants(axes, most=5_000_000) == 5_000_000
    assert time.perf_counter() - started < 0.5  # five million variants would take minutes to build
    with pytest.raises(InputError, match="--max-variants 0: expected at least 1"):
        count_variants(axes, most=0)


def test_the_contact_sheet_shows_at_most_its_limit_and_says_how_many_of_how_many(tmp_path):
    points = variants(parse_axes([f"materials.0.n={values(300)}"]))
    for variant in points:
        (tmp_path / variant.name).mkdir()
        Image.new("RGB", (192, 96), (variant.index % 256, variant.index // 256, 160)).save(tmp_path / variant.name / "thumbnail.png")
    rows = {variant.index: {"status": "ok"} for variant in points}
    with Image.open(contact_sheet(tmp_path / "contact_sheet.png", tmp_path, points, rows)) as sheet:
        assert sheet.text["Title"] == f"{SHEET_THUMBNAILS} of 300 variants shown, spread evenly; sweep.csv lists them all"
        pixels = np.asarray(sheet.convert("RGB")).reshape(-1, 3).astype(np.int64)
    # Each thumbnail's colour is its index: 256 distinct variants are on the sheet, the first and the last among them.
    thumbnails = pixels[(pixels[:, 2] == 160) & (pixels[:, 1] < 2)]
    shown = set(np.unique(thumbnails[:, 0] + 256 * thumbnails[:, 1]).tolist())
    assert len(shown) == SHEET_THUMBNAILS and {0, 299} <= shown
    few = contact_sheet(tmp_path / "few.png", tmp_path, points[:6], rows)
    with Image.open(few) as sheet:
        assert sheet.text["Title"] == "6 variants"


@pytest.mark.parametrize("name", builtin_scene_names())
def test_the_digest_of_a_resolved_scene_is_stable_and_sees_a_change(name):
    path = builtin_scene_path(name)
    assert scene_digest(load_scene(path)) == scene_digest(load_scene(path))
    assert scene_digest(load_scene(path)) != scene_digest(load_scene(path, ["camera.fov=21.5"]))


def red_csv(scale):
    rows = "\n".join(f"{wavelength},{scale * (0.1 + 0.8 * (wavelength > 600)):.3f}" for wavelength in range(380, 781, 10))
    return f"# name: red\n# quantity: reflectance\nwavelength,value\n{rows}\n"


BASE = ["--set", "materials.0.diffuse=csv:a.csv,csv:b.csv", "--set", "ambient.intensity=0.1", "--size", "8x6",
        "--method", "grid", "--spp", "1", "-f", "png", "--quiet", "-o", "out"]


def replaced(flag, value):
    arguments = list(BASE)
    arguments[arguments.index(flag) + 1] = value
    return arguments


def edit_scene(folder):
    path = folder / "ball.toml"
    path.write_text(path.read_text().replace("position = [3, 3, 6]", "position = [3, 2, 6]"))


def edit_csv(folder):
    (folder / "a.csv").write_text(red_csv(0.5))


# (command line of the rerun, change to the files before it, the summary's words, the variants rendered again)
RERUNS = {
    "unchanged": (BASE, None, "0 rendered, 2 already complete", []),
    "--size": (replaced("--size", "8x8"), None, "2 rendered (size changed), 0 already complete", ["000", "001"]),
    "--method": (replaced("--method", "reference"), None, "2 rendered (method changed), 0 already complete", ["000", "001"]),
    "--spp": (replaced("--spp", "4"), None, "2 rendered (spp changed), 0 already complete", ["000", "001"]),
    "--set of a key not swept": ([*BASE[:2], "--set", "ambient.intensity=0.3", *BASE[4:]], None,
                                 "2 rendered (scene changed), 0 already complete", ["000", "001"]),
    "edited scene file": (BASE, edit_scene, "2 rendered (scene changed), 0 already complete", ["000", "001"]),
    "edited CSV spectrum": (BASE, edit_csv, "1 rendered (scene changed), 1 already complete", ["000"]),
    "one more value": (replaced("--set", "materials.0.diffuse=csv:a.csv,csv:b.csv,csv:a.csv"), None,
                       "1 rendered, 2 already complete", ["002"]),
}


@pytest.fixture(scope="module")
def swept(tmp_path_factory):
    """A finished two-variant sweep of a scene whose spectra are CSV files, copied for each rerun."""
    folder = tmp_path_factory.mktemp("swept")
    (folder / "ball.toml").write_text(SMALL_SCENE)
    (folder / "a.csv").write_text(red_csv(1.0))
    (folder / "b.csv").write_text(red_csv(0.8))
    completed = run_cli("sweep", "ball.toml", *BASE, cwd=folder)
    assert completed.returncode == 0, completed.stderr
    return folder


@pytest.mark.parametrize("change", RERUNS)
def test_a_rerun_renders_exactly_the_variants_whose_resolved_scene_changed(swept, tmp_path, change):
    arguments, edit, summary, again = RERUNS[change]
    folder = tmp_path / "copy"
    shutil.copytree(swept, folder)  # with the files' modification times
    before = {path.parent.name[:3]: path.stat().st_mtime_ns for path in (folder / "out").glob("*/variant.json")}
    if edit is not None:
        edit(folder)
    completed = run_cli("sweep", "ball.toml", *arguments, cwd=folder)
    assert completed.returncode == 0, completed.stderr
    assert summary in completed.stdout, completed.stdout
    assert f": {len(again)} to render" in completed.stderr, completed.stderr
    after = {path.parent.name[:3]: path.stat().st_mtime_ns for path in (folder / "out").glob("*/variant.json")}
    assert sorted(index for index, mtime in after.items() if before.get(index) != mtime) == again
    with (folder / "out" / "sweep.csv").open() as table:
        assert {row["status"] for row in csv.DictReader(table)} == {"ok"}


def test_a_rerun_with_other_outputs_leaves_no_file_of_the_earlier_render(swept, tmp_path):
    folder = tmp_path / "copy"
    shutil.copytree(swept, folder)
    completed = run_cli("sweep", "ball.toml", *replaced("-f", "exr"), cwd=folder)
    assert completed.returncode == 0 and "(outputs changed)" in completed.stdout, (completed.stdout, completed.stderr)
    for variant in (folder / "out").glob("0*"):
        assert sorted(path.name for path in variant.iterdir()) == ["ball.exr", "thumbnail.png", "variant.json"]


def test_sigterm_ends_a_large_sweep_within_seconds_keeping_what_finished(tmp_path):
    env = {key: value for key, value in os.environ.items() if key != "CI"}
    sweep = subprocess.Popen([sys.executable, "-m", "spectral_phong.cli", "sweep", "--scene", "default", "--set",
                              f"materials.0.n={values(300)}", "--size", "8x8", "--method", "grid", "-f", "png", "--quiet",
                              "-o", "out"], cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    deadline = time.monotonic() + 240  # a cold numba cache compiles first
    while not list((tmp_path / "out").glob("*/variant.json")):
        assert sweep.poll() is None, sweep.communicate()
        assert time.monotonic() < deadline
        time.sleep(0.01)
    signalled = time.monotonic()
    sweep.send_signal(signal.SIGTERM)
    try:
        _, stderr = sweep.communicate(timeout=SIGNAL_DEADLINE_S)
    finally:
        sweep.kill()
    assert time.monotonic() - signalled < SIGNAL_DEADLINE_S
    assert sweep.returncode == 128 + signal.SIGTERM
    assert stderr.strip().splitlines()[-1].startswith("spectral-phong: interrupted by SIGTERM while sweeping"), stderr
    finished = {path.parent.name for path in (tmp_path / "out").glob("*/variant.json")}
    with (tmp_path / "out" / "sweep.csv").open() as table:
        rows = list(csv.DictReader(table))
    assert len(rows) == 300 and {row["variant"] for row in rows if row["status"] == "ok"} == finished
    assert not [path for path in (tmp_path / "out").rglob(".*")]


def test_a_dead_writers_temporaries_are_removed_and_a_live_ones_kept(tmp_path):
    plan = plan_sweep(builtin_scene_path("default"), parse_axes(["materials.0.n=1,2"]), tmp_path, ["render.width=8"])
    gone = subprocess.Popen([sys.executable, "-c", "pass"])
    gone.wait()
    folder = tmp_path / plan.points[1].name
    folder.mkdir()
    dead, live = folder / f".default.{gone.pid}-{'a' * 32}.exr", folder / f".default.{os.getpid()}-{'b' * 32}.exr"
    for path in (dead, live):
        path.write_bytes(b"part of a file")
    remove_temporaries(plan)
    assert not dead.exists() and live.exists()


def test_a_sweep_of_one_variant_keeps_its_values_and_one_value_is_no_axis(tmp_path):
    path = builtin_scene_path("default")
    alone = plan_sweep(path, parse_axes(["materials.0.n=5"]), tmp_path, ["render.width=8"])
    assert [v.name for v in alone.points] == ["000_n=5"]
    mixed = plan_sweep(path, parse_axes(["materials.0.n=5", "lights.0.intensity=1,2"]), tmp_path, ["render.width=8"])
    assert [v.name for v in mixed.points] == ["000_intensity=1", "001_intensity=2"]
    assert mixed.records[0]["resolved"]["scene"] == plan_sweep(path, parse_axes(["lights.0.intensity=1,2"]), tmp_path,
                                                               ["render.width=8", "materials.0.n=5"]).records[0]["resolved"]["scene"]
    assert not list(tmp_path.iterdir())  # planning writes nothing


def test_checking_a_long_sweep_without_a_progress_bar_says_how_far_it_is(tmp_path, monkeypatch):
    """Piped or logged, a sweep whose checking takes seconds states its count and progress; one checked sooner says
    nothing."""
    heard = []
    monkeypatch.setattr(sweep, "_LOG_FIRST", 3600.0)
    plan_sweep(builtin_scene_path("default"), parse_axes(["materials.0.n=1,2,3"]), tmp_path, log=heard.append)
    assert heard == []  # checked before the first line is due
    monkeypatch.setattr(sweep, "_LOG_FIRST", 0.0)
    plan_sweep(builtin_scene_path("default"), parse_axes(["materials.0.n=1,2,3"]), tmp_path, log=heard.append)
    assert heard and heard[0].startswith("checking the 3 variants of ") and "0 checked" in heard[0]
