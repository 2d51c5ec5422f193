"""The ``spectral-phong`` command line (docs/cli.md).

Each command imports what it needs when it runs: ``--help``, ``scenes`` and errors in the
arguments answer without loading colour-science, numba or the kernels.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import signal
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any, NoReturn

from .scenes import builtin_scene_names, builtin_scene_path
from .schema import InputError, SceneError

__all__ = ["main"]

_EXIT_BAD_INPUT = 2


class _Interrupted(BaseException):
    """SIGINT or SIGTERM, raised where Python next runs (after the kernel or C call in progress), so that
    the writers' clean-up removes their temporary file on the way out."""

    def __init__(self, signum: int) -> None:
        super().__init__(signum)
        self.signum = signum


def _interrupt(signum: int, frame: object) -> None:
    raise _Interrupted(signum)


class _Activity:
    """What the command is doing, for the line that reports an interruption."""

    now = "starting"


class _OneLineParser(argparse.ArgumentParser):
    """argparse, but a bad command line is one line on stderr (the usage is a --help away), exit status 2."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def _parser() -> argparse.ArgumentParser:
    parser = _OneLineParser(prog="spectral-phong", description="Spectral Phong illumination renderer.")
    commands = parser.add_subparsers(dest="command", required=True)
    draw = commands.add_parser("render", help="render a scene file (default: the built-in 'default' scene)")
    draw.add_argument("scene", nargs="?", type=Path, help="scene file (.toml or .json)")
    draw.add_argument("-o", "--outdir", type=Path, default=Path("out"), help="output folder (default: out)")
    draw.add_argument("--scene", dest="builtin", metavar="NAME", help="render a built-in scene (see 'scenes')")
    draw.add_argument("--method", metavar="METHOD",
                      help="auto or an evaluation method of docs/methods.md (default: the scene's)")
    draw.add_argument("--quiet", action="store_true", help="no progress bar")
    draw.add_argument("-f", "--formats", metavar="LIST", help="outputs: exr,spectral_exr,png,zarr (render.outputs; default the first "
                                                             "three; zarr alone streams the cube)")
    _cluster_options(draw)
    _scene_changes(draw)
    sweep = commands.add_parser("sweep", help="render every combination of --set values (default scene: 'default')")
    sweep.add_argument("scene", nargs="?", type=Path, help="scene file (.toml or .json)")
    sweep.add_argument("--scene", dest="builtin", metavar="NAME", help="sweep a built-in scene (see 'scenes')")
    sweep.add_argument("-o", "--outdir", type=Path, default=None, help="output folder (default: sweep/<scene>)")
    sweep.add_argument("--method", metavar="METHOD", help="auto or an evaluation method (render.method; default: the scene's)")
    sweep.add_argument("--quiet", action="store_true", help="no progress bar")
    sweep.add_argument("-f", "--formats", metavar="LIST", help="each variant's outputs (render.outputs): exr,spectral_exr,png,zarr")
    sweep.add_argument("--max-variants", type=int, metavar="M", help="refuse a sweep of more than M variants (default 1000)")
    _cluster_options(sweep)
    _scene_changes(sweep, sweep=True)
    commands.add_parser("scenes", help="list the built-in scenes")
    validate = commands.add_parser("validate", help="run the invariance validation suite, write reports/validation.md")
    validate.add_argument("--quick", action="store_true", help="small cases only (CI)")
    validate.add_argument("--json", type=Path, metavar="PATH", help="also write the results as JSON")
    validate.add_argument("-o", "--outdir", type=Path, default=Path("reports"), help="report folder (default: reports)")
    look = commands.add_parser("view", help="3D view of a scene coloured by its spectral render (pyvista)")
    look.add_argument("scene", type=Path, help="scene file (.toml or .json)")
    look.add_argument("--screenshot", type=Path, metavar="PNG",
                      help="render off screen into PNG (render.width × render.height, see --size) instead of a window")
    _scene_changes(look)
    lobe = commands.add_parser("lobe", help="draw the Phong lobe and its Fresnel-weighted variant (pyvista)")
    lobe.add_argument("--n", type=float, default=20.0, help="specular exponent (default 20)")
    lobe.add_argument("--theta", type=float, default=30.0, help="angle of incidence in degrees, 0–90 (default 30)")
    lobe.add_argument("--ior", default="metal:Au", help="IOR of the Fresnel variant (default metal:Au)")
    lobe.add_argument("--screenshot", type=Path, metavar="PNG", help="render off screen into PNG instead of a window")
    report = commands.add_parser("report", help="colour-accuracy reports: the project's (no arguments), a scene's, a lamp's")
    report.add_argument("scene", nargs="?", type=Path, help="scene file to report on (.toml or .json)")
    report.add_argument("--scene", dest="builtin", metavar="NAME", help="report on a built-in scene (see 'scenes')")
    report.add_argument("--lamp", action="append", default=[], metavar="SPEC",
                        help="a spectrum name (illuminant:FL11, blackbody:2700, csv:my_led.csv) that replaces the scene's "
                             "lights; without a scene, the lamp's ColorChecker errors, CRI, TM-30, CCT; repeatable")
    report.add_argument("--methods", default=None, metavar="LIST",
                        help="approximate methods to compare with reference, as METHOD[:N],... with N the method's setting "
                             "(grid:10 a 10 nm grid; default: each approximate method at its scene-report setting)")
    report.add_argument("--quick", action="store_true", help="the project's report: three lamps and three methods (CI)")
    report.add_argument("-o", "--outdir", type=Path, default=Path("reports"),
                        help="output folder (default: reports; a scene's or lamp's report goes into a folder named after it)")
    _scene_changes(report)
    explore = commands.add_parser("explore", help="the live explorer: a local page with a control for every material and light key")
    explore.add_argument("scene", nargs="?", type=Path, help="scene file (.toml or .json; default: the built-in 'default' scene)")
    explore.add_argument("--scene", dest="builtin", metavar="NAME", help="explore a built-in scene (see 'scenes')")
    explore.add_argument("--port", type=int, default=5006, help="port on 127.0.0.1 (default 5006)")
    explore.add_argument("-o", "--outdir", type=Path, default=Path("out"), help="folder the page's save button writes into "
                                                                               "(default: out)")
    bench = commands.add_parser("bench", help="chart speed against accuracy for every method into reports/")
    bench.add_argument("--quick", action="store_true", help="small images and few repeats (CI)")
    bench.add_argument("-o", "--outdir", type=Path, default=Path("reports"), help="output folder (default: reports)")
    return parser


def _seconds_since_start() -> float:
    """Wall time since this process started (Linux: its start time in /proc), else since this module loaded."""
    try:
        ticks = int(Path("/proc/self/stat").read_text().rsplit(")", 1)[1].split()[19])
        return time.clock_gettime(time.CLOCK_BOOTTIME) - ticks / os.sysconf("SC_CLK_TCK")
    except (OSError, ValueError, IndexError, AttributeError):
        return time.perf_counter() - _LOADED


_LOADED = time.perf_counter()


@contextlib.contextmanager
def _cluster(args: argparse.Namespace) -> Iterator[Any]:
    """Yields the call that starts the Dask cluster of --workers or --scheduler (once, when first
    called: after the scene is read and the renderer imported, which a LocalCluster's forked workers
    inherit) and returns its client, or None without one. The cluster is closed on the way out."""
    if args.workers is not None and args.scheduler is not None:
        raise SceneError("command line", "", "give either --workers N or --scheduler ADDRESS, not both")
    if args.workers is not None:
        from .distributed import check_workers

        check_workers(args.workers)  # before the scene is read or a worker starts
    started: list[tuple[Any, Any]] = []

    def client() -> Any:
        if args.workers is None and args.scheduler is None:
            return None
        if not started:
            import logging

            from .distributed import start_cluster
            from .sweep import render_variant  # noqa: F401  (what the workers run: imported here, inherited when they fork)

            # Dask's client logs each failed reconnection; the command reports a lost cluster in one line.
            logging.getLogger("distributed").setLevel(logging.CRITICAL)
            # This process has started no threads yet: its LocalCluster's workers can be forked from it.
            started.append(start_cluster(args.workers, args.scheduler, lambda line: print(line, file=sys.stderr), fork=True))
        return started[0][0]

    try:
        yield client
    finally:
        if started:
            started[0][1]()


def _cluster_options(command: argparse.ArgumentParser) -> None:
    command.add_argument("--workers", type=int, metavar="N", help="run on a Dask LocalCluster of N worker processes")
    command.add_argument("--scheduler", metavar="ADDRESS", help="run on the Dask cluster at ADDRESS (tcp://host:8786)")


def _scene_changes(command: argparse.ArgumentParser, sweep: bool = False) -> None:
    if sweep:
        command.add_argument("--set", action="append", default=[], metavar="KEY=V1,V2,...", dest="overrides",
                             help="a swept scene value by its dotted path, e.g. materials.red.n=10,40,160; repeatable: "
                                  "every combination is rendered")
    else:
        command.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", dest="overrides",
                             help="change a scene value by its dotted path, e.g. materials.red.n=80 or "
                                  "lights.0.spectrum=illuminant:A; repeatable")
    command.add_argument("--size", metavar="WxH", help="image size, e.g. 640x360 (render.width and render.height)")
    command.add_argument("--spp", metavar="N", help="samples per pixel, a perfect square (render.samples_per_pixel)")


def _overrides(args: argparse.Namespace) -> list:  # type: ignore[type-arg]
    """The scene changes of --set, --size and --spp, each naming its flag in errors."""
    from .scene import Override

    changes = [] if args.command == "sweep" else [Override(text) for text in args.overrides]
    if args.size is not None:
        width, times, height = args.size.lower().replace("×", "x").partition("x")
        if not (times and width.strip().isdigit() and height.strip().isdigit()):
            raise SceneError(f"--size {args.size}", "", "expected WIDTHxHEIGHT in pixels, e.g. 640x360")
        changes += [Override(f"render.width={width}", f"--size {args.size}"), Override(f"render.height={height}", f"--size {args.size}")]
    if args.spp is not None:
        changes.append(Override(f"render.samples_per_pixel={args.spp}", f"--spp {args.spp}"))
    method = getattr(args, "method", None)
    if method is not None:
        changes.append(Override(f"render.method={method}", f"--method {method}"))
    formats = getattr(args, "formats", None)
    if formats is not None:
        names = [name.strip() for name in formats.split(",")]
        changes.append(Override("render.outputs=[" + ", ".join(f'"{name}"' for name in names) + "]", f"-f {formats}"))
    return changes


def _scene_path(args: argparse.Namespace, default: str | None) -> Path | None:
    """The scene file of SCENE or --scene NAME (else the built-in ``default``, or None)."""
    if args.scene is not None and args.builtin is not None:
        raise SceneError("command line", "", "give either a SCENE file or --scene NAME, not both")
    name = args.builtin or default
    path = args.scene if args.scene is not None else (builtin_scene_path(name) if name else None)
    if path is not None and path.is_dir():
        raise SceneError(str(path), "", "is a folder, not a scene file (.toml or .json)")
    if path is not None and not path.is_file():
        raise SceneError(str(path), "", "file not found")  # before the imports a render needs
    return path


def _log(line: str) -> None:
    print(line, file=sys.stderr, flush=True)


def _output_folder(folder: Path, flag: str = "-o") -> Path:
    """``folder`` if it is one or can become one: else the error, before any work."""
    for place in (folder, *folder.parents):
        if place.exists():
            if not place.is_dir():
                what = "is a file" if place == folder else f"cannot be made: {place} is a file"
                raise SceneError(str(folder), "", f"{what}, not a folder for the output ({flag})")
            if not os.access(place, os.W_OK | os.X_OK):
                raise SceneError(str(folder), "", f"cannot be written: {place} is not writable")
            return folder
    return folder


def _screenshot_path(path: Path | None) -> None:
    """A --screenshot that can be written: its folder one or able to become one, itself not a folder."""
    if path is None:
        return
    if path.is_dir():
        raise SceneError(str(path), "", "is a folder, not a PNG file for the screenshot (--screenshot)")
    _output_folder(path.parent, "--screenshot")


def _report(args: argparse.Namespace) -> int:
    path = _scene_path(args, None)
    _output_folder(args.outdir)
    asked = path is not None or args.lamp or args.methods or args.overrides or args.size or args.spp
    if not asked:
        from .report import run_report

        written = run_report(args.outdir, quick=args.quick, progress=sys.stderr.isatty())
        print(_written(written, args.outdir))
        return 0
    if path is None and not args.lamp:
        raise SceneError("command line", "", "--methods, --set, --size and --spp need a scene (SCENE or --scene NAME)")
    if path is None and (args.methods or args.overrides or args.size or args.spp):
        raise SceneError("command line", "", "a lamp's report takes no --methods, --set, --size or --spp: give a scene too")
    from .scene import load_scene
    from .scene_report import DEFAULT_METHODS, parse_lamps, parse_methods, run_scene_report

    methods = parse_methods(args.methods or DEFAULT_METHODS)
    parse_lamps(args.lamp)  # every bad input fails before any render
    scene = load_scene(path, _overrides(args)) if path is not None else None
    subject = path.stem if path is not None else "lamps"
    outdir = args.outdir / subject
    _Activity.now = f"reporting on {subject}"
    written = run_scene_report(outdir, scene, subject, args.lamp, methods, progress=sys.stderr.isatty())
    print(_written(written, outdir))
    return 0


def _written(written: list[Path], folder: Path) -> str:
    """``wrote N files into FOLDER: a.md, b.html and K charts (PNG)``: every file counted, the documents named."""
    documents = [p.name for p in written if p.suffix != ".png"]
    charts = len(written) - len(documents)
    listed = ", ".join(documents) + (f" and {charts} chart{'s' * (charts != 1)} (PNG)" if charts else "")
    return f"wrote {len(written)} file{'s' * (len(written) != 1)} into {folder}: {listed}"


def _sweep(args: argparse.Namespace) -> int:
    path = _scene_path(args, "default")
    assert path is not None
    with contextlib.ExitStack() as afterwards, _cluster(args) as starting:
        from .sweep import MAX_VARIANTS, parse_axes, plan_sweep, remove_temporaries, render_plan

        outdir = _output_folder(args.outdir if args.outdir is not None else Path("sweep") / path.stem)
        progress = not args.quiet and sys.stderr.isatty()
        _Activity.now = f"checking the variants of {path}"
        # Every variant counted, then checked, before the cluster starts or a file is written.
        plan = plan_sweep(path, parse_axes(args.overrides), outdir, _overrides(args), progress=progress,
                          most=MAX_VARIANTS if args.max_variants is None else args.max_variants,
                          log=None if args.quiet else _log)
        afterwards.callback(remove_temporaries, plan)  # once the cluster has closed, also when interrupted
        client = starting()
        _Activity.now = f"sweeping {path} into {outdir}"
        print(plan.describe(), file=sys.stderr, flush=True)
        summary = render_plan(plan, client, progress)
    print(f"sweep of {path.stem}: {len(summary.rows)} variants — {summary.rendered} rendered{summary.because}, {summary.skipped} "
          f"already complete, {summary.failed} failed, {summary.retries} retried after a lost worker; {summary.seconds:.2f} s → "
          f"{summary.csv}, {summary.contact_sheet}")
    return 1 if summary.failed else 0


def _render(args: argparse.Namespace) -> int:
    path = _scene_path(args, "default")
    assert path is not None
    _output_folder(args.outdir)
    with _cluster(args) as starting:
        return _render_scene(args, path, starting)


def _compile_notice(numba_event: Any) -> Any:
    """A numba listener that says once, as the first kernel starts compiling, that this wait is a first run's."""
    from tqdm import tqdm

    class CompileNotice(numba_event.Listener):  # type: ignore[misc]
        told = False

        def on_start(self, event: Any) -> None:
            if self.told:
                return
            self.told = True
            module = getattr(getattr(event.data.get("dispatcher"), "py_func", None), "__module__", "")
            what = ("the recursive kernel (first run only: this takes minutes; later runs load it from the numba cache)"
                    if module.endswith(".transport") else
                    "the path tracer (first run only: about a minute; later runs load it from the numba cache)"
                    if module.endswith("._kernels.path") else
                    "the kernels (first run only; later runs load them from the numba cache)")
            tqdm.write(f"compiling {what}", file=sys.stderr)

        def on_end(self, event: Any) -> None:
            pass

    return CompileNotice()


