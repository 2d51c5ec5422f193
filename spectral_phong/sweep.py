"""Parameter sweeps (``spectral-phong sweep``): the Cartesian product of ``--set KEY=V1,V2,…`` values.

Every variant is validated before any work (the scene error, naming its ``--set``), then
rendered as one task — on a Dask cluster, or one after another in this process — into its
own folder: its files, a thumbnail, and ``variant.json`` last. A variant is complete when
its ``variant.json`` lists its settings and every file it names exists; a rerun renders
only the variants that are not. ``sweep.csv`` (one row per variant: its values, status,
method, time, outputs, mean XYZ, error) and ``contact_sheet.png`` are written at the end,
and also when the sweep is interrupted or its cluster is lost, from what is finished.
"""

from __future__ import annotations

import csv
import io
import itertools
import json
import re
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .output import atomic_path, write_outputs
from .pipeline import render
from .scene import Override, Scene, load_scene
from .schema import SceneError

__all__ = ["SweepLost", "SweepSummary", "Variant", "parse_axes", "run_sweep", "sweep_scenes", "variants"]

_THUMBNAIL_WIDTH = 192
_RECORD = "variant.json"
_THUMBNAIL = "thumbnail.png"


class SweepLost(RuntimeError):
    """The cluster went away mid-sweep: the finished variants are kept, a rerun renders the rest."""


@dataclass(frozen=True)
class Variant:
    """One point of the sweep: its index and its (key, value) settings, one per axis."""

    index: int
    settings: tuple[tuple[str, str], ...]

    @property
    def name(self) -> str:
        """Its folder: the index, then the values (``003_n=80_spectrum=illuminant-A``), at most 80 characters."""
        values = "_".join(f"{key.rsplit('.', 1)[-1]}={value}" for key, value in self.settings)
        return f"{self.index:03d}_" + re.sub(r"[^A-Za-z0-9._=-]+", "-", values)[:76].strip("-")

    @property
    def overrides(self) -> list[Override]:
        return [Override(f"{key}={value}", f"--set {key}={value}") for key, value in self.settings]


def parse_axes(texts: Sequence[str]) -> list[tuple[str, list[str]]]:
    """``["materials.gold.n=10,40,160", …]`` → [(key, values)]: values split at the commas outside
    brackets, braces and quotes (so ``camera.position=[0, 0, 8],[0, 2, 8]`` is two values)."""
    axes: list[tuple[str, list[str]]] = []
    for text in texts:
        key, sep, raw = text.partition("=")
        values = _split_values(raw) if sep else []
        if not key.strip() or not values or any(not v for v in values):
            raise SceneError(f"--set {text}", "", "expected KEY=V1,V2,… with KEY a dotted scene path and no empty value")
        if any(key.strip() == other for other, _ in axes):
            raise SceneError(f"--set {text}", key.strip(), "this key is swept twice: give all its values in one --set")
        axes.append((key.strip(), values))
    if not axes:
        raise SceneError("command line", "", "a sweep needs at least one --set KEY=V1,V2,…")
    return axes


def _split_values(raw: str) -> list[str]:
    values, depth, quote, current = [], 0, "", []
    for char in raw:
        if quote:
            quote = "" if char == quote else quote
        elif char in "\"'":
            quote = char
        elif char in "[{":
            depth += 1
        elif char in "]}":
            depth -= 1
        elif char == "," and depth == 0:
            values.append("".join(current).strip())
            current = []
            continue
        current.append(char)
    return values + ["".join(current).strip()]


def variants(axes: list[tuple[str, list[str]]]) -> list[Variant]:
    """The Cartesian product of the axes, the last axis varying fastest."""
    keys = [key for key, _ in axes]
    return [Variant(index, tuple(zip(keys, values))) for index, values in enumerate(itertools.product(*(v for _, v in axes)))]


@dataclass
class SweepSummary:
    rows: list[dict[str, Any]]
    rendered: int
    skipped: int
    failed: int
    retries: int
    seconds: float
    csv: Path
    contact_sheet: Path


