"""The explorer's model and server without a browser: each control type renders what the library renders, refused
values give the schema's message, overtaken renders are dropped, the server listens on 127.0.0.1 alone."""

import math
import os
import signal
import socket
import subprocess
import sys
import threading
import urllib.request

import numpy as np
import psutil
import pytest

from spectral_phong.explore import Explorer, LatestOnly, render_progressively
from spectral_phong.explore_page import PRESETS, start_server
from spectral_phong.output import png_pixels
from spectral_phong.pipeline import render
from spectral_phong.scene import SECTIONS, load_scene
from spectral_phong.scenes import builtin_scene_path
from tests.browser import free_port, resident_memory
from tests.test_cli import run_cli

SMALL = ["render.width=48", "render.height=40"]


def small_explorer(name="default"):
    explorer = Explorer(builtin_scene_path(name))
    for setting in SMALL:
        assert explorer.apply(setting) is None
    return explorer


def control(explorer, group, key, widget=None):
    return next(c for c in explorer.controls(group) if c.key == key and (widget is None or c.widget == widget))


# One change per control type: (scene, group, key, widget, the widget's new value).
CONTROL_CHANGES = [
    ("default", "materials.5", "materials.5.k_s", "slider", 0.9),
    ("default", "materials.0", "materials.0.n", "slider", 120.0),
    ("default", "materials.2", "materials.2.diffuse", "choice", "colorchecker:blue"),
    ("default", "materials.3", "materials.3.specular", "choice", "conductor metal:Au"),
    ("default", "lights.0", "lights.0.spectrum", "temperature", 3200.0),
    ("lambert_ambient", "lights.0", "lights.0.shadows", "toggle", True),  # its low side light: each sphere shadows the next
    ("default", "lights.0", "lights.0.intensity", "slider", 2.5),
    ("default", "render", "render.method", "choice", "rgb"),
    ("materials", "materials.4", "materials.4.diffuse_fresnel", "toggle", False),
    ("lambert_ambient", "ambient", "ambient.intensity", "slider", 0.6),
    ("default", "lights.0", "lights.0.attenuation.model", "choice", "inverse_square"),
    ("glass", "materials.1", "materials.1.ior", "slider", 1.7),  # a number IOR
    ("glass", "materials.0", "materials.0.ior", "choice", "glass:fused-silica"),  # a library glass
]


@pytest.mark.parametrize("name, group, key, widget, shown", CONTROL_CHANGES, ids=lambda v: str(v))
def test_each_control_type_renders_what_the_library_renders_for_the_same_scene(name, group, key, widget, shown):
    explorer = small_explorer(name)
    before = render(load_scene(builtin_scene_path(name), explorer.settings), spectral=False)
    chosen = control(explorer, group, key, widget)
    assert explorer.change(key, chosen.written(shown)) is None
    # 8 rows, then one row per band: the bands put together must still be the library's render, bit for bit.
    shown_image = render_progressively(explorer.scene, band_seconds=0.0)
    expected = render(load_scene(builtin_scene_path(name), explorer.settings), spectral=False)
    assert np.array_equal(shown_image.xyz, expected.xyz)
    assert np.array_equal(png_pixels(shown_image), png_pixels(expected))
    assert not np.array_equal(shown_image.xyz, before.xyz), f"changing {key} left the image as it was"


def test_the_explorer_renders_with_factorized_while_it_is_exact_and_auto_where_it_is_not():
    explorer = small_explorer()
    assert explorer.live_method == "factorized" and explorer.scene.render.method == "factorized"
    # An exact Fresnel weight: factorized reads it from a table (not exact), so auto chooses again.
    assert explorer.change("materials.3.specular", {"fresnel": "conductor", "ior": "metal:Au"}) is None
    assert explorer.live_method == "" and explorer.scene.render.method == "auto"
    assert explorer.change("materials.3.specular", "constant") is None
    assert explorer.scene.render.method == "factorized"
    assert explorer.change("render.method", "auto") is None  # chosen: kept from now on
    assert explorer.change("materials.3.k_s", 0.4) is None and explorer.scene.render.method == "auto"