def _render_scene(args: argparse.Namespace, path: Path, starting: Any) -> int:
    from numba.core import event as numba_event

    from .scene import load_scene

    start_up = _seconds_since_start()  # interpreter, imports and argument parsing
    changes = _overrides(args)
    tick = time.perf_counter()
    scene = load_scene(path, changes)
    loading = time.perf_counter() - tick  # parsing it, reading its meshes (VTK's import included) and spectra
    settings = scene.render
    _Activity.now = f"rendering {path}"
    progress = not args.quiet and sys.stderr.isatty()
    compiled: list[float] = []
    started = time.perf_counter()
    with contextlib.ExitStack() as stack:
        client = starting()
        cluster_start = {"cluster start": time.perf_counter() - started} if client is not None else {}
        stack.enter_context(numba_event.install_timer("numba:compile", compiled.append))
        if progress:
            stack.enter_context(numba_event.install_listener("numba:compile", _compile_notice(numba_event)))
        if settings.outputs == ("zarr",):
            return _stream_to_zarr(args, path, scene, changes, client, progress, start_up + loading, started, compiled,
                                   cluster_start)
        if client is not None:
            from .distributed import render_distributed

            result = render_distributed(scene, client, progress=progress)
        else:
            from .pipeline import render

            result = render(scene, progress=progress)
        result.seconds.update(cluster_start)
    elapsed = time.perf_counter() - started

    def writing(target: Path) -> None:
        _Activity.now = f"writing {target}"

    from .output import write_outputs

    compiled_for_files: list[float] = []
    with numba_event.install_timer("numba:compile", compiled_for_files.append):
        written = write_outputs(args.outdir, path.stem, result, settings, writing)
        if "zarr" in settings.outputs:
            from .cube import write_zarr

            target = args.outdir / f"{path.stem}.zarr"
            writing(target)
            tick = time.perf_counter()
            write_zarr(target, result, scene, [change.setting for change in changes])
            written[target] = time.perf_counter() - tick
    files = {str(target): seconds for target, seconds in written.items()}
    total = _seconds_since_start()
    print(f"{path.stem}: {result.method} ({result.reason}), {result.xyz.shape[1]}×{result.xyz.shape[0]}, "
          f"{result.n_wavelengths} wavelengths; "
          f"{_summary(total, start_up, loading, elapsed, sum(compiled), result.seconds, files, sum(compiled_for_files))}")
    return 0


