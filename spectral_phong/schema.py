"""The scene schema's building block: one ``Rule`` per key (name, type, default, bounds, help).

A rule is declared once, on the dataclass field it fills (``rule(...)`` returns the
``dataclasses.field``), or beside the parser for keys that fill no field (an object's
``type``). The dataclass checks its fields against their rules (``check_fields``); the
scene parser reads every key through the same rule, and ``docs/scene.md`` lists them.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ["REQUIRED", "SCENE_EXTENT", "InputError", "Rule", "RuleError", "SceneError", "check_fields", "field_rules",
           "rule"]

# Every coordinate, radius and scale lies within ±SCENE_EXTENT scene units: the kernels' ray tests
# square distances and lift ray origins by 1e-7 × (1 + |p|), which stay exact to ~1e-4 of a unit there.
SCENE_EXTENT = 1e6


class InputError(ValueError):
    """Input the user can fix (a scene, spectrum or mesh file, a command-line value): reported in one line."""


class SceneError(InputError):
    """A scene that cannot be rendered: ``source: key.path: what was expected``."""

    def __init__(self, source: str, key: str, message: str) -> None:
        self.source, self.key, self.message = source, key, message
        super().__init__(f"{source}: {key}: {message}" if key else f"{source}: {message}")


class _Required:
    def __repr__(self) -> str:
        return "required"


REQUIRED: Any = _Required()
# Kinds whose values a rule checks itself; the others (spectrum, ior, range, attenuation,
# specular, material) are parsed by the scene parser into objects first.
_SCALAR_KINDS = ("integer", "number", "boolean", "choice", "choices", "vector", "string")


class RuleError(ValueError):
    """A value that breaks its rule: ``key: what was expected``."""

    def __init__(self, key: str, message: str) -> None:
        self.key, self.message = key, message
        super().__init__(f"{key}: {message}")


@dataclass(frozen=True)
class Rule:
    """One scene key.

    key : its name in the scene file; kind : its type (``_SCALAR_KINDS`` or a parsed kind);
    default : the value when absent (REQUIRED: none; None: absent means "not given");
    low, high, low_open, high_open : bounds of a number or integer, of a vector's components (within
    ±SCENE_EXTENT in any case), or of every sample of a spectrum; choices : of a choice (one name)
    or of choices (a list of distinct names);
    nonzero : a vector that must not be [0, 0, 0]; condition : (test, expectation) for a
    rule no bound expresses; help : one line for the docs.
    """

    key: str
    kind: str
    default: Any = REQUIRED
    help: str = ""
    low: float = -math.inf
    high: float = math.inf
    low_open: bool = False
    high_open: bool = False
    choices: tuple[str, ...] = ()
    nonzero: bool = False
    condition: tuple[Callable[[Any], bool], str] | None = None

    def check(self, value: Any) -> Any:
        """``value`` converted to the rule's type (float, int, bool, str, tuple), or RuleError."""
        if self.kind == "number":
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise RuleError(self.key, f"expected a number, got {value!r}")
            value = float(value)
            if not math.isfinite(value):
                raise RuleError(self.key, f"expected a finite number, got {value}")
            if self._outside(value):
                raise RuleError(self.key, f"expected a number in {self.bounds}, got {value:g}")
        elif self.kind == "integer":
            if isinstance(value, bool) or not isinstance(value, int):
                raise RuleError(self.key, f"expected an integer, got {value!r}")
            if self._outside(value):
                raise RuleError(self.key, f"expected an integer in {self.bounds}, got {value}")
        elif self.kind == "boolean":
            if not isinstance(value, bool):
                raise RuleError(self.key, f"expected true or false, got {value!r}")
        elif self.kind == "choice":
            if value not in self.choices:
                close = difflib.get_close_matches(str(value), self.choices, n=1)
                hint = f"; did you mean {close[0]!r}?" if close else ""
                raise RuleError(self.key, f"expected one of {', '.join(repr(c) for c in self.choices)}, got {value!r}{hint}")
        elif self.kind == "choices":
            if (isinstance(value, str) or not isinstance(value, Sequence) or not value or len(set(value)) != len(value)
                    or any(v not in self.choices for v in value)):
                raise RuleError(self.key, f"expected a non-empty list of distinct names from "
                                          f"{', '.join(repr(c) for c in self.choices)}, got {value!r}")
            value = tuple(value)
        elif self.kind == "string":
            if not isinstance(value, str) or not value:
                raise RuleError(self.key, f"expected a non-empty string, got {value!r}")
        elif self.kind == "vector":
            value = self._vector(value)
        if self.condition is not None and not self.condition[0](value):
            raise RuleError(self.key, f"expected {self.condition[1]}, got {value!r}")
        return value

    @property
    def scalar(self) -> bool:
        return self.kind in _SCALAR_KINDS

    @property
    def bounds(self) -> str:
        """The allowed interval, e.g. ``(0, 180)`` or ``[1, 16384]``."""
        def written(bound: float) -> str:
            return f"{'-' if bound < 0 else ''}∞" if math.isinf(bound) else f"{bound:g}"

        return f"{'(' if self.low_open else '['}{written(self.low)}, {written(self.high)}{')' if self.high_open else ']'}"

    def _outside(self, value: float) -> bool:
        return (value < self.low or value > self.high or (self.low_open and value == self.low)
                or (self.high_open and value == self.high))

    def _vector(self, value: Any) -> tuple[float, float, float]:
        if (not isinstance(value, Sequence) or isinstance(value, str) or len(value) != 3
                or any(isinstance(v, bool) or not isinstance(v, (int, float)) for v in value)):
            raise RuleError(self.key, f"expected three numbers [x, y, z], got {value!r}")
        vector = (float(value[0]), float(value[1]), float(value[2]))
        if not all(math.isfinite(v) for v in vector):
            raise RuleError(self.key, f"expected finite numbers, got {list(vector)}")
        extent = min(self.high, SCENE_EXTENT)
        if any(abs(v) > extent for v in vector):
            raise RuleError(self.key, f"expected components within ±{extent:g} (the scale the ray tests resolve), "
                                      f"got {list(vector)}")
        if self.nonzero and not any(vector):
            raise RuleError(self.key, "expected a non-zero vector, got [0, 0, 0]")
        if self.nonzero and not sum(v * v for v in vector) > 1e-200:
            raise RuleError(self.key, f"expected a vector long enough to normalise, got {list(vector)}")
        return vector

    def check_samples(self, values: Any, wavelengths: Any, what: str) -> None:
        """RuleError naming the first sample of ``values`` (at ``wavelengths`` nm) outside the rule's bounds."""
        values = np.asarray(values, dtype=np.float64)
        outside = (values < self.low) | (values > self.high) | ~np.isfinite(values)
        if outside.any():
            first = int(np.argmax(outside))
            others = int(outside.sum()) - 1
            raise RuleError(self.key, f"expected every {what} in {self.bounds}, got {values[first]:g} at "
                                      f"{float(np.asarray(wavelengths)[first]):g} nm"
                                      + (f" (and {others} more outside)" if others else ""))


