"""The explorer's page: a Bokeh server on 127.0.0.1 whose documents show an ``Explorer`` (docs/explorer.md).

Bokeh serves its own JavaScript from the installed package, so the page needs no network. Each browser tab is
one document with its own Explorer and render thread (``LatestOnly``); a render's image reaches the page
through ``add_next_tick_callback``, the one way a thread may change a Bokeh document.
"""

from __future__ import annotations

import asyncio
import socket
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np

from .explore import Control, Explorer, LatestOnly, PixelSpectra, render_progressively
from .output import png_pixels
from .pipeline import RenderResult
from .scenes import builtin_scene_path
from .schema import InputError

__all__ = ["PRESETS", "ExplorerServer", "start_server"]

# The lecture's figures: label → built-in scene.
PRESETS = {
    "n × k_s sphere grid": "default",
    "Lambertian vs Lambertian + ambient": "lambert_ambient",
    "gold vs plastic highlights": "materials",
    "glass, mirrors, a prism": "glass",
}
_SHOWN_SIDE = 512  # CSS pixels of the image's longer side on the page
_ERROR_STYLE = "color:#b00020"


def _rgba(pixels: np.ndarray) -> np.ndarray:
    """(H, W) uint32 RGBA of (H, W, 3) uint8 pixels, bottom row first (Bokeh's images start at y = 0)."""
    height, width, _ = pixels.shape
    rgba = np.empty((height, width, 4), dtype=np.uint8)
    rgba[..., :3], rgba[..., 3] = pixels[::-1], 255
    return rgba.view(np.uint32).reshape(height, width)


def _delta_e_pixels(delta_e: np.ndarray) -> np.ndarray:
    """ΔE2000 as magma colours over [0, max(1, largest)] (uint8, (H, W, 3))."""
    from matplotlib import colormaps

    scale = max(1.0, float(delta_e.max()))
    return (colormaps["magma"](np.clip(delta_e / scale, 0.0, 1.0))[..., :3] * 255.0).round().astype(np.uint8)


def _summary(result: RenderResult, scene: Any, stage: str, seconds: float) -> str:
    """The method and why, its error bound (exact where the registry says so; auto's reason has its measured bound), the
    size, the wavelengths and the time from the change."""
    from .methods import METHODS

    height, width = result.xyz.shape[:2]
    exact = METHODS[result.method].exact_on(scene)
    bound = "" if not exact or "ΔE2000 ≤" in result.reason else f"; {exact}" if exact.startswith("exact") else f"; exact ({exact})"
    return (f"<b>{result.method}</b> ({result.reason}){bound}; {width}×{height}, {result.n_wavelengths} wavelengths; "
            f"{stage} in {seconds * 1000.0:.0f} ms")


@dataclass
class _Frame:
    """What the page shows: the serial number of its image, and the last full render with the scene it is of."""

    serial: int = 0
    result: RenderResult | None = None
    scene_of: tuple[str, tuple[str, ...]] = ("", ())  # (scene file, settings)


_first_recursive_render = [True]  # a recursive scene's first render in this process may compile its kernel