def _stream_to_zarr(args: argparse.Namespace, path: Path, scene: Any, changes: list, client: Any, progress: bool,  # type: ignore[type-arg]
                    start_up: float, started: float, compiled: list[float], cluster_start: dict[str, float]) -> int:
    """``-f zarr`` alone: the cube is written band by band as it is rendered, never whole in memory."""
    tick = time.perf_counter()
    from .distributed import stream_to_zarr

    cluster_start["imports"] = time.perf_counter() - tick  # dask, xarray, zarr
    target = args.outdir / f"{path.stem}.zarr"
    _Activity.now = f"rendering {path} into {target}"
    streamed = stream_to_zarr(scene, target, client, progress, [change.setting for change in changes])
    elapsed = time.perf_counter() - started
    total = _seconds_since_start()
    split = ", ".join(f"{stage} {seconds:.2f} s" for stage, seconds in (cluster_start | streamed.seconds).items())
    settings = scene.render
    print(f"{path.stem}: {streamed.method} ({streamed.reason}), {settings.width}×{settings.height}, {streamed.n_wavelengths} "
          f"wavelengths, streamed in bands of {streamed.rows} rows; {total:.2f} s: start-up {start_up:.2f} s, render and zarr "
          f"{elapsed:.2f} s (numba compile {sum(compiled):.2f} s; {split}), other {total - start_up - elapsed:.2f} s → {target}")
    return 0


