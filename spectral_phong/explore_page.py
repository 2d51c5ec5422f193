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
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np

from .explore import Control, Explorer, LatestOnly, PixelSpectra, render_progressively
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
_RENDERS_KEPT = 1000


def _rgba(srgb_pixels: np.ndarray) -> np.ndarray:
    """(H, W) uint32 RGBA of (H, W, 3) uint8 pixels, bottom row first (Bokeh's images start at y = 0)."""
    height, width, _ = srgb_pixels.shape
    rgba = np.empty((height, width, 4), dtype=np.uint8)
    rgba[..., :3], rgba[..., 3] = srgb_pixels[::-1], 255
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
    """What the page shows: the serial number of its image, and the last full render with the changes it is of."""

    serial: int = 0
    result: RenderResult | None = None
    settings: tuple[str, ...] = ()
    delta_e: np.ndarray | None = None


class _Page:
    """One browser tab: the widgets, the Explorer they change and the render thread."""

    def __init__(self, document: Any, path: Path, outdir: Path, on_render: Callable[[str, float], None],
                 on_close: Callable[[_Page], None]) -> None:
        from bokeh.models import Button, CheckboxGroup, ColumnDataSource, Div, Select, TextInput

        self.document, self.outdir, self.on_render, self.on_close = document, outdir, on_render, on_close
        self.explorer = Explorer(path)
        self.worker = LatestOnly()
        self.frame = _Frame()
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
        self.preset.on_change("value", lambda attr, old, new: self._load(Path(new)))
        self.group = Select(title="edit", name="group")
        self.group.on_change("value", lambda attr, old, new: self._show_controls())
        self.size = Select(title="image size (longer side)", name="size")
        self.size.on_change("value", lambda attr, old, new: self._changed(lambda: self.explorer.resize(int(new))))
        self.delta_toggle = CheckboxGroup(labels=["ΔE2000 map: rgb against the spectral render"], active=[], name="delta_e")
        self.delta_toggle.on_change("active", lambda attr, old, new: self._render())
        self.setting = TextInput(title="set KEY=VALUE (as --set)", name="setting")
        self.setting.on_change("value", lambda attr, old, new: new and self._changed(lambda: self.explorer.apply(new.strip())))
        self.save = Button(label="save scene (TOML), PNG and EXR", name="save")
        self.save.on_click(self._save)
        self.controls: Any = None
        self.render_controls: Any = None
        self._syncing = False
        self.figure, self.spectrum_plot = self._figures()
        self.layout = self._layout()
        document.add_root(self.layout)
        document.title = "spectral-phong explore"
        document.on_session_destroyed(lambda context: self.close())
        self._load(path)

    def close(self) -> None:
        self.worker.close()
        self.on_close(self)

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
        self.explorer, self.message.text = explorer, ""
        self.preset.value = str(path)
        groups = explorer.groups()
        self.group.options = list(groups.items())
        self.group.value = next(iter(groups))
        self._show_controls()
        self._render()

    def _show_controls(self) -> None:
        self.controls.children = [self._widget(c) for c in self.explorer.controls(self.group.value)]
        self.render_controls.children = [self._widget(c) for c in self.explorer.controls("render")]
        settings = self.explorer.scene.render
        sizes = self.explorer.sizes()
        self.size.options = [str(s) for s in sizes]
        self.size.value = str(max(settings.width, settings.height))

    def _widget(self, control: Control) -> Any:
        from bokeh.models import CheckboxGroup, Select, Slider

        name = f"{control.key}:temperature" if control.widget == "temperature" else control.key
        if control.widget in ("slider", "temperature"):
            widget = Slider(start=control.low, end=control.high, step=control.step, value=control.value, title=control.label,
                            name=name, width=280)
            widget.on_change("value", partial(self._moved, control, widget, "value"))
        elif control.widget == "choice":
            widget = Select(title=control.label, value=control.value, options=list(control.choices), name=name, width=280)
            widget.on_change("value", partial(self._moved, control, widget, "value"))
        else:
            widget = CheckboxGroup(labels=[control.label], active=[0] if control.value else [], name=name)
            widget.on_change("active", partial(self._moved, control, widget, "active"))
        if control.help and "description" in widget.properties():  # the inputs' help icon (sliders have none)
            widget.description = control.help
        return widget

    # ---------------------------------------------------------- changes ---

    def _moved(self, control: Control, widget: Any, attribute: str, attr: str, old: Any, new: Any) -> None:
        if self._syncing:
            return
        shown = bool(new) if attribute == "active" else new
        message = self.explorer.change(control.key, control.written(shown))
        self.message.text = message or ""
        self._sync_widgets()  # a refused value goes back to the scene's; a spectrum's list and temperature agree
        if not message:
            self._render()

    def _sync_widgets(self) -> None:
        """Set every shown widget to the scene's current value, without their callbacks."""
        current = {c.key + (":temperature" if c.widget == "temperature" else ""): c
                   for c in [*self.explorer.controls(self.group.value), *self.explorer.controls("render")]}
        self._syncing = True
        try:
            for widget in [*self.controls.children, *self.render_controls.children]:
                control = current.get(widget.name)
                if control is None:
                    continue
                if control.widget == "toggle":
                    widget.active = [0] if control.value else []
                elif widget.value != control.value:
                    widget.value = control.value
        finally:
            self._syncing = False

    def _changed(self, change: Callable[[], str | None]) -> None:
        message = change()
        self.message.text = message or ""
        if not message:
            self._show_controls()
            self._render()

    # ---------------------------------------------------------- renders ---

    def _render(self) -> None:
        explorer = self.explorer
        scene, preview, settings = explorer.scene, explorer.preview_scene(), tuple(explorer.settings)
        with_delta_e = bool(self.delta_toggle.active)
        asked = time.perf_counter()

        def job(overtaken: Callable[[], bool]) -> None:
            small = render_progressively(preview, overtaken)
            if small is None:
                return
            self._publish(small, "preview", asked, settings, None)
            showing = partial(self._progress, scene.render.height, asked)
            full = render_progressively(scene, overtaken, showing, spectral=False)
            if full is None:
                return
            delta_e = None
            if with_delta_e:
                delta_e = explorer.delta_e_map(full.xyz if full.method != "rgb" else self._spectral(scene).xyz, scene)
            if not overtaken():
                self._publish(full, "full", asked, settings, delta_e)

        self.summary.text = "rendering…" + (" (a first render of a recursive scene compiles its kernel: minutes)"
                                            if scene.recursive else "")
        self.worker.submit(job)

    @staticmethod
    def _spectral(scene: Any) -> RenderResult:
        from dataclasses import replace

        result = render_progressively(replace(scene, render=replace(scene.render, method="reference")))
        assert result is not None
        return result

    def _progress(self, height: int, asked: float, rows: int, xyz: np.ndarray) -> None:
        if rows < height:
            self.document.add_next_tick_callback(partial(self._show_progress, rows, height, time.perf_counter() - asked))

    def _show_progress(self, rows: int, height: int, seconds: float) -> None:
        self.summary.text = f"rendering… {rows} of {height} rows ({100 * rows / height:.0f} %, {seconds:.1f} s)"

    def _publish(self, result: RenderResult, stage: str, asked: float, settings: tuple[str, ...], delta_e: np.ndarray | None) -> None:
        from .explore import srgb_pixels

        pixels = _delta_e_pixels(delta_e) if delta_e is not None else srgb_pixels(result)
        seconds = time.perf_counter() - asked
        self.document.add_next_tick_callback(partial(self._show, _rgba(pixels), result, stage, seconds, settings, delta_e))

    def _show(self, image: np.ndarray, result: RenderResult, stage: str, seconds: float, settings: tuple[str, ...],
              delta_e: np.ndarray | None) -> None:
        height, width = image.shape
        settings_now = self.explorer.scene.render
        frame = self.frame
        frame.serial += 1
        if stage == "full":
            frame.result, frame.settings, frame.delta_e = result, settings, delta_e
        shown_width, shown_height = settings_now.width, settings_now.height
        self.image.data = {"image": [image], "dw": [shown_width], "dh": [shown_height], "stage": [stage], "serial": [frame.serial]}
        self.figure.x_range.end, self.figure.y_range.end = shown_width, shown_height
        scale = _SHOWN_SIDE / max(shown_width, shown_height)
        self.figure.frame_width, self.figure.frame_height = round(shown_width * scale), round(shown_height * scale)
        text = _summary(result, self.explorer.scene, stage, seconds)
        if self.explorer.live_method and self.explorer.scene.render.method == self.explorer.live_method:
            text += f"; {self.explorer.live_method} set by the explorer: exact on this scene (auto would probe on every change)"
        if delta_e is not None:
            text += f"; showing ΔE2000 of rgb: largest {float(delta_e.max()):.3g}, mean {float(delta_e.mean()):.3g} (magma, 0 to " \
                    f"{max(1.0, float(delta_e.max())):.3g})"
        self.summary.text = text
        self.on_render(stage, seconds)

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
        result = frame.result if frame.result is not None and frame.settings == tuple(explorer.settings) else None
        if result is None:
            result = render_progressively(explorer.scene)
        try:
            written = explorer.save(self.outdir, result)
        except OSError as error:
            self.saved.text = f"<span style='{_ERROR_STYLE}'>cannot write: {error}</span>"
            return
        self.saved.text = "wrote " + ", ".join(str(p) for p in written)