class _Page:
    """One browser tab: the widgets, the Explorer they change and the render thread.

    Widgets are made once per scene key and control type and reconfigured when shown again (a new widget per
    change would pile up in the browser's document). Every callback of a widget runs on the server's IOLoop, as
    do ``_show`` and ``_show_message``, which drop what belongs to a change that a later one has overtaken.
    """

    def __init__(self, document: Any, path: Path, outdir: Path, on_close: Callable[[_Page], None]) -> None:
        from bokeh.models import Button, CheckboxGroup, ColumnDataSource, Div, Select, TextInput

        self.document, self.outdir, self.on_close = document, outdir, on_close
        self.explorer = Explorer(path)
        self.worker = LatestOnly()
        self.frame = _Frame()
        self.asked = 0  # the number of the latest change: what _show accepts
        self.widgets: dict[tuple[str, str], Any] = {}
        self.shown: dict[str, Control] = {}  # widget name → its control, for the widgets on the page
        self._syncing = False
        self.image = ColumnDataSource({"image": [], "dw": [], "dh": [], "stage": [], "serial": []}, name="image")
        self.spectra = {name: ColumnDataSource({"x": [], "y": []}, name=f"spectrum:{name}")
                        for name in ("radiance", "light", "reflectance", "fresnel")}
        self.message = Div(text="", name="message", styles={"color": "#b00020"})
        self.summary = Div(text="loading…", name="summary", width=_SHOWN_SIDE)
        self.pixel = Div(text="click a pixel to plot its spectrum", name="pixel", width=420)
        self.saved = Div(text="", name="saved")
        presets = [(str(path), path.stem)] if path.resolve() not in {builtin_scene_path(s).resolve() for s in PRESETS.values()} else []
        presets += [(str(builtin_scene_path(scene)), label) for label, scene in PRESETS.items()]
        self.preset = Select(title="scene", value=str(path), options=presets, name="preset")
        self.preset.on_change("value", self._guarded(lambda new: self._load(Path(new))))
        self.group = Select(title="edit", name="group")
        self.group.on_change("value", self._guarded(lambda new: self._show_controls()))
        self.size = Select(title="image size (longer side)", name="size")
        self.size.on_change("value", self._guarded(lambda new: self._changed(self.explorer.resize(int(new)))))
        self.delta_toggle = CheckboxGroup(labels=["ΔE2000 map: rgb against the spectral render"], active=[], name="delta_e")
        self.delta_toggle.on_change("active", self._guarded(lambda new: self._render()))
        self.setting = TextInput(title="set KEY=VALUE (as --set)", name="setting")
        self.setting.on_change("value", self._guarded(lambda new: new.strip() and self._changed(self.explorer.apply(new.strip()))))
        self.save = Button(label="save scene (TOML), PNG and EXR", name="save")
        self.save.on_click(self._save)
        self.figure, self.spectrum_plot = self._figures()
        self.layout = self._layout()
        document.add_root(self.layout)
        document.title = "spectral-phong explore"
        document.on_session_destroyed(lambda context: self.close(wait=False))
        self._load(path)

    def close(self, wait: bool = True) -> None:
        self.worker.close(wait)
        self.on_close(self)

    def _guarded(self, callback: Callable[[Any], Any]) -> Callable[[str, Any, Any], None]:
        """A widget callback that does nothing while the page itself sets widgets (``_syncing``)."""
        def changed(attr: str, old: Any, new: Any) -> None:
            if not self._syncing:
                callback(new)

        return changed

    # ----------------------------------------------------------- layout ---

    def _figures(self) -> tuple[Any, Any]:
        from bokeh.events import Tap
        from bokeh.plotting import figure

        picture = figure(tools="tap", toolbar_location=None, match_aspect=True, name="picture", x_range=(0, 1), y_range=(0, 1))
        picture.image_rgba(image="image", x=0, y=0, dw="dw", dh="dh", source=self.image)
        picture.axis.visible = False
        picture.grid.visible = False
        picture.on_event(Tap, self._tapped)
        spectrum = figure(width=420, height=360, toolbar_location=None, x_axis_label="wavelength (nm)",
                          y_axis_label="relative value", name="spectrum", x_range=(380, 780), y_range=(0, 1.05))
        colours = {"radiance": "#000000", "light": "#e69f00", "reflectance": "#d55e00", "fresnel": "#0072b2"}
        labels = {"radiance": "pixel radiance (reference)", "light": "light (peak 1)", "reflectance": "O_d (peak 1)",
                  "fresnel": "F(θ, λ)"}
        for name, source in self.spectra.items():
            spectrum.line("x", "y", source=source, color=colours[name], line_width=2, legend_label=labels[name])
        legend = spectrum.legend[0]
        legend.label_text_font_size = "9pt"
        legend.ncols = 2
        spectrum.add_layout(legend, "below")
        return picture, spectrum

    def _layout(self) -> Any:
        from bokeh.layouts import column, row

        self.controls = column(name="controls", width=300)
        self.render_controls = column(name="render controls", width=300)
        side = column(self.preset, self.render_controls, self.size, self.group, self.controls, self.setting, self.message, width=320)
        middle = column(self.figure, self.summary, self.delta_toggle, self.save, self.saved)
        return row(side, middle, column(self.spectrum_plot, self.pixel))

    def _load(self, path: Path) -> None:
        try:
            explorer = Explorer(path)
        except InputError as error:
            self.message.text = str(error)
            return
        self.explorer, self.message.text, self.frame.result = explorer, "", None
        groups = explorer.groups()
        self._syncing = True
        try:
            self.preset.value = str(path)
            self.group.options = list(groups.items())
            self.group.value = next(iter(groups))
        finally:
            self._syncing = False
        self._show_controls()
        self._render()

    def _show_controls(self) -> None:
        """Show the chosen group's controls and the render's, each widget set to the scene's value."""
        explorer = self.explorer
        group_controls, render_controls = explorer.controls(self.group.value), explorer.controls("render")
        self.shown = {self._name(c): c for c in [*group_controls, *render_controls]}
        self._syncing = True
        try:
            self.controls.children = [self._widget(c) for c in group_controls]
            self.render_controls.children = [self._widget(c) for c in render_controls]
            self.size.options = [str(s) for s in explorer.sizes()]
            self.size.value = str(max(explorer.scene.render.width, explorer.scene.render.height))
        finally:
            self._syncing = False

    @staticmethod
    def _name(control: Control) -> str:
        return f"{control.key}:temperature" if control.widget == "temperature" else control.key

    def _widget(self, control: Control) -> Any:
        """The widget of ``control``'s key and type (made on first use), set to its range and value; call while syncing."""
        from bokeh.models import CheckboxGroup, Select, Slider

        name = self._name(control)
        kind = "slider" if control.widget == "temperature" else control.widget
        widget = self.widgets.get((name, kind))
        if widget is None:
            if kind == "slider":
                widget = Slider(start=control.low, end=control.high, step=control.step, value=control.value, title=control.label,
                                name=name, width=280)
            elif kind == "choice":
                widget = Select(title=control.label, value=control.value, options=list(control.choices), name=name, width=280)
            else:
                widget = CheckboxGroup(labels=[control.label], active=[], name=name)
            attribute = "active" if kind == "toggle" else "value"
            widget.on_change(attribute, partial(self._moved, name))
            self.widgets[(name, kind)] = widget
        if kind == "slider":
            widget.update(start=control.low, end=control.high, step=control.step, value=control.value, title=control.label)
        elif kind == "choice":
            widget.update(options=list(control.choices), value=control.value, title=control.label)
        else:
            widget.update(labels=[control.label], active=[0] if control.value else [])
        if control.help and "description" in widget.properties():  # the inputs' help icon (sliders have none)
            widget.description = control.help
        return widget

    # ---------------------------------------------------------- changes ---

    def _moved(self, name: str, attr: str, old: Any, new: Any) -> None:
        control = self.shown.get(name)
        if self._syncing or control is None:
            return
        written = control.written(bool(new) if control.widget == "toggle" else new)
        temperature = self.widgets.get((f"{control.key}:temperature", "slider"))
        if control.widget == "choice" and isinstance(written, str) and written.startswith("blackbody:") and temperature:
            written = f"blackbody:{float(temperature.value):g}"  # the list's blackbody at the slider's temperature
        method = self.explorer.scene.render.method
        message = self.explorer.change(control.key, written)
        # The other widgets follow only where they can have moved: a refusal (this one back), a spectrum's list and
        # temperature, the live method handed to auto or back.
        in_step = not message and temperature is None and self.explorer.scene.render.method == method
        self._changed(message, resync=not in_step)

    def _changed(self, message: str | None, resync: bool = True) -> None:
        """After a change: its refusal shown (the widgets back at the scene's values), or a render."""
        self.message.text = message or ""
        if resync:
            self._show_controls()
        if not message:
            self._render()

    # ---------------------------------------------------------- renders ---

    def _render(self) -> None:
        explorer = self.explorer
        scene, preview = explorer.scene, explorer.preview_scene()
        scene_of = (str(explorer.path), tuple(explorer.settings))
        with_delta_e = bool(self.delta_toggle.active)
        self.asked += 1
        number, asked = self.asked, time.perf_counter()
        size = (scene.render.width, scene.render.height)

        def job(overtaken: Callable[[], bool]) -> None:
            try:
                small = render_progressively(preview, overtaken)
                if small is None:
                    return
                self._publish(small, "preview", asked, number, size, scene_of, None)
                full = render_progressively(scene, overtaken, partial(self._progress, number, scene.render.height, asked))
                if full is None:
                    return
                delta_e = None
                if with_delta_e:
                    spectral = full if full.method != "rgb" else render_progressively(
                        replace(scene, render=replace(scene.render, method="reference")), overtaken)
                    delta_e = None if spectral is None else explorer.delta_e_map(spectral.xyz, scene, overtaken)
                    if delta_e is None:
                        return
                if scene.recursive:
                    _first_recursive_render[0] = False
                self._publish(full, "full", asked, number, size, scene_of, delta_e)
            except InputError as error:
                self.document.add_next_tick_callback(partial(self._show_message, number, str(error)))
            except Exception as error:  # noqa: BLE001  (one line in the page; the server serves the next change)
                self.document.add_next_tick_callback(partial(self._show_message, number,
                                                             f"render failed: {type(error).__name__}: {error}"))

        compiling = " (a first render of a recursive scene compiles its kernel: minutes)" if (
            scene.recursive and _first_recursive_render[0]) else ""
        self.summary.text = "rendering…" + compiling
        self.worker.submit(job)

    def _progress(self, number: int, height: int, asked: float, rows: int, xyz: np.ndarray) -> None:
        if rows < height:
            self.document.add_next_tick_callback(partial(self._show_progress, number, rows, height, time.perf_counter() - asked))

    def _show_progress(self, number: int, rows: int, height: int, seconds: float) -> None:
        if number == self.asked:
            self.summary.text = f"rendering… {rows} of {height} rows ({100 * rows / height:.0f} %, {seconds:.1f} s)"

    def _show_message(self, number: int, message: str) -> None:
        if number == self.asked:
            self.message.text = message
            self.summary.text = "no image: the render was refused (above)"

    def _publish(self, result: RenderResult, stage: str, asked: float, number: int, size: tuple[int, int],
                 scene_of: tuple[str, tuple[str, ...]], delta_e: np.ndarray | None) -> None:
        pixels = _delta_e_pixels(delta_e) if delta_e is not None else png_pixels(result)  # as the PNG holds them
        seconds = time.perf_counter() - asked
        self.document.add_next_tick_callback(partial(self._show, number, _rgba(pixels), result, stage, seconds, size, scene_of,
                                                     delta_e))

    def _show(self, number: int, image: np.ndarray, result: RenderResult, stage: str, seconds: float, size: tuple[int, int],
              scene_of: tuple[str, tuple[str, ...]], delta_e: np.ndarray | None) -> None:
        if number != self.asked:  # a later change has been made: its render will show
            return
        frame = self.frame
        frame.serial += 1
        if stage == "full":
            frame.result, frame.scene_of = result, scene_of
        width, height = size  # the render's image, the preview stretched over it
        self.image.data = {"image": [image], "dw": [width], "dh": [height], "stage": [stage], "serial": [frame.serial]}
        self.figure.x_range.end, self.figure.y_range.end = width, height
        scale = _SHOWN_SIDE / max(width, height)
        self.figure.frame_width, self.figure.frame_height = round(width * scale), round(height * scale)
        text = _summary(result, self.explorer.scene, stage, seconds)
        if self.explorer.live_method and self.explorer.scene.render.method == self.explorer.live_method:
            text += f"; {self.explorer.live_method} set by the explorer: exact on this scene (auto would probe on every change)"
        if delta_e is not None:
            text += f"; showing ΔE2000 of rgb: largest {float(delta_e.max()):.3g}, mean {float(delta_e.mean()):.3g} (magma, 0 to " \
                    f"{max(1.0, float(delta_e.max())):.3g})"
        self.summary.text = text

    # ----------------------------------------------------- looking closer ---

    def _tapped(self, event: Any) -> None:
        settings = self.explorer.scene.render
        if event.x is None or event.y is None:
            return
        column, row = int(np.floor(event.x)), settings.height - 1 - int(np.floor(event.y))
        try:
            spectra = self.explorer.pixel_spectra(row, column)
        except IndexError:
            return
        except InputError as error:
            self.message.text = str(error)
            return
        self._plot(spectra)

    def _plot(self, spectra: PixelSpectra) -> None:
        peak = float(spectra.radiance.max()) if spectra.radiance.size else 0.0
        curves = {"radiance": spectra.radiance / peak if peak > 0 else spectra.radiance, "light": spectra.light,
                  "reflectance": spectra.reflectance, "fresnel": spectra.fresnel}
        for name, values in curves.items():
            self.spectra[name].data = {"x": list(spectra.wavelengths) if values is not None else [],
                                       "y": list(values) if values is not None else []}
        angle = f", θ = {spectra.theta_deg:.1f}° to the first light" if spectra.theta_deg is not None else ""
        self.pixel.text = (f"pixel (row {spectra.row}, column {spectra.column}): {spectra.material}{angle}; radiance shown over its "
                           f"peak {peak:.3g} (relative: the white diffuser's Y = 1)")

    def _save(self) -> None:
        frame, explorer = self.frame, self.explorer
        current = (str(explorer.path), tuple(explorer.settings))
        try:
            result = frame.result if frame.result is not None and frame.scene_of == current else render_progressively(explorer.scene)
            written = explorer.save(self.outdir, result)
        except InputError as error:
            self.saved.text = f"<span style='{_ERROR_STYLE}'>{error}</span>"
            return
        except OSError as error:
            self.saved.text = f"<span style='{_ERROR_STYLE}'>cannot write: {error}</span>"
            return
        self.saved.text = "wrote " + ", ".join(str(p) for p in written)