def _summary(total: float, start_up: float, loading: float, rendering: float, compiling: float, stages: dict[str, float],
             files: dict[str, float], compiling_for_files: float = 0.0) -> str:
    """``T s: start-up …, scene file …, render … (numba compile …; stages …), files … (numba compile …; each, with
    its colour conversion), other …`` — the parts add up to the wall time T the user waited."""
    writing = sum(files.values())
    split = ", ".join(f"{stage} {seconds:.2f} s" for stage, seconds in stages.items())
    each = ", ".join(f"{Path(name).name} {seconds:.2f} s" for name, seconds in files.items())
    other = total - start_up - loading - rendering - writing
    return (f"{total:.2f} s: start-up {start_up:.2f} s, scene file {loading:.2f} s, render {rendering:.2f} s "
            f"(numba compile {compiling:.2f} s; {split}), "
            f"files {writing:.2f} s (numba compile {compiling_for_files:.2f} s; {each}), other {other:.2f} s → {', '.join(files)}")


def _validate(args: argparse.Namespace) -> int:
    _output_folder(args.outdir)
    from tqdm import tqdm

    from .validation import CHECKS, run_all, write_json, write_report

    with tqdm(total=len(CHECKS), desc="validating", unit="check", disable=not sys.stderr.isatty(), leave=False) as bar:
        begun: list[str] = []

        def announce(name: str) -> None:  # called as each check begins: the one before it is done
            bar.update(len(begun) > 0)
            begun.append(name)
            bar.set_description(name)

        results = run_all(quick=args.quick, progress=announce)
        bar.update(1)
    width = max(len(r.name) for r in results)
    print(f"{'property':<{width}}  {'measured':>10}  {'tolerance':>9}  result  seconds")
    for r in results:
        verdict = "skipped" if r.passed is None else ("pass" if r.passed else "FAIL")
        measured = "—" if r.measured is None else f"{r.measured:.3g}"
        print(f"{r.name:<{width}}  {measured:>10}  {r.tolerance:>9.3g}  {verdict:<6}  {r.seconds:7.2f}")
    report = write_report(results, args.outdir / "validation.md", args.quick)
    if args.json is not None:
        write_json(results, args.json)
    failed = [r.name for r in results if r.passed is False]
    print(f"{len(results) - len(failed)} passed, {len(failed)} failed → {report}")
    return 1 if failed else 0


