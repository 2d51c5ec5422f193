"""The validation suite passes on the renderer, and fails on deliberately broken ones."""

import json
import subprocess
import sys
from dataclasses import replace

import numpy as np
import pytest
from spectral_phong.validation import CHECKS, check, run_all
from spectral_phong.validation.numpy_phong import phong_spectral_radiance

import spectral_phong as sp
from spectral_phong.geometry import trace
from spectral_phong.methods import sampling_for


@pytest.mark.parametrize("name", CHECKS)
def test_validation_check_passes_in_quick_mode(name):
    result = check(name)(quick=True)
    assert result.passed, (result.name, result.measured, result.tolerance, result.detail)
    assert result.name == name


def _numpy_renderer(scene, drop_cosine=False, ignore_shadows=False):
    """A plain-numpy renderer double built on the real geometry pass, with one fault switched on."""
    width, height = scene.render.width, scene.render.height
    g = trace(scene.camera, scene.objects, scene.lights, width, height)
    s = sampling_for(scene, "reference", keep_spectral=False)
    xyz = np.zeros((width * height, 3))
    for index, m in enumerate(scene.materials):
        pixels = g.material_id == index
        to_light, visibility = g.to_light[pixels], g.visibility[pixels]
        normal = g.normal[pixels]
        if ignore_shadows:
            visibility = np.ones_like(visibility)
        radiance = phong_spectral_radiance(
            normal,
            g.to_viewer[pixels],
            to_light,
            visibility,
            np.ones(visibility.shape),
            m.k_a,
            m.k_d,
            m.k_s,
            m.shininess,
            s.diffuse[index],
            s.light_spd,
            s.ambient_spd,
        )
        if drop_cosine:
            # Divide the diffuse part by its N·L: a renderer that forgot Lambert's cosine.
            n_dot_l = np.clip(np.einsum("ic,ipc->ip", normal, to_light), 1e-12, None)
            lit = (np.einsum("ic,ipc->ip", normal, to_light) > 0) * visibility
            radiance = radiance + ((lit * m.k_d * (1.0 / n_dot_l - 1.0) * n_dot_l) @ s.light_spd) * s.diffuse[index]
        xyz[pixels] = radiance @ s.cmf_weights
    return xyz.reshape(height, width, 3)


def _doubled_last_light(scene):
    if len(scene.lights) > 1:
        last = scene.lights[-1]
        scene = replace(scene, lights=(*scene.lights[:-1], replace(last, intensity=2 * last.intensity)))
    return sp.render(scene, "reference", spectral=False).xyz


def _no_ambient(scene):
    return sp.render(replace(scene, ambient=replace(scene.ambient, intensity=0.0)), "reference", spectral=False).xyz


def test_numpy_double_without_faults_passes():
    assert check("lambertian_energy")(quick=True, renderer=_numpy_renderer).passed


@pytest.mark.parametrize(
    "renderer, failing",
    [
        (lambda scene: _numpy_renderer(scene, drop_cosine=True), ["lambertian_energy"]),
        (lambda scene: _numpy_renderer(scene, ignore_shadows=True), ["shadowing"]),
        (_doubled_last_light, ["additivity_of_lights"]),
        (_no_ambient, ["white_furnace", "shadowing"]),
    ],
    ids=["drops cos θ", "ignores shadows", "doubles one light", "drops the ambient"],
)
def test_broken_renderer_fails_the_relevant_checks(renderer, failing):
    for name in failing:
        result = check(name)(quick=True, renderer=renderer)
        assert result.passed is False, (name, result.measured, result.detail)


def test_run_all_reports_every_property():
    names = [r.name for r in run_all(quick=True)]
    assert names == list(CHECKS)


def test_cli_validate_writes_report_and_json(tmp_path):
    completed = subprocess.run(
        [sys.executable, "-m", "spectral_phong.cli", "validate", "--quick", "-o", str(tmp_path), "--json", str(tmp_path / "v.json")],
        capture_output=True,
        text=True,
    )
    assert completed.returncode == 0, completed.stdout + completed.stderr
    assert completed.stdout.strip().splitlines()[-1].startswith(f"{len(CHECKS)} passed, 0 failed")
    records = json.loads((tmp_path / "v.json").read_text())
    assert [r["name"] for r in records] == list(CHECKS)
    assert all(set(r) >= {"name", "measured", "tolerance", "passed", "seconds"} for r in records)
    assert "| lambertian_energy |" in (tmp_path / "validation.md").read_text()


def test_a_validation_script_runs_on_its_own():
    completed = subprocess.run(
        [sys.executable, "-m", "spectral_phong.validation.view_invariance", "--quick"], capture_output=True, text=True
    )
    assert completed.returncode == 0, completed.stderr
    assert [r["name"] for r in json.loads(completed.stdout)] == ["view_orientation_invariance", "viewer_distance_invariance"]
