"""The explorer in a real browser: headless Chromium loads the page, a k_s slider moves the image, a click plots a
pixel's spectrum, the console stays clean. Where Chromium is missing these tests fail under .ci/run (which installs
it) and in CI, never skip there, and elsewhere skip with the command that installs it."""

import json
import os
import shutil
import statistics
from pathlib import Path

import numpy as np
import pytest

from spectral_phong.explore import render_progressively, srgb_pixels
from spectral_phong.explore_page import _rgba, start_server
from spectral_phong.scenes import builtin_scene_path
from tests.browser import Page, chromium_missing, free_port, image_hash, open_browser

MOVES = 20  # slider moves timed for the latency figures


@pytest.fixture(scope="module")
def browser():
    missing = chromium_missing()
    if missing:
        if os.environ.get("SPECTRAL_PHONG_BROWSER_TESTS") == "required" or os.environ.get("CI"):  # .ci/run sets the first
            pytest.fail(f"the browser tests need Chromium here: {missing}")
        pytest.skip(missing)
    driver = open_browser()
    yield driver
    driver.quit()


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    running = start_server(builtin_scene_path("default"), free_port(), tmp_path_factory.mktemp("saved"))
    yield running
    running.stop()


@pytest.fixture(scope="module")
def page(browser, server):
    return Page(browser, server.url)


def shown_scene_hash(server):
    """The hash of the library's render of the scene the page holds now, as the page shows it."""
    result = render_progressively(server.pages[-1].explorer.scene)
    return image_hash(_rgba(srgb_pixels(result)))


def test_moving_a_k_s_slider_changes_the_image_within_a_second(page, server, record_property, tmp_path):
    before = page.image_hash()
    assert before == shown_scene_hash(server)
    preview, full = page.set("materials.0.k_s", 0.8)
    assert full is not None and full < 1000.0, f"the full image took {full} ms"
    assert preview is not None and preview <= full
    after = page.image_hash()
    assert after != before
    assert after == shown_scene_hash(server)  # the library's image, bit for bit
    times = [page.set("materials.0.k_s", float(value)) for value in np.linspace(0.1, 0.9, MOVES)]
    previews, fulls = [t[0] for t in times], [t[1] for t in times]
    assert all(f is not None and f < 1000.0 for f in fulls), fulls
    figures = {"moves": MOVES, "preview_ms_median": statistics.median(previews), "full_ms_median": statistics.median(fulls),
               "full_ms_max": max(fulls)}
    record_property("explorer_latency", figures)
    (tmp_path / "latency.json").write_text(json.dumps(figures))
    print(f"explorer latency, default scene at 512², {MOVES} k_s moves: {figures}")


def test_clicking_a_pixel_plots_its_spectrum(page, server):
    settings = server.pages[-1].explorer.scene.render
    row, column = settings.height // 8 + 10, settings.width // 8 + 10  # the top-left sphere's
    page.click_pixel(row, column, settings.width, settings.height)
    xs = page.wait_for("spectrum:radiance", "data.x.length", lambda n: n > 0)
    assert xs > 50  # 5 nm bands from 380 to 780 nm
    text = page.model("pixel", "text")
    assert f"row {row}, column {column}" in text and "plastic_n3_ks10" in text
    assert page.model("spectrum:light", "data.y.length") == xs


def test_a_refused_value_shows_the_schemas_message(page):
    page.driver.execute_script("Bokeh.documents[0].get_model_by_name('setting').value = 'materials.0.k_s=2'")
    message = page.wait_for("message", "text", lambda text: bool(text))
    assert "materials[0].k_s: expected a number in [0, 1], got 2" in message


def test_the_console_has_no_errors_and_a_screenshot_is_saved(page, tmp_path):
    problems = page.console_problems()
    assert not problems, problems
    shot = page.screenshot(tmp_path / "explorer.png")
    from PIL import Image

    with Image.open(shot) as picture:
        assert picture.size == tuple(page.driver.execute_script("return [window.innerWidth, window.innerHeight]"))
    wanted = os.environ.get("EXPLORER_SCREENSHOT")  # docs/images/explorer.png is written this way
    if wanted:
        shutil.copyfile(shot, Path(wanted))
