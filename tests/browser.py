"""The explorer's page in headless Chromium (Debian's chromium and chromium-driver, driven by Selenium).

Used by tests/test_explore_browser.py, tests/test_explore.py (``resident_memory``) and
benchmarks/explorer_latency.py. Times are taken in the page
(performance.now()), from the model change a slider makes to the animation frame after the image's data
arrives: what a user sees, network, render and transfer included.
"""

from __future__ import annotations

import math
import shutil
import socket
import time
from pathlib import Path

import numpy as np

CHROMIUM = ("chromium", "chromium-browser")
CHROMEDRIVER = ("chromedriver",)
INSTALL_HINT = "install Debian's chromium and chromium-driver (sudo apt-get install chromium chromium-driver; .ci/run does)"

_FRAME = """
const doc = Bokeh.documents[0];
const source = doc.get_model_by_name('image');
return source && source.data.stage.length ? [source.data.stage[0], source.data.serial[0]] : null;
"""

# Sets a model's value and resolves, an animation frame after the full image arrives, with [preview ms, full ms].
_MOVE = """
const [name, attribute, value, done] = arguments;
const doc = Bokeh.documents[0];
const model = doc.get_model_by_name(name), source = doc.get_model_by_name('image');
const before = source.data.serial[0], start = performance.now();
let preview = null, finished = false;
if (!window.__explorerWatch) {
  window.__explorerWatch = {listener: null};
  source.connect(source.properties.data.change, () => window.__explorerWatch.listener && window.__explorerWatch.listener());
}
window.__explorerWatch.listener = () => {
  if (finished || source.data.serial[0] <= before) return;
  if (source.data.stage[0] === 'preview' && preview === null)
    requestAnimationFrame(() => { preview = performance.now() - start; });
  if (source.data.stage[0] === 'full') {
    finished = true;
    requestAnimationFrame(() => done([preview, performance.now() - start]));
  }
};
setTimeout(() => { if (!finished) { finished = true; done([preview, null]); } }, 5000);
model[attribute] = value;
"""

# FNV-style hash of the shown image's RGBA words, the same as image_hash below.
_IMAGE_HASH = """
const image = Bokeh.documents[0].get_model_by_name('image').data.image[0];
let hash = 0;
for (let i = 0; i < image.length; i++) hash = (Math.imul(hash, 16777619) ^ image[i]) >>> 0;
return hash;
"""

_PIXEL_POINT = """
const [row, column, width, height] = arguments;
const figure = Bokeh.documents[0].get_model_by_name('picture');
const view = Bokeh.index.find_one(figure);
const rect = view.el.getBoundingClientRect(), frame = view.frame.bbox;
return [rect.x + frame.x + (column + 0.5) * frame.width / width, rect.y + frame.y + (row + 0.5) * frame.height / height];
"""

_MODEL_CENTRE = """
const rect = Bokeh.index.find_one(Bokeh.documents[0].get_model_by_name(arguments[0])).el.getBoundingClientRect();
return [rect.x + rect.width / 2, rect.y + rect.height / 2];
"""


def chromium_missing() -> str | None:
    """Why the browser tests cannot run here, or None."""
    missing = [names[0] for names in (CHROMIUM, CHROMEDRIVER) if not any(shutil.which(n) for n in names)]
    return f"{' and '.join(missing)} not found: {INSTALL_HINT}" if missing else None


def open_browser(width: int = 1400, height: int = 900):  # type: ignore[no-untyped-def]
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    options = webdriver.ChromeOptions()
    options.binary_location = next(shutil.which(n) for n in CHROMIUM if shutil.which(n))
    for argument in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage",
                     f"--window-size={width},{height}"):
        options.add_argument(argument)
    options.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    driver = next(shutil.which(n) for n in CHROMEDRIVER if shutil.which(n))
    return webdriver.Chrome(service=Service(driver), options=options)


