"""What a generated report records about where it came from: the commit and the library versions."""

import platform
import subprocess
from pathlib import Path

__all__ = ["commit", "versions"]


def commit() -> str:
    """The short git commit of the source checkout, or "unknown" (an installed package has none)."""
    try:
        completed = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                                   cwd=Path(__file__).resolve().parent, timeout=10)
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return completed.stdout.strip() or "unknown"


def versions() -> str:
    """``Python 3.11.7, numpy …, numba …, colour-science …``."""
    import colour
    import numba
    import numpy

    return (f"Python {platform.python_version()}, numpy {numpy.__version__}, numba {numba.__version__}, "
            f"colour-science {colour.__version__}")
