"""Colour-accuracy reports of a user's scene and lamps: ΔE maps, lamp quality, overrides on the command line."""

import colour
import numpy as np
import pytest
import pyvista as pv

from spectral_phong import cli, report
from spectral_phong.grid import REFERENCE_GRID
from spectral_phong.pipeline import render
from spectral_phong.scene import Scene, load_scene, with_lamp
from spectral_phong.scene_report import delta_e_map, lamp_quality, method_errors, parse_lamps, parse_methods
from spectral_phong.schema import SceneError
from spectral_phong.spectra import spectrum

LIBRARY_LAMPS = ("D65", "A", "FL2", "FL11", "LED-B1")


def _chart_scene(tmp_path, lamp: str) -> Scene:
    """The 24 ColorChecker patches as flat squares facing a head-on directional lamp: every pixel of a
    patch sees it as the report's ColorChecker table does (a Lambertian plane, k_d = 1, lit head-on)."""
    pv.Plane(i_resolution=1, j_resolution=1, i_size=0.9, j_size=0.9).triangulate().save(tmp_path / "square.ply")
    names = report.PATCHES
    return Scene.from_dict({
        "render": {"width": 60, "height": 40, "spectral_step": 0},
        "camera": {"type": "orthographic", "position": [0, 0, 10], "height": 4.0},
        "lights": [{"type": "directional", "direction": [0, 0, 1], "spectrum": f"illuminant:{lamp}"}],
        "materials": [{"name": p, "diffuse": f"colorchecker:{p}", "k_a": 0.0, "k_d": 1.0, "k_s": 0.0} for p in names],
        "objects": [{"type": "mesh", "path": "square.ply", "smooth": False, "material": p,
                     "translate": [-2.5 + i % 6, 1.5 - i // 6, 0]} for i, p in enumerate(names)],
    }, source="chart", base_dir=tmp_path)


def test_rgb_map_is_near_zero_under_d65_and_names_the_tables_worst_patch_under_fl11(tmp_path):
    scene = _chart_scene(tmp_path, "D65")
    _, (d65,) = method_errors(scene, [("rgb", {})])
    covered = d65.covered
    assert covered.size > 24 * 30  # every patch seen by tens of pixels
    # The ColorChecker table's rgb error under D65 is at most 0.015 (colour_accuracy.md): smooth
    # reflectances under the white that rgb's primaries were balanced for.
    assert covered.max() < 0.05
    fl11 = with_lamp(scene, spectrum("illuminant:FL11"))
    _, (error,) = method_errors(fl11, [("rgb", {})])
    table = report.lamp_accuracy("FL11", [("rgb", {})], adaptations=())["rgb"]
    assert error.covered.mean() > 1.0
    assert error.worst_material == report.PATCHES[int(np.argmax(table))]
    # Flat, head-on patches see what the table's planes see: the same ΔE per patch (float rounding).
    assert error.covered.max() == pytest.approx(table.max(), rel=1e-9)


def test_delta_e_map_equals_colour_science_at_sampled_pixels():
    scene = load_scene(cli.builtin_scene_path("materials"), ["render.width=48", "render.height=27"])
    reference = render(scene, "reference", spectral=False).xyz
    approximate = render(scene, "rgb", spectral=False).xyz
    covered = np.any(reference > 0, axis=-1)
    delta = delta_e_map(approximate, reference, covered, scene.white_xyz())
    white = scene.white_xyz()
    white_xy = white[:2] / white.sum()
    rows, columns = np.nonzero(covered)
    picks = np.random.default_rng(1).choice(rows.size, 50, replace=False)
    for y, x in zip(rows[picks], columns[picks]):
        expected = colour.delta_E(colour.XYZ_to_Lab(approximate[y, x], white_xy), colour.XYZ_to_Lab(reference[y, x], white_xy),
                                  method="CIE 2000")
        assert delta[y, x] == pytest.approx(float(expected), abs=1e-9)
    assert np.isnan(delta[~covered]).all()


@pytest.mark.parametrize("lamp", LIBRARY_LAMPS)
def test_lamp_quality_equals_colour_science(lamp):
    ours = spectrum(f"illuminant:{lamp}")
    quality = lamp_quality(ours)
    sd = colour.SpectralDistribution(ours.on_grid(REFERENCE_GRID), REFERENCE_GRID.wavelengths)
    cri = colour.colour_rendering_index(sd, additional_data=True)
    tm30 = colour.colour_fidelity_index(sd, additional_data=True, method="ANSI/IES TM-30-18")
    assert quality.ra == pytest.approx(cri.Q_a, abs=1e-9)
    assert quality.special == pytest.approx({index: special.Q_a for index, special in cri.Q_as.items()}, abs=1e-9)
    assert quality.rf == pytest.approx(tm30.R_f, abs=1e-9) and quality.rg == pytest.approx(tm30.R_g, abs=1e-9)
    assert quality.cct == pytest.approx(tm30.CCT, abs=1.0) and quality.duv == pytest.approx(tm30.D_uv, abs=1e-5)
    # Against colour-science's own 5 nm samples of the lamp: CRI resamples to 5 nm itself (equal to
    # 0.02), TM-30 works at 1 nm, where our interpolation of the lines moves R_f and R_g by up to 0.3 (HP1).
    original = colour.SDS_ILLUMINANTS[lamp].copy()  # colour-science aligns what it is given in place
    assert quality.ra == pytest.approx(colour.colour_rendering_index(original), abs=0.02)
    own = colour.colour_fidelity_index(original, additional_data=True, method="ANSI/IES TM-30-18")
    assert quality.rf == pytest.approx(own.R_f, abs=0.35) and quality.rg == pytest.approx(own.R_g, abs=0.35)


def test_lamp_quality_matches_published_values():
    # CIE 13.3: a Planckian radiator (illuminant A) renders with R_a = 100; CIE 15:2004 lists F2 (FL2) at R_a 64.
    assert lamp_quality(spectrum("illuminant:A")).ra == pytest.approx(100.0, abs=0.05)
    assert lamp_quality(spectrum("illuminant:FL2")).ra == pytest.approx(64.0, abs=0.5)
    assert lamp_quality(spectrum("blackbody:2700")).cct == pytest.approx(2700.0, abs=2.0)


def test_parse_methods_and_lamps_refuse_bad_settings(tmp_path):
    assert parse_methods("rgb,grid:10,quadrature:16,hero:16") == [
        ("rgb", {}), ("grid", {"step_nm": 10.0}), ("quadrature", {"samples": 16}), ("hero", {"samples": 16})]
    for bad in ("grid:0.5", "hero:x", "rgb:3", "nearest", "quadrature:1000", "reference"):
        with pytest.raises(SceneError, match="--methods"):
            parse_methods(bad)
    broken = tmp_path / "broken.csv"
    broken.write_text("wavelength,value\n500,1\n510,oops\n")
    for bad in (f"csv:{broken}", "illuminant:FL99", "constant:0"):
        with pytest.raises(SceneError, match="--lamp"):
            parse_lamps([bad])


def test_scene_report_writes_its_page(tmp_path):
    code = cli.main(["report", "--scene", "materials", "--lamp", "illuminant:FL11", "--lamp", "blackbody:2700",
                     "--size", "64x36", "--methods", "rgb,quadrature:16", "-o", str(tmp_path)])
    assert code == 0
    folder = tmp_path / "materials"
    markdown = (folder / "report.md").read_text()
    assert "## materials under illuminant:FL11" in markdown and "## materials under blackbody:2700" in markdown
    assert markdown.count("| rgb |") == 2 and markdown.count("| quadrature samples=16 |") == 2
    html = (folder / "report.html").read_text()
    # Per lamp: the two methods' maps and the map of ambient against global illumination.
    assert html.count("data:image/png;base64,") == 6 and html.index("<img") < html.index("<table>")
    assert not [p for p in folder.iterdir() if p.name.startswith(".")]  # no temporary left


def test_scene_report_maps_ambient_against_global_illumination(tmp_path):
    code = cli.main(["report", "--scene", "cornell_local", "--size", "24x24", "--methods", "rgb", "-o", str(tmp_path)])
    assert code == 0
    markdown = (tmp_path / "cornell_local" / "report.md").read_text()
    assert "### cornell_local under its own lights: ambient against global illumination" in markdown
    assert "ΔE2000 of the local model against it: mean" in markdown and "16 paths per pixel" in markdown
    assert (tmp_path / "cornell_local" / "cornell_local_its-own-lights_ambient_against_paths.png").is_file()
    # A scene that path tracing refuses says why instead (the default scene's classic lobes).
    code = cli.main(["report", "--scene", "default", "--size", "32x18", "--methods", "rgb", "-o", str(tmp_path)])
    assert code == 0 and "Not path-traced: materials[0].model" in (tmp_path / "default" / "report.md").read_text()


def test_scene_report_maps_the_adaptation_where_the_scene_adapts(tmp_path):
    code = cli.main(["report", "--scene", "materials", "--lamp", "illuminant:A", "--set", "render.adapt=true",
                     "--size", "48x27", "--methods", "rgb", "-o", str(tmp_path)])
    assert code == 0
    markdown = (tmp_path / "materials" / "report.md").read_text()
    assert "render.adapt is set" in markdown and (tmp_path / "materials" / "materials_illuminant-A_adaptation.png").is_file()


def test_lamp_report_writes_quality_and_colorchecker(tmp_path):
    assert cli.main(["report", "--lamp", "illuminant:LED-B1", "-o", str(tmp_path)]) == 0
    markdown = (tmp_path / "lamps" / "report.md").read_text()
    quality = lamp_quality(spectrum("illuminant:LED-B1"))
    assert f"| {quality.ra:.1f} | {quality.rf:.1f} | {quality.rg:.1f} |" in markdown
    assert "| rgb |" in markdown and (tmp_path / "lamps" / "tm30_illuminant-LED-B1.png").is_file()


@pytest.mark.parametrize("arguments, message", [
    (["--set", "render.widht=5"], "unknown key 'widht' of render; did you mean 'width'"),
    (["--set", "render.width=abc"], "render.width: expected an integer"),
    (["--set", "materials.gold.n=-3"], "materials[0].n: expected a number in [0, ∞]"),
    (["--set", "lights.7.intensity=1"], "no lights item '7'"),
    (["--size", "64by36"], "expected WIDTHxHEIGHT"),
    (["--spp", "3"], "a perfect square"),
    (["--lamp", "csv:missing.csv"], "--lamp csv:missing.csv"),
])
def test_bad_overrides_exit_2_and_write_nothing(tmp_path, capsys, arguments, message):
    for command in (["report", "--scene", "materials", "--methods", "rgb"], ["render", "--scene", "materials"]):
        if command[0] == "render" and arguments[0] == "--lamp":
            continue
        outdir = tmp_path / command[0]
        assert cli.main([*command, *arguments, "-o", str(outdir)]) == 2
        error = capsys.readouterr().err
        assert message in error and error.count("\n") == 1
        assert not outdir.exists()