def test_a_method_that_cannot_render_the_scene_is_refused_with_its_reason():
    explorer = Explorer(builtin_scene_path("glass"))
    scene = explorer.scene
    message = explorer.change("render.method", "factorized")
    assert "render.method: 'factorized' cannot render this scene (the dielectric 'BK7' disperses)" in message
    assert explorer.scene is scene


def test_a_refused_value_shows_the_schemas_message_and_leaves_the_scene_as_it_was():
    explorer = small_explorer()
    scene = explorer.scene
    message = explorer.change("materials.0.k_s", 1.5)
    with pytest.raises(ValueError) as refused:
        load_scene(builtin_scene_path("default"), ["materials.0.k_s=1.5"])
    assert message is not None and message.endswith(str(refused.value).split(": ", 1)[1])
    assert "expected a number in [0, 1], got 1.5" in message
    assert explorer.scene is scene
    # A toggle the other keys refuse: diffuse_fresnel needs a Fresnel W, which the default scene's plastic lacks.
    toggle = control(explorer, "materials.0", "materials.0.diffuse_fresnel")
    assert "diffuse_fresnel: needs specular" in explorer.change(toggle.key, toggle.written(True))
    assert "expected KEY=VALUE" in explorer.apply("not a setting")
    assert explorer.scene is scene


@pytest.mark.parametrize("name", ["default", "materials", "lambert_ambient", "glass"])
def test_every_slider_spans_only_values_its_rule_accepts(name):
    explorer = Explorer(builtin_scene_path(name))
    rules = {}
    for section, declared in SECTIONS.items():
        for r in declared:
            rules.setdefault((section.split(".")[0], r.key), r)
    sliders = [c for group in [*explorer.groups(), "render"] for c in explorer.controls(group) if c.widget == "slider"]
    assert sliders
    for c in sliders:
        section, name_of_key = c.key.split(".")[0], c.key.rsplit(".", 1)[1]
        declared = rules[(section, name_of_key)]
        if declared.kind == "ior":  # a number IOR: n > 0
            assert c.low > 0.0
            continue
        for end in (c.low, c.high):
            declared.check(end)  # RuleError if the slider could reach a refused value
        assert c.low < c.high and c.low <= c.value <= c.high


def test_a_material_has_a_control_for_every_key_the_schema_declares():
    explorer = Explorer(builtin_scene_path("glass"))
    data = explorer.data
    for index, table in enumerate(data["materials"]):
        labels = {c.label.split(":")[0] for c in explorer.controls(f"materials.{index}")}
        declared = {r.key for r in SECTIONS["materials"]} - {"name"}
        optional = {"ior": "ior", "k_t": "ior", "absorption": "absorption", "emission": "emission", "emission_intensity": "emission"}
        expected = {key for key in declared if key not in optional or optional[key] in table}
        assert labels == expected, f"material {index}"


def test_the_presets_are_built_in_scenes_that_load():
    for scene in PRESETS.values():
        Explorer(builtin_scene_path(scene))


def test_a_pixels_spectrum_is_the_reference_renders_and_names_its_material():
    explorer = small_explorer("materials")
    settings = explorer.scene.render
    row, column = settings.height // 4, settings.width // 8 + 1  # on the gold sphere, top left
    spectra = explorer.pixel_spectra(row, column)
    assert spectra.material == "gold"
    reference = render(load_scene(builtin_scene_path("materials"), [*SMALL, "render.spectral_step=5"]), method="reference")
    assert np.array_equal(spectra.wavelengths, reference.wavelengths)
    assert np.array_equal(spectra.radiance, reference.spectral[row, column].astype(np.float64))
    # F(θ, λ) of gold at the pixel's angle, from the Fresnel equations for a complex IOR (Born & Wolf §14.2),
    # written here with numpy's complex arithmetic: float rounding only.
    gold = explorer.scene.materials[0].ior
    n = np.interp(spectra.wavelengths, gold.wavelengths, gold.n) + 1j * np.interp(spectra.wavelengths, gold.wavelengths, gold.k)
    cos_i = math.cos(math.radians(spectra.theta_deg))
    cos_t = np.sqrt(1.0 - (1.0 - cos_i**2) / n**2)
    r_s = (cos_i - n * cos_t) / (cos_i + n * cos_t)
    r_p = (n * cos_i - cos_t) / (n * cos_i + cos_t)
    assert np.allclose(spectra.fresnel, 0.5 * (abs(r_s) ** 2 + abs(r_p) ** 2), atol=2e-6)  # the 1 nm table, interpolated
    assert spectra.light is not None and math.isclose(float(spectra.light.max()), 1.0)
    background = explorer.pixel_spectra(0, 0)
    assert background.material == "background" and background.reflectance is None


