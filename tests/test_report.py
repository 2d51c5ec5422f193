"""The colour-accuracy and stability reports: every section written, numbers computed."""

import re
import subprocess
import sys

import numpy as np
import pytest

from spectral_phong import report
from spectral_phong.bench import Row, _method_rows, auto_picks, benchmark_scenes, fastest_within, pareto_front
from spectral_phong.colorimetry import delta_e_2000


@pytest.fixture(scope="module")
def quick_report(tmp_path_factory):
    outdir = tmp_path_factory.mktemp("report")
    completed = subprocess.run([sys.executable, "-m", "spectral_phong.cli", "report", "--quick", "-o", str(outdir)],
                               capture_output=True, text=True)
    assert completed.returncode == 0, completed.stderr
    return outdir


def test_report_quick_writes_every_section(quick_report):
    names = {p.name for p in quick_report.iterdir()}
    assert {"colour_accuracy.md", "stability.md", "benchmark.md", "report.html", "colour_accuracy.png",
            "benchmark_pareto.png", "patches_D65.png"} <= names
    stability = (quick_report / "stability.md").read_text()
    for section in ("Grazing incidence", "Huge specular exponents", "Monochromatic and spiky", "Schlick against exact",
                    "Hero wavelength at 1–4", "Out-of-gamut", "Gouraud against Phong"):
        assert f"## {section}" in stability
    html = (quick_report / "report.html").read_text()
    assert html.count("data:image/png;base64,") >= 3 and "src='http" not in html


def test_report_records_versions_and_data_hashes(quick_report):
    text = (quick_report / "colour_accuracy.md").read_text()
    assert re.search(r"Commit \w+; Python [\d.]+, numpy [\d.]+, numba [\d.]+, colour-science [\d.]+", text)
    assert re.search(r"metal_Au\.csv \([0-9a-f]{12}\)", text)


def test_accuracy_numbers_are_computed_from_the_lamp():
    # Swapping the illuminant changes the measured rgb error; reference vs itself is 0.
    white_d65, white_fl11 = report._white("D65"), report._white("FL11")
    def rgb_error(lamp, white):
        xyz, reference = report.patch_xyz(lamp, "rgb"), report.patch_xyz(lamp, "reference")
        return float(delta_e_2000(xyz, reference, white).mean())
    assert rgb_error("D65", white_d65) < 0.05 < 1.0 < rgb_error("FL11", white_fl11)
    reference = report.patch_xyz("A", "reference")
    assert float(np.max(delta_e_2000(reference, reference, report._white("A")))) == 0.0


def test_accuracy_table_changes_when_the_lamps_change(monkeypatch):
    first = report._accuracy(quick=True, progress=False)
    monkeypatch.setattr(report, "ACCURACY_LAMPS", ("D65", "A", "FL11"))
    second = report._accuracy(quick=True, progress=False)
    assert list(first) == ["D65", "A", "FL2"] and list(second) == ["D65", "A", "FL11"]
    np.testing.assert_array_equal(first["A"]["rgb"], second["A"]["rgb"])
    assert not np.allclose(first["FL2"]["rgb"], second["FL11"]["rgb"])


def test_pareto_front_keeps_exactly_the_rows_no_other_beats():
    rows = [Row("s", name, seconds, 0.0, 0.0, error) for name, seconds, error in
            [("a", 1.0, 0.0), ("b", 0.5, 0.2), ("c", 0.7, 0.1), ("d", 0.6, 0.3), ("e", 0.1, 5.0), ("f", 0.2, 6.0)]]
    assert [row.method for row in pareto_front(rows)] == ["a", "c", "b", "e"]
    assert fastest_within(rows, "s", 0.25).method == "b" and fastest_within(rows, "s", 1e-3).method == "a"
    assert fastest_within(rows, "other", 1.0) is None


def test_autos_picks_on_the_benchmark_scenes_keep_their_tolerance():
    # The chart rings auto's pick at each tolerance: on every benchmark scene its measured largest
    # ΔE2000 (over the whole image, not auto's 24×24 probe) stays within that tolerance.
    scenes = benchmark_scenes(48)
    rows = {(row.scene, row.method): row for row in _method_rows(scenes, 1, False)}
    checked = 0
    for name, picks in auto_picks(scenes).items():
        for tolerance, pick in picks.items():
            if (name, pick) in rows:  # a pick at a setting the benchmark does not time has no row
                assert rows[name, pick].max <= tolerance, (name, tolerance, pick, rows[name, pick].max)
                checked += 1
    assert checked >= 2 * len(scenes)
