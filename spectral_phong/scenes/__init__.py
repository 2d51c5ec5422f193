"""The built-in scenes: TOML files beside this module (with their models), listed without loading them."""

from __future__ import annotations

import difflib
from pathlib import Path

from ..schema import SceneError

__all__ = ["builtin_scene_names", "builtin_scene_path"]

_FOLDER = Path(__file__).resolve().parent


def builtin_scene_names() -> list[str]:
    return sorted(p.stem for p in _FOLDER.glob("*.toml"))


def builtin_scene_path(name: str) -> Path:
    path = _FOLDER / f"{name}.toml"
    if not path.is_file():
        close = difflib.get_close_matches(name, builtin_scene_names(), n=3)
        hint = f"; closest: {', '.join(close)}" if close else f"; built-in scenes: {', '.join(builtin_scene_names())}"
        raise SceneError("--scene", "", f"no built-in scene '{name}'{hint}")
    return path
