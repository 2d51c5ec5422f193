"""Parameter sweeps (``spectral-phong sweep``): the Cartesian product of ``--set KEY=V1,V2,…`` values.

A ``--set`` of one value changes every variant and is no axis. The variants are counted before
any is built (more than ``MAX_VARIANTS`` are refused unless the limit is raised), then each is
read, checked and fingerprinted before any work (a bad value is the scene error, naming its
``--set``), then rendered as one task — on a Dask cluster, a few per worker in flight, or one
after another in this process — into its own folder: its files, a thumbnail, and
``variant.json`` last. A variant is complete when its ``variant.json`` records the same resolved
scene (``scene_digest``: the Scene after every override, with the content of the files it read;
its size, samples per pixel, method, outputs and the package version) and every file it names
exists; a rerun renders the others and says why. ``sweep.csv`` (one row per variant: its values,
status, method, time, outputs, mean XYZ, error) and ``contact_sheet.png`` (at most
``SHEET_THUMBNAILS`` thumbnails) are written at the end, and also when the sweep is interrupted
or its cluster is lost, from what is finished.
"""

from __future__ import annotations

import csv
import hashlib
import importlib.metadata
import io
import itertools
import json
import math
import re
import shutil
import time
from collections import Counter
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, fields, is_dataclass, replace
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np

from .output import atomic_path, remove_stale_temporaries, write_outputs
from .pipeline import render
from .scene import Override, Scene, load_scene
from .schema import InputError, SceneError

__all__ = ["MAX_VARIANTS", "SHEET_THUMBNAILS", "SweepLost", "SweepPlan", "SweepSummary", "Variant", "contact_sheet",
           "count_variants", "parse_axes", "plan_sweep", "remove_temporaries", "render_plan", "run_sweep", "scene_digest",
           "variants"]

MAX_VARIANTS = 1000  # more needs a raised limit: a mistyped list of values should not start hours of renders
SHEET_THUMBNAILS = 256  # a sheet of thousands takes minutes to draw, also on the way out of an interrupted sweep
_THUMBNAIL_WIDTH = 192
_LOG_FIRST, _LOG_EVERY = 2.0, 30.0  # seconds of checking before the first line without a progress bar, then between lines
_RECORD = "variant.json"
_THUMBNAIL = "thumbnail.png"
_CHANGES = ("size", "spp", "method", "outputs", "version")  # the recorded settings a rerun names when they changed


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


def count_variants(axes: list[tuple[str, list[str]]], most: int = MAX_VARIANTS) -> int:
    """The number of variants of ``axes``, the product of their lengths (none is built); InputError above ``most``."""
    if most < 1:
        raise InputError(f"--max-variants {most}: expected at least 1")
    count = math.prod(len(values) for _, values in axes)
    if count > most:
        sizes = " × ".join(str(len(values)) for _, values in axes if len(values) > 1)
        raise InputError(f"a sweep of {count} variants ({sizes} values) is more than the limit of {most}: "
                         f"give --max-variants {count} to render them all")
    return count


def scene_digest(scene: Scene) -> str:
    """SHA-256 of the resolved scene: every field, arrays by their bytes, so also what it read from files
    (CSV spectra, textures, meshes); not its ``source``, the name of the file in messages."""
    digest = hashlib.sha256()
    _feed(digest, replace(scene, source=""))
    return digest.hexdigest()


