"""Beyond one machine: renders and sweeps on a Dask LocalCluster (localhost only), Zarr cubes, failures."""

import csv
import json
import os
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import OpenEXR
import pytest
import xarray as xr

from spectral_phong import _jit, cli
from spectral_phong.cube import write_zarr
from spectral_phong.distributed import cluster, render_distributed
from spectral_phong.pipeline import render
from spectral_phong.scene import builtin_scene_path, load_scene
from spectral_phong.sweep import parse_axes, run_sweep, variants

from .test_cli import run_cli

CLUSTER_DEADLINE_S = 120  # every distributed test is bounded: a stuck cluster fails instead of hanging CI


@pytest.fixture(scope="module")
def client():
    with cluster(workers=2, announce=lambda line: None) as client:
        yield client


def exr_channels(path):
    with OpenEXR.File(str(path)) as file:
        return {name: np.asarray(channel.pixels) for name, channel in file.channels().items()}


def test_forked_workers_take_their_share_of_the_cores_and_render_the_same(tmp_path):
    # In a fresh process, as the command line runs it (a forked child would otherwise keep its parent's threads).
    script = (
        "import os, signal, sys, numpy as np\n"
        "from spectral_phong import _jit\n"
        "from spectral_phong.distributed import render_distributed, start_cluster\n"
        "from spectral_phong.pipeline import render\n"
        "from spectral_phong.scene import builtin_scene_path, load_scene\n"
        "if __name__ == '__main__':\n"
        "    signal.signal(signal.SIGINT, lambda *_: None)  # as the command line does: not the workers' handler\n"
        "    client, close = start_cluster(2, announce=lambda line: None, fork=True)\n"
        "    shares = set(client.run(_jit.workers).values())\n"
        "    scene = load_scene(builtin_scene_path('materials'), ['render.width=64', 'render.height=36'])\n"
        "    same = np.array_equal(render_distributed(scene, client).xyz, render(scene).xyz)\n"
        "    handlers = set(client.run(lambda: (signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM))).values())\n"
        "    close()\n"
        "    print(sorted(shares), same, _jit.workers(), handlers == {(signal.SIG_IGN, signal.SIG_DFL)})\n"
    )
    (tmp_path / "forked.py").write_text(script)
    completed = subprocess.run([sys.executable, "forked.py"], cwd=tmp_path, capture_output=True, text=True,
                               timeout=CLUSTER_DEADLINE_S)
    assert completed.returncode == 0, completed.stderr[-2000:]
    threads = _jit.workers()  # this process's, as the script's parent has them (NUMBA_NUM_THREADS, else its cores)
    assert completed.stdout.split() == [f"[{max(1, threads // 2)}]", "True", str(threads), "True"]


@pytest.mark.parametrize("name", ["default", "materials", "meshes", "glass", "cornell"])
def test_distributed_render_equals_the_single_process_render_bit_for_bit(client, name):
    scene = load_scene(builtin_scene_path(name), ["render.width=120", "render.height=80", "render.samples_per_pixel=4"])
    alone = render(scene)
    spread = render_distributed(scene, client)
    assert spread.method == alone.method
    # The same arithmetic per pixel whatever the bands: equal, not merely close.
    np.testing.assert_array_equal(spread.xyz, alone.xyz)
    np.testing.assert_array_equal(spread.spectral, alone.spectral)
    assert spread.truncation_bound == alone.truncation_bound
    if name == "cornell":  # path-traced: each band's pixels draw from their own streams
        np.testing.assert_array_equal(spread.standard_error, alone.standard_error)