@dataclass
class ExplorerServer:
    """A running explorer: its address, ``stop()``, and ``pages`` the open tabs."""

    url: str
    stop: Callable[[], None]
    pages: list[_Page]


def _check_port(port: int) -> None:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as probe:
        probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)  # as the server's own socket: a port in TIME_WAIT is free
        try:
            probe.bind(("127.0.0.1", port))
        except OSError as error:
            raise InputError(f"--port {port}: cannot listen on 127.0.0.1:{port} ({error.strerror}); give another --port") from None


def start_server(path: Path, port: int, outdir: Path) -> ExplorerServer:
    """Serve the explorer of the scene ``path`` on 127.0.0.1:``port`` from a thread of its own; saves go to ``outdir``."""
    from bokeh.application import Application
    from bokeh.application.handlers.function import FunctionHandler
    from bokeh.server.server import Server
    from bokeh.settings import settings
    from tornado.ioloop import IOLoop

    settings.resources.set_value("server")  # Bokeh's JavaScript from this server, whatever BOKEH_RESOURCES says: no CDN
    Explorer(path)  # a bad scene fails here, before the server starts
    _check_port(port)
    pages: list[_Page] = []
    started = threading.Event()
    running: dict[str, Any] = {}

    def document(doc: Any) -> None:
        pages.append(_Page(doc, path, outdir, lambda page: page in pages and pages.remove(page)))

    def serve() -> None:
        asyncio.set_event_loop(asyncio.new_event_loop())
        try:
            server = Server({"/": Application(FunctionHandler(document))}, io_loop=IOLoop.current(), address="127.0.0.1",
                            port=port, allow_websocket_origin=[f"127.0.0.1:{port}", f"localhost:{port}"])
            server.start()
        except BaseException as error:  # noqa: BLE001  (told to the caller, which is waiting)
            running["error"] = error
            started.set()
            return
        running["server"] = server
        started.set()
        server.io_loop.start()
        server.io_loop.close(all_fds=True)

    thread = threading.Thread(target=serve, name="explorer-server", daemon=True)
    thread.start()
    started.wait()
    if "error" in running:
        raise running["error"]
    server = running["server"]

    def stop() -> None:
        def halt() -> None:
            server.stop()
            server.io_loop.stop()

        server.io_loop.add_callback(halt)
        thread.join(timeout=10.0)
        for page in list(pages):
            page.close()

    return ExplorerServer(f"http://127.0.0.1:{port}/", stop, pages)