def _feed(digest: Any, value: Any) -> None:
    if is_dataclass(value):
        digest.update(f"{type(value).__qualname__}(".encode())
        for entry in fields(value):
            digest.update(f"{entry.name}=".encode())
            _feed(digest, getattr(value, entry.name))
        digest.update(b")")
    elif isinstance(value, np.ndarray) and not value.dtype.hasobject:
        digest.update(f"array {value.dtype.str} {value.shape}:".encode())
        digest.update(np.ascontiguousarray(value).tobytes())
    elif isinstance(value, Mapping):
        digest.update(b"{")
        for key in sorted(value):
            _feed(digest, key)
            _feed(digest, value[key])
        digest.update(b"}")
    elif isinstance(value, (tuple, list)):
        digest.update(b"[")
        for item in value:
            _feed(digest, item)
        digest.update(b"]")
    elif isinstance(value, str):
        digest.update(f"{len(value)}:{value}".encode())
    elif value is None or isinstance(value, (bool, int, float)):
        digest.update(f"{value!r};".encode())
    else:  # a type added to the scene that this does not know would otherwise go unnoticed
        raise TypeError(f"scene_digest cannot read a {type(value).__name__}")


@cache
def _version() -> str:
    try:
        return importlib.metadata.version("spectral-phong")
    except importlib.metadata.PackageNotFoundError:
        return "unknown"


def _record(variant: Variant, scene: Scene, method: str | None) -> dict[str, Any]:
    """What ``variant.json`` starts from: the variant's index, folder, values and what its files depend on."""
    settings = scene.render
    resolved = {"size": f"{settings.width}x{settings.height}", "spp": settings.samples_per_pixel,
                "method": method or settings.method, "outputs": list(settings.outputs), "version": _version(),
                "scene": scene_digest(scene)}
    return {"index": variant.index, "variant": variant.name, "values": dict(variant.settings), "resolved": resolved}


def _standing(folder: Path, record: dict[str, Any]) -> tuple[dict[str, Any] | None, str]:
    """(its row, "") where the variant in ``folder`` is complete as ``record`` describes it, else (None, why not)."""
    try:
        row = json.loads((folder / _RECORD).read_text(encoding="utf-8"))
    except FileNotFoundError:
        return None, "new"
    except (OSError, ValueError):
        row = None
    if not isinstance(row, dict) or row.get("status") != "ok":
        return None, "unreadable variant.json"
    if not all((folder / name).exists() for name in [*row.get("outputs", []), _THUMBNAIL]):
        return None, "files missing"
    was = row.get("resolved")
    if not isinstance(was, dict):
        return None, "recorded by an earlier version"
    changed = [name for name in _CHANGES if was.get(name) != record["resolved"][name]]
    if changed:
        names = changed[0] if len(changed) == 1 else f"{', '.join(changed[:-1])} and {changed[-1]}"
        return None, f"{names} changed"
    if was != record["resolved"] or row.get("values") != record["values"]:
        return None, "scene changed"
    return row, ""


def _because(why: Iterable[str]) -> str:
    """`` (size changed)``, `` (2 new, 1 scene changed)``, or "" where every variant is new."""
    counts = Counter(why)
    if set(counts) <= {"new"}:
        return ""
    if len(counts) == 1:
        return f" ({next(iter(counts))})"
    return " (" + ", ".join(f"{count} {reason}" for reason, count in counts.items()) + ")"


@dataclass
class SweepPlan:
    """A sweep checked and ready: its variants (of the axes of two or more values; ``common`` holds the
    other changes), their records, the rows of those already complete and why each other one is rendered."""

    path: Path
    outdir: Path
    method: str | None
    axes: list[tuple[str, list[str]]]
    common: list[Override | str]
    points: list[Variant]
    records: list[dict[str, Any]]
    complete: dict[int, dict[str, Any]]
    why: dict[int, str]

    def describe(self) -> str:
        """``sweeping 6 variants of default into out: 3 to render (scene changed), 3 already complete``."""
        return (f"sweeping {len(self.points)} variants of {self.path.stem} into {self.outdir}: {len(self.why)} to render"
                f"{_because(self.why.values())}, {len(self.complete)} already complete")