def test_the_delta_e_map_is_zero_where_rgb_agrees_and_positive_where_it_does_not():
    explorer = small_explorer()
    spectral = render(explorer.scene, method="reference", spectral=False)
    delta_e = explorer.delta_e_map(spectral.xyz)
    assert delta_e.shape == spectral.xyz.shape[:2]
    assert np.all(np.isfinite(delta_e)) and delta_e.max() > 0.0
    assert delta_e[0, 0] == 0.0  # the black background: both methods give XYZ 0


def test_the_saved_scene_loads_back_to_the_same_image(tmp_path):
    explorer = small_explorer("textured")  # textures by relative path: saved as absolute ones
    assert explorer.change("materials.0.k_d", 0.3) is None
    result = render_progressively(explorer.scene)
    written = explorer.save(tmp_path / "saved", result)
    assert [p.suffix for p in written] == [".toml", ".png", ".exr"]
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    moved = elsewhere / "copy.toml"
    moved.write_text(written[0].read_text())
    again = render(load_scene(moved), spectral=False)
    assert np.array_equal(png_pixels(again), png_pixels(result))
    from PIL import Image

    assert np.array_equal(np.asarray(Image.open(written[1])), png_pixels(result))


def test_a_render_overtaken_while_it_waits_is_dropped_and_one_running_stops():
    worker = LatestOnly()
    started, release = threading.Event(), threading.Event()
    ran, stopped_early = [], []

    def slow(overtaken):
        started.set()
        release.wait(10)
        stopped_early.append(overtaken())

    def quick(name):
        return lambda overtaken: ran.append(name)

    worker.submit(slow)
    assert started.wait(10)
    worker.submit(quick("overtaken"))
    worker.submit(quick("latest"))
    release.set()
    assert worker.wait_idle(10)
    worker.close()
    assert ran == ["latest"] and worker.dropped == 1 and stopped_early == [True] and worker.failure is None


def test_a_progressive_render_that_is_overtaken_returns_nothing():
    explorer = small_explorer()
    bands = []
    result = render_progressively(explorer.scene, overtaken=lambda: len(bands) >= 2,
                                  progress=lambda rows, xyz: bands.append(rows), band_seconds=0.0)
    assert result is None and bands == [8, 9]  # a first band of 8 rows, then one row a band (band_seconds 0)


def test_a_slow_scene_shows_its_progress_band_by_band():
    explorer = Explorer(builtin_scene_path("glass"))  # recursive and dispersive: auto, not factorized
    assert explorer.live_method == "" and explorer.apply("render.width=32") is None and explorer.apply("render.height=18") is None
    bands = []
    result = render_progressively(explorer.scene, progress=lambda rows, xyz: bands.append((rows, xyz.shape[0])), band_seconds=0.0)
    assert bands == [(row, row) for row in range(8, 19)]  # 8 rows, then one a band
    assert np.array_equal(result.xyz, render(load_scene(builtin_scene_path("glass"), explorer.settings), spectral=False).xyz)


def test_memory_stays_flat_over_500_slider_moves():
    explorer = Explorer(builtin_scene_path("default"))
    for setting in ["render.width=128", "render.height=128", "render.method=factorized"]:
        explorer.apply(setting)
    worker = LatestOnly()
    shown = {}  # the latest images only, as the page keeps them

    def move(value):
        assert explorer.change("materials.5.k_s", value) is None
        scene, preview = explorer.scene, explorer.preview_scene()
        worker.submit(lambda overtaken: shown.update(preview=render_progressively(preview, overtaken),
                                                     full=render_progressively(scene, overtaken)))

    for value in np.linspace(0.0, 1.0, 50):  # warm: kernels loaded, buffers and caches at their size
        move(float(value))
    worker.wait_idle()
    rss = resident_memory()
    for value in np.linspace(0.0, 1.0, 500):
        move(float(value))
    worker.wait_idle()
    shown.clear()
    growth = resident_memory() - rss
    worker.close()
    assert growth <= 50e6, f"RSS grew {growth / 1e6:.1f} MB over 500 moves"