def test_cli_render_on_two_workers_writes_the_same_files_and_a_zarr_cube(tmp_path):
    common = ["render", "--scene", "materials", "--size", "96x54", "--method", "grid", "--quiet"]
    alone = run_cli(*common, "-o", "alone", cwd=tmp_path)
    spread = run_cli(*common, "-o", "spread", "-f", "exr,spectral_exr,png,zarr", "--workers", "2", cwd=tmp_path)
    assert alone.returncode == 0 and spread.returncode == 0, spread.stderr
    assert "dashboard http://127.0.0.1:" in spread.stderr
    for exr in ("materials.exr", "materials_spectral.exr"):
        first, second = exr_channels(tmp_path / "alone" / exr), exr_channels(tmp_path / "spread" / exr)
        assert first.keys() == second.keys()
        for channel in first:
            np.testing.assert_array_equal(first[channel], second[channel])
    cube = xr.open_zarr(tmp_path / "spread" / "materials.zarr")
    spectral = exr_channels(tmp_path / "spread" / "materials_spectral.exr")
    assert cube.spectral.dims == ("y", "x", "wavelength") and cube.spectral.shape[:2] == (54, 96)
    assert cube.wavelength.attrs["units"] == "nm" and cube.wavelength.attrs["standard_name"] == "radiation_wavelength"
    assert cube.attrs["method"] == "grid" and len(cube.attrs["white_XYZ"]) == 3 and "[[materials]]" in cube.attrs["scene_text"]
    for index, wavelength in enumerate(cube.wavelength.values):
        channel = "S0." + f"{wavelength:f}".replace(".", ",") + "nm"
        np.testing.assert_array_equal(cube.spectral.values[..., index], spectral[channel])
    np.testing.assert_array_equal(cube.XYZ.sel(component="Y").values, exr_channels(tmp_path / "spread" / "materials.exr")["XYZ.Y"])
    np.testing.assert_allclose(cube.wavelength_bounds.values[:, 1] - cube.wavelength_bounds.values[:, 0], 10.0)


def test_zarr_streamed_alone_equals_the_cube_of_the_whole_render(tmp_path):
    scene = load_scene(builtin_scene_path("default"), ["render.width=64", "render.height=300"])
    result = render(scene, "factorized")
    write_zarr(tmp_path / "whole.zarr", result, scene)
    streamed = run_cli("render", "--scene", "default", "--size", "64x300", "--method", "factorized", "-f", "zarr",
                       "--quiet", "-o", "out", cwd=tmp_path)
    assert streamed.returncode == 0, streamed.stderr
    assert "streamed in bands of" in streamed.stdout
    whole, bands = xr.open_zarr(tmp_path / "whole.zarr"), xr.open_zarr(tmp_path / "out" / "default.zarr")
    for variable in ("spectral", "XYZ", "sRGB"):
        np.testing.assert_array_equal(whole[variable].values, bands[variable].values)
    assert not [p for p in (tmp_path / "out").iterdir() if p.name.startswith(".")]