def plan_sweep(path: Path, axes: list[tuple[str, list[str]]], outdir: Path, common: Sequence[Override | str] = (),
               method: str | None = None, progress: bool = False, most: int = MAX_VARIANTS,
               log: Callable[[str], None] | None = None) -> SweepPlan:
    """Count the variants (InputError above ``most``), then read, check and fingerprint each against its
    folder in ``outdir``: a bad key or value anywhere is the scene error, before any work. Holds no scene.
    Without a progress bar, ``log`` hears how far the checking is once it has taken a few seconds."""
    from tqdm import tqdm

    total = count_variants(axes, most)
    swept = [(key, values) for key, values in axes if len(values) > 1] or axes
    common = [*common, *(Override(f"{key}={values[0]}", f"--set {key}={values[0]}") for key, values in axes
                         if (key, values) not in swept)]
    points = variants(swept)
    records, complete, why = [], {}, {}
    started, told = time.perf_counter(), 0.0
    for variant in tqdm(points, desc="check", unit="variant", disable=not progress, leave=False):
        waited = time.perf_counter() - started
        if log is not None and not progress and waited >= told + (_LOG_FIRST if told == 0.0 else _LOG_EVERY):
            told = waited
            log(f"checking the {total} variants of {path}: {variant.index} checked in {waited:.0f} s")
        record = _record(variant, load_scene(path, [*common, *variant.overrides]), method)
        records.append(record)
        row, reason = _standing(outdir / variant.name, record)
        if row is None:
            why[variant.index] = reason
        else:
            complete[variant.index] = row
    return SweepPlan(path, outdir, method, swept, common, points, records, complete, why)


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
    because: str = ""  # why the variants were rendered: " (size changed)", or "" for new ones


def render_variant(scene: Scene, folder: Path, stem: str, method: str | None, record: dict[str, Any]) -> dict[str, Any]:
    """One variant's task: render, write its files and thumbnail, then ``variant.json`` (the mark of completion)."""
    from PIL import Image

    started = time.perf_counter()
    earlier = _recorded_outputs(folder) & set(_output_names(stem))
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
    for name in earlier - set(row["outputs"]):  # an earlier render's files this one did not write: another -f
        stale = folder / name
        try:
            shutil.rmtree(stale) if stale.is_dir() and not stale.is_symlink() else stale.unlink(missing_ok=True)
        except OSError:
            pass  # left as it was: variant.json no longer names it
    return row


def _output_names(stem: str) -> tuple[str, ...]:
    """Every file a variant's render can write (write_outputs, and the Zarr cube)."""
    return f"{stem}.exr", f"{stem}_spectral.exr", f"{stem}.png", f"{stem}.zarr"


def _recorded_outputs(folder: Path) -> set[str]:
    """The names an earlier render of the variant in ``folder`` recorded in its variant.json."""
    try:
        outputs = json.loads((folder / _RECORD).read_text(encoding="utf-8")).get("outputs", [])
    except (OSError, ValueError, AttributeError):
        return set()
    return {name for name in outputs if isinstance(name, str)} if isinstance(outputs, list) else set()


def run_sweep(path: Path, axes: list[tuple[str, list[str]]], outdir: Path, common: Sequence[Override | str] = (),
              method: str | None = None, client: Any = None, progress: bool = True, most: int = MAX_VARIANTS) -> SweepSummary:
    """Render every variant of the scene file ``path`` not already complete in ``outdir``; ``common``
    overrides apply to all. ``plan_sweep``, then ``render_plan``."""
    return render_plan(plan_sweep(path, axes, outdir, common, method, progress, most), client, progress)