def other_local_addresses():
    """IPv4 addresses of this machine other than 127.0.0.1: 127.0.0.2 (loopback, but not the address bound) and
    every interface's own."""
    found = {"127.0.0.2"}
    for addresses in psutil.net_if_addrs().values():
        found |= {a.address for a in addresses if a.family == socket.AF_INET and a.address != "127.0.0.1"}
    return sorted(found)


def test_the_server_listens_on_127_0_0_1_only(tmp_path):
    port = free_port()
    server = start_server(builtin_scene_path("default"), port, tmp_path)
    try:
        with urllib.request.urlopen(server.url, timeout=30) as page:
            assert page.status == 200 and b"bokeh" in page.read().lower()
        for address in other_local_addresses():
            with socket.socket() as attempt:
                attempt.settimeout(5)
                with pytest.raises(OSError):
                    attempt.connect((address, port))
    finally:
        server.stop()


def test_the_page_uses_no_file_from_another_host(tmp_path, monkeypatch):
    monkeypatch.setenv("BOKEH_RESOURCES", "cdn")  # Bokeh's own switch to a CDN: the explorer overrides it
    port = free_port()
    server = start_server(builtin_scene_path("default"), port, tmp_path)
    try:
        with urllib.request.urlopen(server.url, timeout=30) as page:
            html = page.read().decode()
    finally:
        server.stop()
    assert "cdn.bokeh.org" not in html and "https://" not in html
    sources = [part.split('"')[1] for part in html.split("src=")[1:]]
    assert sources and all(s.startswith("static/") or s.startswith("/static/") or s.startswith(f"http://127.0.0.1:{port}/")
                           for s in sources), sources


@pytest.mark.parametrize("args, expected", [
    (["--port", "0"], "--port 0: expected a port number in 1–65535"),
    (["missing.toml"], "missing.toml: file not found"),
    (["--scene", "nosuch"], "no built-in scene 'nosuch'"),
    (["--port", "x"], "invalid int value"),
])
def test_bad_explore_arguments_are_one_line_and_exit_2(tmp_path, args, expected):
    completed = run_cli("explore", *args, cwd=tmp_path)
    assert completed.returncode == 2
    assert expected in completed.stderr and len(completed.stderr.strip().splitlines()) == 1, completed.stderr


def test_a_port_in_use_is_one_line_and_exit_2(tmp_path):
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        completed = run_cli("explore", "--port", str(taken.getsockname()[1]), cwd=tmp_path)
    assert completed.returncode == 2
    assert "cannot listen on 127.0.0.1" in completed.stderr and len(completed.stderr.strip().splitlines()) == 1


def test_ctrl_c_stops_the_explorer_cleanly(tmp_path):
    port = free_port()
    env = {key: value for key, value in os.environ.items() if key != "CI"}
    process = subprocess.Popen([sys.executable, "-m", "spectral_phong.cli", "explore", "--port", str(port)], cwd=tmp_path,
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    try:
        line = process.stdout.readline()
        assert f"at http://127.0.0.1:{port}/" in line
        with urllib.request.urlopen(f"http://127.0.0.1:{port}/", timeout=60) as page:
            assert page.status == 200
        process.send_signal(signal.SIGINT)
        out, err = process.communicate(timeout=30)
    finally:
        process.kill()
    assert process.returncode == 0, err
    assert "explorer stopped (SIGINT)" in out
    assert "Traceback" not in err
    assert not list(tmp_path.iterdir())  # nothing saved, nothing left behind
    with socket.socket() as attempt:
        attempt.settimeout(5)
        with pytest.raises(OSError):
            attempt.connect(("127.0.0.1", port))