@dataclass
class ExplorerServer:
    """A running explorer: its address, and ``stop()``. ``renders`` holds (stage, seconds from change to image) of the
    latest images shown, ``pages`` the open tabs."""

    url: str
    stop: Callable[[], None]
    renders: deque[tuple[str, float]]
    pages: list[_Page]


def _check_port(port: int) -> None:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as probe:
        try:
            probe.bind(("127.0.0.1", port))
        except OSError as error:
            raise InputError(f"--port {port}: cannot listen on 127.0.0.1:{port} ({error.strerror}); give another --port") from None


def start_server(path: Path, port: int, outdir: Path) -> ExplorerServer:
    """Serve the explorer of the scene ``path`` on 127.0.0.1:``port`` from a thread of its own; saves go to ``outdir``."""
    from bokeh.application import Application
    from bokeh.application.handlers.function import FunctionHandler
    from bokeh.server.server import Server
    from tornado.ioloop import IOLoop

    Explorer(path)  # a bad scene fails here, before the server starts
    _check_port(port)
    renders: deque[tuple[str, float]] = deque(maxlen=_RENDERS_KEPT)
    pages: list[_Page] = []
    started = threading.Event()
    running: dict[str, Any] = {}

    def document(doc: Any) -> None:
        pages.append(_Page(doc, path, outdir, lambda stage, seconds: renders.append((stage, seconds)),
                           lambda page: page in pages and pages.remove(page)))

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

    return ExplorerServer(f"http://127.0.0.1:{port}/", stop, renders, pages)