def render_plan(plan: SweepPlan, client: Any = None, progress: bool = True) -> SweepSummary:
    """Render the variants of ``plan`` not already complete, on the cluster of ``client`` or in this process,
    then write ``sweep.csv`` and the contact sheet (also when interrupted). Returns the summary; SweepLost
    where the cluster went away."""
    from tqdm import tqdm

    started = time.perf_counter()
    run = _Run(plan)
    todo = sorted(plan.why)
    lost: str | None = None
    retried = 0
    try:
        with tqdm(total=len(todo), desc="sweep", unit="variant", disable=not progress, leave=False) as bar:
            if client is None:
                run.in_process(todo, bar.update)
            else:
                lost, retried = run.on_cluster(client, todo, bar.update)
    finally:
        run.collect()
        table = _write_csv(plan.outdir / "sweep.csv", plan.records, run.rows, [key for key, _ in plan.axes])
        sheet = contact_sheet(plan.outdir / "contact_sheet.png", plan.outdir, plan.points, run.rows)
    if lost is not None:
        raise SweepLost(f"lost the Dask cluster ({lost}); {sum(r['status'] == 'ok' for r in run.rows.values())} finished "
                        f"variants are kept in {plan.outdir} and listed in {table.name}: rerun the sweep to render the rest")
    failed = sum(run.rows[index]["status"] == "failed" for index in todo)
    return SweepSummary([run.rows[i] for i in sorted(run.rows)], len(todo) - failed, len(plan.complete), failed, retried,
                        time.perf_counter() - started, table, sheet, _because(plan.why.values()))


class _Run:
    """The renders of a plan's variants. Each variant's scene is read again as its task starts (a large
    sweep's scenes need not fit in memory together), and recorded as it was rendered."""

    def __init__(self, plan: SweepPlan) -> None:
        self.plan = plan
        self.rows = dict(plan.complete)
        self.started: set[int] = set()

    def task(self, index: int) -> tuple[Scene, Path, str, str | None, dict[str, Any]]:
        """The arguments of ``render_variant`` for variant ``index``."""
        plan, variant = self.plan, self.plan.points[index]
        scene = load_scene(plan.path, [*plan.common, *variant.overrides])
        self.started.add(index)
        return scene, plan.outdir / variant.name, plan.path.stem, plan.method, _record(variant, scene, plan.method)

    def in_process(self, todo: list[int], done: Callable[[], None]) -> None:
        for index in todo:
            try:
                self.rows[index] = render_variant(*self.task(index))
            except Exception as error:  # a bad variant fails alone; the others still render
                self.rows[index] = _failed(self.plan.records[index], error)
            done()

    def on_cluster(self, client: Any, todo: list[int], done: Callable[[], None]) -> tuple[str | None, int]:
        """Run the variants' tasks on the cluster, a few per worker at a time; returns (why the cluster was
        lost, or None; the tasks run again after a worker died)."""
        from concurrent.futures import CancelledError

        from distributed import as_completed
        from distributed.comm.core import CommClosedError

        from .distributed import in_flight, retries

        queue, most = iter(todo), in_flight(client)
        futures: dict[Any, int] = {}
        running = as_completed()
        retried = 0

        def top_up() -> None:
            while len(futures) < most and (index := next(queue, None)) is not None:
                try:
                    arguments = self.task(index)
                except Exception as error:  # the scene file changed since the plan
                    self.rows[index] = _failed(self.plan.records[index], error)
                    done()
                    continue
                future = client.submit(render_variant, *arguments, pure=False,
                                       key=f"variant-{self.plan.points[index].name}-{time.time_ns()}")
                futures[future] = index
                running.add(future)

        try:
            top_up()
            for future in running:
                index = futures.pop(future)
                error = future.exception()
                self.rows[index] = _failed(self.plan.records[index], error) if error is not None else future.result()
                retried += retries(client, [future.key])
                done()
                top_up()
            return None, retried
        except (OSError, CommClosedError, TimeoutError, CancelledError) as error:  # cancelled: the scheduler connection was lost
            return f"{type(error).__name__}: {str(error).strip().splitlines()[0] if str(error).strip() else 'no detail'}", retried
        finally:
            try:
                client.cancel(list(futures))
            except (OSError, CommClosedError, TimeoutError):
                pass

    def collect(self) -> None:
        """The rows of the variants that finished on a worker whose result never came back (interrupted, lost)."""
        for index in self.started - self.rows.keys():
            row, _ = _standing(self.plan.outdir / self.plan.points[index].name, self.plan.records[index])
            if row is not None:
                self.rows[index] = row


