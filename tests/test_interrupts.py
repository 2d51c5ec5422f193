"""An interrupted render leaves nothing behind and loses nothing finished; a killed one's
temporaries are removed by the next render into the same folder, and nothing else is."""

import os
import signal
import subprocess
import sys
import time
import uuid

import pytest

from .test_cli import SMALL_SCENE, run_cli

# 1024² with 81 spectral bands: a spectral EXR of about 350 MB, seconds to write, so that
# the signal reliably lands while its temporary file exists.
BIG_SCENE = SMALL_SCENE.replace("width = 32\nheight = 24\nspectral_step = 10", "width = 1024\nheight = 1024\nspectral_step = 5")
PREVIOUS = b"a complete file from an earlier render"


def temporaries(folder):
    return sorted(p.name for p in folder.iterdir() if p.name.startswith("."))


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT], ids=["SIGTERM", "SIGINT"])
def test_a_signal_during_the_spectral_write_leaves_no_temporary_and_the_previous_file(tmp_path, signum):
    (tmp_path / "big.toml").write_text(BIG_SCENE)
    out = tmp_path / "out"
    out.mkdir()
    (out / "big_spectral.exr").write_bytes(PREVIOUS)
    env = {key: value for key, value in os.environ.items() if key != "CI"}
    render = subprocess.Popen([sys.executable, "-m", "spectral_phong.cli", "render", "big.toml", "-o", "out", "--method",
                               "factorized", "--quiet"], cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                              text=True, env=env)
    deadline = time.monotonic() + 240  # a cold numba cache compiles first
    while not any(name.startswith(".big_spectral.") for name in temporaries(out)):
        assert render.poll() is None, render.communicate()
        assert time.monotonic() < deadline, "the spectral EXR was never started"
        time.sleep(0.005)
    render.send_signal(signum)
    _, stderr = render.communicate(timeout=120)
    assert render.returncode == 128 + signum
    lines = stderr.strip().splitlines()
    assert len(lines) == 1 and f"interrupted by {signal.Signals(signum).name} while writing" in lines[0], stderr
    assert "big_spectral.exr" in lines[0]
    assert temporaries(out) == []
    assert (out / "big_spectral.exr").read_bytes() == PREVIOUS
    assert not (out / "big.png").exists()  # it stopped there


def test_the_next_render_removes_a_killed_renders_temporaries_and_nothing_else(tmp_path):
    (tmp_path / "small.toml").write_text(SMALL_SCENE)
    out = tmp_path / "out"
    out.mkdir()
    finished = subprocess.Popen([sys.executable, "-c", "pass"])
    finished.wait()
    dead, live = finished.pid, os.getpid()
    stale = [f".small.{dead}-{uuid.uuid4().hex}.exr", f".small_spectral.{dead}-{uuid.uuid4().hex}.exr"]
    kept = [f".small.{live}-{uuid.uuid4().hex}.exr",  # a render that still runs
            f".other.{dead}-{uuid.uuid4().hex}.exr",  # another scene's output
            f".small.{dead}-notatemporary.exr", "notes.txt"]
    for name in stale + kept:
        (out / name).write_bytes(b"x")
    completed = run_cli("render", "small.toml", "-o", "out", "--quiet", cwd=tmp_path)
    assert completed.returncode == 0, completed.stderr
    remaining = {p.name for p in out.iterdir()}
    assert remaining.isdisjoint(stale)
    assert set(kept) <= remaining and {"small.exr", "small_spectral.exr", "small.png"} <= remaining