def render_variant(scene: Scene, folder: Path, stem: str, method: str | None, record: dict[str, Any]) -> dict[str, Any]:
    """One variant's task: render, write its files and thumbnail, then ``variant.json`` (the mark of completion)."""
    from PIL import Image

    started = time.perf_counter()
    result = render(scene, method=method)
    written = list(write_outputs(folder, stem, result, scene.render))
    if "zarr" in scene.render.outputs:
        from .cube import write_zarr

        written.append(write_zarr(folder / f"{stem}.zarr", result, scene, [f"{k}={v}" for k, v in record["values"].items()]))
    height = max(1, round(_THUMBNAIL_WIDTH * result.xyz.shape[0] / result.xyz.shape[1]))
    thumbnail = Image.fromarray(np.round(result.srgb * 255).astype(np.uint8)).resize((_THUMBNAIL_WIDTH, height), Image.LANCZOS)
    with atomic_path(folder / _THUMBNAIL) as temporary:
        thumbnail.save(temporary, format="PNG")
    mean = result.xyz.reshape(-1, 3).mean(axis=0)
    row = record | {"status": "ok", "method": result.method, "seconds": round(time.perf_counter() - started, 4),
                    "outputs": [path.name for path in written], "mean_X": float(mean[0]), "mean_Y": float(mean[1]),
                    "mean_Z": float(mean[2]), "error": ""}
    with atomic_path(folder / _RECORD) as temporary:
        temporary.write_text(json.dumps(row, indent=1), encoding="utf-8")
    return row