def remove_temporaries(plan: SweepPlan) -> None:
    """Remove the temporaries of the variants to render whose writer no longer runs: a LocalCluster's
    workers, ended mid-task as the cluster closed, cannot remove their own."""
    stem = plan.path.stem
    for index in plan.why:
        folder = plan.outdir / plan.points[index].name
        if folder.is_dir():
            for name in (*_output_names(stem), _THUMBNAIL, _RECORD):
                remove_stale_temporaries(folder / name)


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


def contact_sheet(path: Path, outdir: Path, points: list[Variant], rows: dict[int, dict[str, Any]],
                  most: int = SHEET_THUMBNAILS) -> Path:
    """The thumbnails of at most ``most`` variants (spread evenly over a larger sweep) in a grid, each labelled
    with its index and values (failed and missing ones say so), under a line (also the PNG's Title) saying
    how many of how many it shows."""
    from PIL import Image, ImageDraw, ImageFont
    from PIL.PngImagePlugin import PngInfo

    shown = points if len(points) <= most else [points[i] for i in np.linspace(0, len(points) - 1, most).round().astype(int)]
    title = (f"{len(points)} variants" if len(shown) == len(points) else
             f"{len(shown)} of {len(points)} variants shown, spread evenly; sweep.csv lists them all")
    font, line, margin = ImageFont.load_default(size=11), 14, 8
    labels = [[f"{variant.index}"] + [f"{key} = {value}" for key, value in variant.settings] for variant in shown]
    images = [_thumbnail(outdir / variant.name, rows.get(variant.index, {"status": "not run"})["status"]) for variant in shown]
    tallest = max((image.height for image in images if not isinstance(image, str)), default=_THUMBNAIL_WIDTH // 2)
    columns = min(len(shown), max(4, math.ceil(math.sqrt(len(shown)))))
    width, height = _THUMBNAIL_WIDTH + margin, tallest + margin + line * max(map(len, labels))
    sheet = Image.new("RGB", (columns * width + margin, 2 * line + -(-len(shown) // columns) * height), "white")
    draw = ImageDraw.Draw(sheet)
    draw.text((margin, margin // 2), title, fill="black", font=font)
    for number, (label, image) in enumerate(zip(labels, images)):
        left, top = margin + number % columns * width, 2 * line + number // columns * height
        for count, text in enumerate(label):
            draw.text((left, top + count * line), _fitted(text, font, _THUMBNAIL_WIDTH), fill="black", font=font)
        top += line * len(label)
        if isinstance(image, str):
            draw.text((left + margin, top + tallest // 2 - line // 2), image, fill="firebrick", font=font)
        else:
            sheet.paste(image, (left, top))
    info = PngInfo()
    info.add_text("Title", title)
    with atomic_path(path) as temporary:
        sheet.save(temporary, format="PNG", pnginfo=info, compress_level=1)
    return path


def _thumbnail(folder: Path, status: str) -> Any:
    """The variant's thumbnail (an RGB image at most the thumbnail width square), or the status that stands in for it."""
    from PIL import Image

    path = folder / _THUMBNAIL
    if status != "ok" or not path.is_file():
        return status
    with Image.open(path) as image:
        image.thumbnail((_THUMBNAIL_WIDTH, _THUMBNAIL_WIDTH))
        return image.convert("RGB")


def _fitted(text: str, font: Any, width: int) -> str:
    """``text``, cut to ``width`` pixels with an ellipsis where it is wider."""
    if font.getlength(text) <= width:
        return text
    text = text[:width // 2]  # no glyph is narrower than 2 pixels
    while text and font.getlength(text + "…") > width:
        text = text[:-1]
    return text + "…"
