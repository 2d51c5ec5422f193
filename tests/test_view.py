"""3D views: off-screen screenshots are written and show something; the lobe geometry."""

import subprocess
import sys

import numpy as np
import pytest
from PIL import Image

from spectral_phong.view import lobe_surface


def run_cli(*args, cwd):
    return subprocess.run([sys.executable, "-m", "spectral_phong.cli", *args], cwd=cwd, capture_output=True, text=True)


def test_view_screenshot_is_not_blank(tmp_path):
    scene = tmp_path / "ball.toml"
    scene.write_text('[[lights]]\ntype = "point"\nposition = [2, 3, 5]\n[[materials]]\nname = "m"\n'
                     'diffuse = "colorchecker:red"\n[[objects]]\ntype = "sphere"\ncenter = [0, 0, 0]\nradius = 1.0\nmaterial = "m"\n')
    completed = run_cli("view", "ball.toml", "--screenshot", "shot.png", cwd=tmp_path)
    assert completed.returncode == 0, completed.stderr
    pixels = np.asarray(Image.open(tmp_path / "shot.png").convert("RGB")).astype(float)
    assert pixels.std() > 10  # a lit red sphere on black, not a uniform frame
    reddish = (pixels[..., 0] > pixels[..., 1] + 30).mean()
    assert 0.05 < reddish < 0.9


def test_lobe_screenshot_is_written(tmp_path):
    completed = run_cli("lobe", "--n", "20", "--theta", "30", "--screenshot", "lobe.png", cwd=tmp_path)
    assert completed.returncode == 0, completed.stderr
    assert np.asarray(Image.open(tmp_path / "lobe.png")).std() > 10


def test_lobe_rejects_bad_angles(tmp_path):
    completed = run_cli("lobe", "--theta", "120", "--screenshot", "lobe.png", cwd=tmp_path)
    assert completed.returncode == 2 and "theta" in completed.stderr and not (tmp_path / "lobe.png").exists()


@pytest.mark.parametrize("theta", [0.0, 30.0, 70.0])
def test_lobe_peaks_at_the_mirror_direction(theta):
    points, radius = lobe_surface(40.0, theta, resolution=181)
    peak = points.reshape(-1, 3)[np.argmax(radius)]
    direction = peak / np.linalg.norm(peak)
    mirror = np.array([-np.sin(np.radians(theta)), 0.0, np.cos(np.radians(theta))])
    # The 0.5° × 1° grid misses the exact mirror direction by ≤ 0.5°: cos(0.5°)^40 > 0.998.
    assert radius.max() == pytest.approx(1.0, abs=2e-3)
    assert np.degrees(np.arccos(np.clip(direction @ mirror, -1, 1))) < 1.0


def test_view_colours_a_recursive_scene_by_its_direct_light():
    # A glass sphere with a Fresnel mirror beside it: the preview shades their vertices by direct light alone, as the
    # factorized products give it, whatever the recursion would refuse (the mirror's weight varies with λ).
    import spectral_phong as sp
    from spectral_phong.view import vertex_srgb

    scene = sp.Scene.from_dict({"materials": [{"name": "glass", "k_t": 1.0, "ior": "glass:BK7", "k_d": 0.2},
                                              {"name": "gold", "k_r": 0.8, "k_d": 0.5, "specular": {"fresnel": "conductor",
                                                                                                   "ior": "metal:Au"}}],
                                "objects": [{"type": "sphere", "center": [-1, 0, 0], "radius": 0.5, "material": "glass"},
                                            {"type": "sphere", "center": [1, 0, 0], "radius": 0.5, "material": "gold"}],
                                "lights": [{"position": [0, 0, 5]}]}, source="test")
    assert scene.recursive
    points, normals = np.array([[1.0, 0.0, 0.5]]), np.array([[0.0, 0.0, 1.0]])
    colour = vertex_srgb(scene, points, normals, 1, np.zeros((1, 2)))
    assert colour.shape == (1, 3) and np.all(np.isfinite(colour)) and colour.max() > 0.0