def test_a_cube_larger_than_the_memory_cap_streams_to_zarr(tmp_path):
    # 4096² pixels × 81 bands of float32: a 5.4 GB cube, rendered under a 2.5 GB cap on the process's
    # address space. Its libraries and thread stacks take about 1.45 GB of that (a 1.4 GB cap fails
    # to start), which leaves the render about 1 GB: a fifth of the cube.
    cap = 2_500_000_000
    code = (f"import resource, sys; resource.setrlimit(resource.RLIMIT_AS, ({cap}, {cap})); "
            "from spectral_phong.cli import main; sys.exit(main(sys.argv[1:]))")
    completed = subprocess.run([sys.executable, "-c", code, "render", "--scene", "default", "--size", "4096x4096",
                                "--set", "render.spectral_step=5", "--method", "factorized", "-f", "zarr", "--quiet", "-o", "out"],
                               cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert completed.returncode == 0, completed.stderr[-2000:]
    cube = xr.open_zarr(tmp_path / "out" / "default.zarr")
    assert cube.spectral.shape == (4096, 4096, 81) and cube.spectral.nbytes > 2 * cap
    last = cube.spectral.isel(y=slice(-4, None)).values  # the last band was written, not left as fill
    assert np.isfinite(last).all()


def test_sweep_with_a_worker_killed_mid_run_completes_every_variant_correctly(client, tmp_path):
    path = builtin_scene_path("default")
    axes = parse_axes(["materials.0.n=5,50,500", "lights.0.intensity=0.5,1.0"])
    common = ["render.width=256", "render.height=256", "render.method=reference", "render.outputs=[\"exr\"]"]
    outcome = {}

    def sweep():
        outcome["summary"] = run_sweep(path, axes, tmp_path, common, client=client, progress=False)

    runner = threading.Thread(target=sweep)
    runner.start()
    deadline = time.monotonic() + CLUSTER_DEADLINE_S
    victim = None
    while victim is None and runner.is_alive() and time.monotonic() < deadline:
        busy = [worker for worker, keys in client.processing().items() if any(str(k).startswith("variant-") for k in keys)]
        if busy:
            victim = client.run(os.getpid, workers=[busy[0]])[busy[0]]
            os.kill(victim, signal.SIGKILL)
        time.sleep(0.01)
    runner.join(CLUSTER_DEADLINE_S)
    assert victim is not None and not runner.is_alive()
    summary = outcome["summary"]
    assert summary.failed == 0 and summary.rendered == 6 and summary.retries >= 1
    for variant in variants(axes):
        expected = render(load_scene(path, [*common, *variant.overrides])).xyz.astype(np.float32)
        written = exr_channels(tmp_path / variant.name / "default.exr")
        np.testing.assert_array_equal(written["XYZ.Y"], expected[..., 1])


def test_a_failing_variant_is_reported_and_the_others_finish(client, tmp_path):
    # An ambient a million times brighter than the white overflows the half-float spectral EXR:
    # refused when the variant writes its files, not when its scene is read.
    path = builtin_scene_path("default")
    axes = parse_axes(["ambient.intensity=1e6,0.1,0.2"])
    summary = run_sweep(path, axes, tmp_path, ["render.width=48", "render.height=48", 'render.spectral_dtype="half"'],
                        client=client, progress=False)
    assert (summary.failed, summary.rendered) == (1, 2)
    with (tmp_path / "sweep.csv").open() as table:
        rows = list(csv.DictReader(table))
    assert [row["status"] for row in rows] == ["failed", "ok", "ok"]
    assert "65504" in rows[0]["error"] and rows[1]["mean_Y"]
    assert (tmp_path / "contact_sheet.png").stat().st_size > 0


def test_an_interrupted_sweep_resumes_with_only_the_missing_variants(tmp_path):
    arguments = ["sweep", "--scene", "default", "--set", "materials.0.n=5,10,20,40,80,160", "--size", "320x320",
                 "--method", "reference", "-f", "exr", "--quiet", "-o", "out"]
    env = {key: value for key, value in os.environ.items() if key != "CI"}
    sweep = subprocess.Popen([sys.executable, "-m", "spectral_phong.cli", *arguments], cwd=tmp_path,
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    deadline = time.monotonic() + 240  # a cold numba cache compiles first
    while len(list((tmp_path / "out").glob("*/variant.json"))) < 2:
        assert sweep.poll() is None, sweep.communicate()
        assert time.monotonic() < deadline
        time.sleep(0.01)
    sweep.send_signal(signal.SIGINT)
    _, stderr = sweep.communicate(timeout=120)
    assert sweep.returncode == 130, stderr
    finished = {p.parent.name: p.stat().st_mtime_ns for p in (tmp_path / "out").glob("*/variant.json")}
    assert 2 <= len(finished) < 6
    with (tmp_path / "out" / "sweep.csv").open() as table:
        statuses = [row["status"] for row in csv.DictReader(table)]
    assert statuses.count("ok") == len(finished) and statuses.count("not run") == 6 - len(finished)
    assert not [p for p in (tmp_path / "out").rglob(".*")]  # no temporary of the interrupted variant
    rerun = run_cli(*arguments, cwd=tmp_path)
    assert rerun.returncode == 0, rerun.stderr
    assert f"{6 - len(finished)} rendered, {len(finished)} already complete" in rerun.stdout
    for name, mtime in finished.items():
        assert (tmp_path / "out" / name / "variant.json").stat().st_mtime_ns == mtime
    assert all(json.loads(p.read_text())["status"] == "ok" for p in (tmp_path / "out").glob("*/variant.json"))


def test_a_lost_scheduler_is_one_clear_error_and_the_finished_variants_are_kept(tmp_path):
    port = _free_port()
    env = {key: value for key, value in os.environ.items() if key != "CI"} | {"NUMBA_NUM_THREADS": "1"}
    dask = [sys.executable, "-m", "distributed.cli.dask_scheduler"]
    scheduler = subprocess.Popen([*dask, "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"], cwd=tmp_path,
                                 stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env)
    workers = subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_worker", f"tcp://127.0.0.1:{port}", "--nworkers", "2",
                                "--nthreads", "1", "--no-dashboard"], cwd=tmp_path, stdout=subprocess.DEVNULL,
                               stderr=subprocess.DEVNULL, env=env)
    try:
        sweep = subprocess.Popen([sys.executable, "-m", "spectral_phong.cli", "sweep", "--scene", "default", "--set",
                                  "materials.0.n=5,10,20,40,80,160", "--size", "320x320", "--method", "reference", "-f", "exr",
                                  "--quiet", "-o", "out", "--scheduler", f"tcp://127.0.0.1:{port}"], cwd=tmp_path,
                                 stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
        deadline = time.monotonic() + CLUSTER_DEADLINE_S
        while len(list((tmp_path / "out").glob("*/variant.json"))) < 2:
            assert sweep.poll() is None, sweep.communicate()
            assert time.monotonic() < deadline
            time.sleep(0.01)
        scheduler.kill()
        _, stderr = sweep.communicate(timeout=CLUSTER_DEADLINE_S)
    finally:
        for process in (scheduler, workers):
            process.kill()
            process.wait(timeout=30)
    assert sweep.returncode == 1
    errors = [line for line in stderr.splitlines() if line.startswith("spectral-phong: error:")]
    assert len(errors) == 1 and errors[0].startswith("spectral-phong: error: lost the Dask cluster"), stderr
    assert stderr.strip().splitlines()[-1] == errors[0], stderr
    with (tmp_path / "out" / "sweep.csv").open() as table:
        rows = list(csv.DictReader(table))
    finished = [row["variant"] for row in rows if row["status"] == "ok"]
    assert len(finished) >= 2 and all((tmp_path / "out" / name / "default.exr").is_file() for name in finished)


def _free_port():
    import socket

    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


@pytest.mark.parametrize("arguments, message", [
    (["--set", "materials.0.nn=1,2"], "unknown key 'nn'"),
    (["--set", "materials.0.n=1,-2"], "--set materials.0.n=-2: materials[0].n: expected a number"),
    (["--set", "render.method=grid,nearest"], "--set render.method=nearest"),
    (["--set", "materials.0.n="], "expected KEY=V1,V2"),
    (["--set", "materials.0.n=1,2", "--scheduler", "tcp://127.0.0.1:9"], "cannot reach the Dask scheduler"),
])
def test_bad_sweeps_exit_2_and_write_nothing(tmp_path, capsys, arguments, message):
    outdir = tmp_path / "out"
    assert cli.main(["sweep", "--scene", "default", "--size", "32x32", "-o", str(outdir), *arguments]) == 2
    error = capsys.readouterr().err
    assert message in error and error.count("\n") == 1, error
    assert not outdir.exists()


@pytest.mark.parametrize("command, workers", [("render", 4 * (os.cpu_count() or 1) + 1), ("sweep", 10_000)])
def test_workers_above_the_limit_are_one_line_before_any_cluster_starts(tmp_path, command, workers):
    started = time.monotonic()
    sweep = ["--set", "materials.0.n=1,2"] if command == "sweep" else []
    completed = subprocess.run([sys.executable, "-m", "spectral_phong.cli", command, "--scene", "default", *sweep, "--size", "8x8",
                                "--workers", str(workers), "-o", "out"], cwd=tmp_path, capture_output=True, text=True,
                               timeout=CLUSTER_DEADLINE_S)
    assert completed.returncode == 2
    assert completed.stderr.strip().splitlines() == [
        f"spectral-phong: error: --workers {workers}: at most {4 * (os.cpu_count() or 1)} worker processes on this machine "
        f"(4 per core, {os.cpu_count() or 1} cores); for more, start a Dask cluster and give --scheduler ADDRESS"]
    assert time.monotonic() - started < 30
    assert not (tmp_path / "out").exists()


def test_render_refuses_a_cube_without_bands_unknown_outputs_and_two_clusters(tmp_path, capsys):
    # (An unreachable scheduler: test_bad_sweeps_exit_2_and_write_nothing, through the same start_cluster.)
    assert cli.main(["render", "--size", "32x32", "-f", "zarr", "--set", "render.spectral_step=0", "-o", str(tmp_path / "b")]) == 2
    assert "render.outputs: zarr holds the spectral image" in capsys.readouterr().err
    assert cli.main(["render", "--size", "32x32", "-f", "exr,tiff", "-o", str(tmp_path / "c")]) == 2
    assert "-f exr,tiff: render.outputs: expected a non-empty list of distinct names" in capsys.readouterr().err
    assert cli.main(["render", "--workers", "2", "--scheduler", "tcp://127.0.0.1:9", "-o", str(tmp_path / "d")]) == 2
    assert "give either --workers N or --scheduler ADDRESS" in capsys.readouterr().err
    assert cli.main(["sweep", "--set", "materials.0.n=1,2", "--workers", "0", "-o", str(tmp_path / "e")]) == 2
    assert "--workers 0: expected at least 1 worker process" in capsys.readouterr().err
    assert cli.main(["render", "--method", "nearest", "-o", str(tmp_path / "f")]) == 2
    assert "--method nearest: render.method: expected one of 'auto', 'reference'" in capsys.readouterr().err
    assert not any((tmp_path / name).exists() for name in "bcdef")