def rule(key: str | Rule, kind: str = "", default: Any = REQUIRED, help: str = "", *, field_default: Any = REQUIRED,
         factory: Callable[[], Any] | None = None, **bounds: Any) -> Any:
    """A dataclass field carrying its Rule: ``width: int = rule("width", "integer", 512, low=1, ...)``,
    or ``rule(SHARED_RULE)`` for a rule that several classes share.

    The field's own default is the rule's, except for parsed kinds whose file value (a
    spectrum name) differs from the field's: ``field_default`` (REQUIRED: none) or ``factory``.
    """
    declared = key if isinstance(key, Rule) else Rule(key, kind, default, help, **bounds)
    metadata = {"rule": declared}
    if factory is not None:
        return dataclasses.field(default_factory=factory, metadata=metadata)
    own_default = declared.default if declared.scalar else field_default
    if own_default is REQUIRED:
        return dataclasses.field(metadata=metadata)
    return dataclasses.field(default=own_default, metadata=metadata)


def field_rules(cls: type) -> dict[str, Rule]:
    """The rules of a dataclass's fields, by field name, in declaration order."""
    return {f.name: f.metadata["rule"] for f in dataclasses.fields(cls) if "rule" in f.metadata}


def check_fields(instance: Any) -> None:
    """Check (and convert in place) every ruled scalar field of a frozen dataclass instance, and
    every sample of its ruled spectra against their bounds."""
    for name, declared in field_rules(type(instance)).items():
        value = getattr(instance, name)
        if declared.default is None and value is None:
            continue
        if declared.scalar:
            object.__setattr__(instance, name, declared.check(value))
        elif declared.kind == "spectrum":
            declared.check_samples(value.values, value.wavelengths, "sample")
            declared.check_samples(value.line_powers, value.lines_nm, "line's power")