def _explore(args: argparse.Namespace) -> int:
    path = _scene_path(args, "default")
    assert path is not None
    if not 1 <= args.port <= 65535:
        raise SceneError(f"--port {args.port}", "", "expected a port number in 1–65535")
    _output_folder(args.outdir)
    from .explore_page import start_server

    _Activity.now = f"starting the explorer of {path}"
    server = start_server(path, args.port, args.outdir)
    print(f"exploring {path} at {server.url} (127.0.0.1 only; Ctrl-C stops)", flush=True)
    try:
        while True:
            time.sleep(3600.0)
    except _Interrupted as interruption:
        server.stop()
        print(f"explorer stopped ({signal.Signals(interruption.signum).name})", flush=True)
        return 0


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    handled = (signal.SIGINT, signal.SIGTERM)
    in_main_thread = threading.current_thread() is threading.main_thread()
    previous = {number: signal.signal(number, _interrupt) for number in handled} if in_main_thread else {}
    try:
        return _command(args)
    except _Interrupted as interruption:
        name = signal.Signals(interruption.signum).name
        print(f"spectral-phong: interrupted by {name} while {_Activity.now}; no partial file left", file=sys.stderr)
        return 128 + interruption.signum
    finally:
        for number, handler in previous.items():
            signal.signal(number, handler)


