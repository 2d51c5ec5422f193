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

from spectral_phong.explore import render_progressively
from spectral_phong.explore_page import _rgba, start_server
from spectral_phong.output import png_pixels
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
    return image_hash(_rgba(png_pixels(result)))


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
    # A check box the other keys refuse (diffuse_fresnel needs a Fresnel W): the message, and the box back unchecked.
    page.driver.execute_script("Bokeh.documents[0].get_model_by_name('materials.0.diffuse_fresnel').active = [0]")
    message = page.wait_for("message", "text", lambda text: "diffuse_fresnel" in text)
    assert "needs specular 'schlick'" in message
    page.wait_for("materials.0.diffuse_fresnel", "active.length", lambda n: n == 0)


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


def test_the_delta_e_map_replaces_the_image_while_checked(page):
    shown = page.image_hash()
    page.set("delta_e", [0], attribute="active")
    summary = page.wait_for("summary", "text", lambda text: "ΔE2000 of rgb" in text)
    assert "largest" in summary and page.image_hash() != shown
    page.set("delta_e", [], attribute="active")
    page.wait_for("summary", "text", lambda text: "ΔE2000 of rgb" not in text and "full" in text)
    assert page.image_hash() == shown


def test_the_save_button_writes_the_scene_and_the_image(page, server):
    page.click_model("save")
    text = page.wait_for("saved", "text", lambda text: text.startswith("wrote"))
    written = [Path(part.strip()) for part in text.removeprefix("wrote ").split(",")]
    assert [p.suffix for p in written] == [".toml", ".png", ".exr"] and all(p.is_file() for p in written)


def test_widgets_are_reused_when_a_group_is_shown_again(page):
    groups = [value for value, label in page.model("group", "options")]
    for group in ("lights.0", "materials.1", "materials.0"):
        assert group in groups
        page.driver.execute_script("Bokeh.documents[0].get_model_by_name('group').value = arguments[0]", group)
        page.wait_for("controls", "children.length", lambda n: n > 0)
    # One model per name in the browser's document (get_model_by_name refuses duplicates), and it still drives renders.
    preview, full = page.set("materials.0.k_s", 0.3)
    assert full is not None
    count = page.driver.execute_script(
        "return [...Bokeh.documents[0]._all_models.values()].filter(m => m.name === 'render.method').length")
    assert count == 1


def test_a_preset_loads_its_scene(page, server):
    presets = page.model("preset", "options")
    lambert = next(value for value, label in presets if "Lambertian" in label)
    before = page.frame()[1]
    page.driver.execute_script("Bokeh.documents[0].get_model_by_name('preset').value = arguments[0]", lambert)
    page.wait_for("image", "data.serial[0]", lambda serial: serial > before + 1)
    page.wait_for_full()
    assert page.model("image", "data.dh[0]") == 256 and page.model("image", "data.dw[0]") == 512
    assert page.image_hash() == shown_scene_hash(server)  # the new scene's image, not the old one's stretched


def test_the_console_stays_clean_after_every_control(page):
    problems = page.console_problems()
    assert not problems, problems