def _complete(folder: Path, record: dict[str, Any]) -> dict[str, Any] | None:
    """The row of a variant already complete in ``folder`` with these settings, else None."""
    try:
        row = json.loads((folder / _RECORD).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if row.get("values") != record["values"] or row.get("status") != "ok":
        return None
    if not all((folder / name).exists() for name in [*row.get("outputs", []), _THUMBNAIL]):
        return None
    return row


def sweep_scenes(path: Path, axes: list[tuple[str, list[str]]], common: Sequence[Override | str] = ()) -> list[Scene]:
    """Every variant's scene, read and checked: a bad key or value anywhere is the scene error, before any work."""
    return [load_scene(path, [*common, *variant.overrides]) for variant in variants(axes)]


def run_sweep(path: Path, axes: list[tuple[str, list[str]]], outdir: Path, common: Sequence[Override | str] = (),
              method: str | None = None, client: Any = None, progress: bool = True,
              scenes: list[Scene] | None = None) -> SweepSummary:
    """Render every variant of the scene file ``path`` not already complete in ``outdir``; ``common``
    overrides apply to all (``scenes``: their ``sweep_scenes``, where already read). Returns the
    summary; SweepLost where the cluster went away."""
    from tqdm import tqdm

    started = time.perf_counter()
    points = variants(axes)
    scenes = scenes if scenes is not None else sweep_scenes(path, axes, common)
    records = [{"index": v.index, "variant": v.name, "values": dict(v.settings)} for v in points]
    rows: dict[int, dict[str, Any]] = {}
    for variant, record in zip(points, records):
        done = _complete(outdir / variant.name, record)
        if done is not None:
            rows[variant.index] = done
    skipped = len(rows)
    todo = [i for i in range(len(points)) if i not in rows]
    failed = retried = 0
    lost: str | None = None
    try:
        with tqdm(total=len(todo), desc="sweep", unit="variant", disable=not progress, leave=False) as bar:
            if client is None:
                for index in todo:
                    try:
                        rows[index] = render_variant(scenes[index], outdir / points[index].name, path.stem, method, records[index])
                    except Exception as error:  # a bad variant fails alone; the others still render
                        rows[index] = _failed(records[index], error)
                    bar.update()
            else:
                lost, retried = _on_cluster(client, todo, scenes, points, records, outdir, path.stem, method, rows, bar.update)
    finally:
        for index in set(todo) - set(rows):  # finished on a worker whose result never came back (interrupted, lost)
            done = _complete(outdir / points[index].name, records[index])
            if done is not None:
                rows[index] = done
        failed = sum(row["status"] == "failed" for row in rows.values())
        table = _write_csv(outdir / "sweep.csv", records, rows, [key for key, _ in axes])
        sheet = _contact_sheet(outdir / "contact_sheet.png", outdir, points, rows)
    if lost is not None:
        raise SweepLost(f"lost the Dask cluster ({lost}); {sum(r['status'] == 'ok' for r in rows.values())} finished variants "
                        f"are kept in {outdir} and listed in {table.name}: rerun the sweep to render the rest")
    return SweepSummary([rows[i] for i in sorted(rows)], len(todo) - failed, skipped, failed, retried,
                        time.perf_counter() - started, table, sheet)


def _on_cluster(client: Any, todo: list[int], scenes: list[Scene], points: list[Variant], records: list[dict[str, Any]],
                outdir: Path, stem: str, method: str | None, rows: dict[int, dict[str, Any]],
                done: Callable[[], None]) -> tuple[str | None, int]:
    """Run the variants' tasks on the cluster; returns (why the cluster was lost, or None; retries)."""
    from concurrent.futures import CancelledError

    from distributed import as_completed
    from distributed.comm.core import CommClosedError

    from .distributed import retries

    futures = {client.submit(render_variant, scenes[i], outdir / points[i].name, stem, method, records[i], pure=False,
                             key=f"variant-{points[i].name}-{time.time_ns()}"): i for i in todo}
    try:
        for future in as_completed(list(futures)):
            index = futures[future]
            error = future.exception()
            rows[index] = _failed(records[index], error) if error is not None else future.result()
            done()
        return None, retries(client)
    except (OSError, CommClosedError, TimeoutError, CancelledError) as error:  # cancelled: the scheduler connection was lost
        return f"{type(error).__name__}: {str(error).strip().splitlines()[0] if str(error).strip() else 'no detail'}", 0
    finally:
        try:
            client.cancel(list(futures))
        except (OSError, CommClosedError, TimeoutError):
            pass


def _failed(record: dict[str, Any], error: BaseException) -> dict[str, Any]:
    message = str(error).strip().splitlines()[0] if str(error).strip() else type(error).__name__
    return record | {"status": "failed", "method": "", "seconds": "", "outputs": [], "mean_X": "", "mean_Y": "", "mean_Z": "",
                     "error": f"{type(error).__name__}: {message}"}


def _write_csv(path: Path, records: list[dict[str, Any]], rows: dict[int, dict[str, Any]], keys: list[str]) -> Path:
    buffer = io.StringIO()
    writer = csv.writer(buffer)
    writer.writerow(["index", "variant", *keys, "status", "method", "seconds", "outputs", "mean_X", "mean_Y", "mean_Z", "error"])
    for record in records:
        row = rows.get(record["index"], record | {"status": "not run"})
        writer.writerow([record["index"], record["variant"], *(record["values"][key] for key in keys), row["status"],
                         row.get("method", ""), row.get("seconds", ""), " ".join(row.get("outputs", [])),
                         *(row.get(axis, "") for axis in ("mean_X", "mean_Y", "mean_Z")), row.get("error", "")])
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(path) as temporary:
        temporary.write_text(buffer.getvalue(), encoding="utf-8")
    return path


def _contact_sheet(path: Path, outdir: Path, points: list[Variant], rows: dict[int, dict[str, Any]]) -> Path:
    """The variants' thumbnails in a grid, each labelled with its values (failed and missing ones say so)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from PIL import Image

    columns = min(len(points), 4)
    lines = max(1, len(points[0].settings)) if points else 1
    figure, axes = plt.subplots(-(-len(points) // columns), columns, squeeze=False,
                                figsize=(3.2 * columns, (2.2 + 0.18 * lines) * -(-len(points) // columns)), dpi=100)
    for axis in axes.ravel():
        axis.set_axis_off()
    for axis, variant in zip(axes.ravel(), points):
        row = rows.get(variant.index, {"status": "not run"})
        label = "\n".join(f"{key} = {value}" for key, value in variant.settings)
        thumbnail = outdir / variant.name / _THUMBNAIL
        if row["status"] == "ok" and thumbnail.is_file():
            with Image.open(thumbnail) as image:
                axis.imshow(np.asarray(image))
        else:
            axis.text(0.5, 0.5, row["status"], ha="center", va="center", transform=axis.transAxes, color="firebrick")
        axis.set_title(f"{variant.index}: {label}", fontsize=7)
    figure.tight_layout()
    with atomic_path(path) as temporary:
        figure.savefig(temporary, format="png")
    plt.close(figure)
    return path
