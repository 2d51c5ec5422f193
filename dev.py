#!/usr/bin/env python3
"""Set up the project and run it: ``python3 dev.py render [ARGS]``, ``python3 dev.py test [PYTEST ARGS]`` or
``python3 dev.py explore [ARGS]`` (the live page).

Creates ``.venv`` beside this file on first use (and again whenever
pyproject.toml changes), installs the project with its test extras into it,
then runs the renderer or the test suite inside it. Needs only Python 3.11+.
"""

from __future__ import annotations

import hashlib
import os
import signal
import subprocess
import sys
import venv
from pathlib import Path

ROOT = Path(__file__).resolve().parent
VENV = ROOT / ".venv"
BIN = VENV / ("Scripts" if os.name == "nt" else "bin")
STAMP = VENV / ".installed-from"


def _run(*command: str | Path) -> None:
    # Ctrl-C reaches the child too (same process group): this process waits for it to stop and exits with its status.
    # A SIGTERM sent to this process alone is passed on, so that the child stops as cleanly and none is left behind.
    child = subprocess.Popen([str(part) for part in command], cwd=ROOT)
    previous = {signal.SIGINT: signal.signal(signal.SIGINT, signal.SIG_IGN),
                signal.SIGTERM: signal.signal(signal.SIGTERM, lambda signum, frame: child.send_signal(signum))}
    try:
        returncode = child.wait()
    finally:
        for number, handler in previous.items():
            signal.signal(number, handler)
    if returncode:
        sys.exit(returncode)


def _ensure_environment() -> None:
    wanted = hashlib.sha256((ROOT / "pyproject.toml").read_bytes()).hexdigest()
    if STAMP.is_file() and STAMP.read_text() == wanted:
        return
    if sys.version_info < (3, 11):
        sys.exit(f"spectral-phong needs Python 3.11 or newer, this is {sys.version.split()[0]}")
    if not (BIN / "python").exists():
        print(f"creating {VENV}", flush=True)
        venv.create(VENV, with_pip=True)
    _run(BIN / "python", "-m", "pip", "install", "--quiet", "--upgrade", "pip")
    _run(BIN / "python", "-m", "pip", "install", "--quiet", "-e", ".[test]")
    STAMP.write_text(wanted)


def main() -> None:
    commands = {"render": ("spectral-phong", "render"), "test": ("python", "-m", "pytest"),
                "explore": ("spectral-phong", "explore")}
    if len(sys.argv) < 2 or sys.argv[1] not in commands:
        sys.exit(f"usage: python3 dev.py {{{'|'.join(commands)}}} [ARGS...]")
    _ensure_environment()
    program, *arguments = commands[sys.argv[1]]
    _run(BIN / program, *arguments, *sys.argv[2:])


if __name__ == "__main__":
    main()