def _command(args: argparse.Namespace) -> int:
    try:
        if args.command == "scenes":
            for name in builtin_scene_names():
                print(f"{name}\t{builtin_scene_path(name)}")
            return 0
        if args.command == "view":
            from .scene import load_scene
            from .view import view_scene

            _screenshot_path(args.screenshot)
            written = view_scene(load_scene(args.scene, _overrides(args)), args.screenshot)
            if written:
                print(f"wrote {written}")
            return 0
        if args.command == "lobe":
            if not (0.0 <= args.theta <= 90.0) or not (args.n >= 0.0):
                raise SceneError("command line", "--theta/--n", f"expected 0 ≤ θ ≤ 90 and n ≥ 0, got θ={args.theta}, n={args.n}")
            from .view import draw_lobe

            _screenshot_path(args.screenshot)
            written = draw_lobe(args.n, args.theta, args.ior, args.screenshot)
            if written:
                print(f"wrote {written}")
            return 0
        if args.command == "validate":
            return _validate(args)
        if args.command == "report":
            return _report(args)
        if args.command == "sweep":
            return _sweep(args)
        if args.command == "explore":
            return _explore(args)
        if args.command == "bench":
            from .bench import run_benchmark

            report = run_benchmark(args.outdir, quick=args.quick, progress=sys.stderr.isatty())
            print(f"wrote {report} and {report.with_name('benchmark_pareto.png')}")
            return 0
        return _render(args)
    except InputError as error:
        print(f"spectral-phong: error: {error}", file=sys.stderr)
        return _EXIT_BAD_INPUT
    except RuntimeError as error:
        from .sweep import SweepLost

        if not isinstance(error, SweepLost):
            raise
        print(f"spectral-phong: error: {error}", file=sys.stderr)
        return 1
    except OSError as error:
        print(f"spectral-phong: error: cannot write output: {error}", file=sys.stderr)
        return 1


def run() -> None:
    """The ``spectral-phong`` program: main(), then exit without the interpreter's teardown.

    Every file is written and renamed and the output flushed by then; tearing down the modules
    of colour-science, matplotlib and numba would add time after the summary line's total.
    """
    code = main()
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)


if __name__ == "__main__":
    run()