def free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def resident_memory() -> int:
    """This process's resident set in bytes, after a garbage collection and (glibc) ``malloc_trim``: freed memory
    that the allocator still holds would otherwise swing the figure by tens of MB from one reading to the next."""
    import ctypes
    import ctypes.util
    import gc

    import psutil

    gc.collect()
    libc = ctypes.util.find_library("c")
    if libc and hasattr(ctypes.CDLL(libc), "malloc_trim"):
        ctypes.CDLL(libc).malloc_trim(0)
    return psutil.Process().memory_info().rss


def image_hash(rgba: np.ndarray) -> int:
    """The hash _IMAGE_HASH computes in the page, of (H, W) uint32 RGBA words bottom row first."""
    value = 0
    for word in rgba.reshape(-1).tolist():
        value = ((value * 16777619) & 0xFFFFFFFF) ^ word
    return value


class Page:
    """The explorer's page in a browser: its frames, its models by name, a click on a pixel."""

    def __init__(self, driver, url: str) -> None:  # type: ignore[no-untyped-def]
        self.driver = driver
        driver.get(url)
        self.wait_for_full()

    def frame(self) -> tuple[str, int] | None:
        try:
            found = self.driver.execute_script("if (!window.Bokeh || !Bokeh.documents.length) return null;" + _FRAME)
        except Exception:  # noqa: BLE001  (the page is still loading)
            return None
        return tuple(found) if found else None

    def wait_for_full(self, timeout: float = 120.0) -> tuple[str, int]:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            frame = self.frame()
            if frame and frame[0] == "full":
                return frame
            time.sleep(0.05)
        raise AssertionError(f"no full image within {timeout} s")

    def set(self, name: str, value: object, attribute: str = "value") -> tuple[float | None, float | None]:
        """Set model ``name``'s ``attribute``; (preview ms, full ms) until on screen (None: not within 5 s)."""
        preview, full = self.driver.execute_async_script(_MOVE, name, attribute, value)
        return preview, full

    def model(self, name: str, attribute: str) -> object:
        return self.driver.execute_script(f"return Bokeh.documents[0].get_model_by_name(arguments[0]).{attribute}", name)

    def wait_for(self, name: str, attribute: str, test, timeout: float = 30.0) -> object:  # type: ignore[no-untyped-def]
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            value = self.model(name, attribute)
            if test(value):
                return value
            time.sleep(0.05)
        raise AssertionError(f"{name}.{attribute} did not change as expected within {timeout} s: {value!r}")

    def image_hash(self) -> int:
        return int(self.driver.execute_script(_IMAGE_HASH))

    def click_pixel(self, row: int, column: int, width: int, height: int) -> None:
        from selenium.webdriver.common.action_chains import ActionChains

        x, y = self.driver.execute_script(_PIXEL_POINT, row, column, width, height)
        actions = ActionChains(self.driver)
        # At one CSS pixel per image pixel a centre lies on an edge of the pointer's whole-pixel grid: the edge belongs to
        # the image pixel right of it and to the one above it (Bokeh's y points up), so x rounds down and y up.
        actions.w3c_actions.pointer_action.move_to_location(math.floor(x), math.ceil(y))
        actions.w3c_actions.pointer_action.click()
        actions.perform()

    def click_model(self, name: str) -> None:
        """A real click at the centre of the widget named ``name`` (Bokeh draws its widgets in shadow roots)."""
        from selenium.webdriver.common.action_chains import ActionChains

        x, y = self.driver.execute_script(_MODEL_CENTRE, name)
        actions = ActionChains(self.driver)
        actions.w3c_actions.pointer_action.move_to_location(int(x), int(y))
        actions.w3c_actions.pointer_action.click()
        actions.perform()

    def console_problems(self) -> list[dict]:  # type: ignore[type-arg]
        """The console's errors and warnings since the last call."""
        return [entry for entry in self.driver.get_log("browser") if entry["level"] in ("SEVERE", "WARNING")]

    def screenshot(self, path: Path) -> Path:
        self.driver.save_screenshot(str(path))
        return path
