"""3D views: off-screen screenshots are written, at the render's size and mode, and show something; the lobe geometry."""

import math
import os
import stat
import subprocess
import sys

import numpy as np
import pytest
from PIL import Image

from spectral_phong.view import lobe_surface

BALL = ('[render]\nwidth = 96\nheight = 64\n[[lights]]\ntype = "point"\nposition = [2, 3, 5]\n[[materials]]\nname = "m"\n'
        '[[objects]]\ntype = "sphere"\ncenter = [0, 0, 0]\nradius = 1.0\nmaterial = "m"\n')


def run_cli(*args, cwd, **options):
    return subprocess.run([sys.executable, "-m", "spectral_phong.cli", *args], cwd=cwd, capture_output=True, text=True,
                          **options)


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


def test_view_screenshot_has_the_size_of_size_else_of_the_render(tmp_path):
    (tmp_path / "ball.toml").write_text(BALL)
    for extra, size in [(["--size", "160x120"], (160, 120)), ([], (96, 64))]:
        completed = run_cli("view", "ball.toml", "--screenshot", "shot.png", *extra, cwd=tmp_path)
        assert completed.returncode == 0, completed.stderr
        with Image.open(tmp_path / "shot.png") as shot:
            assert shot.size == size


def test_view_screenshot_gets_the_mode_of_a_render_and_leaves_no_temporary(tmp_path):
    (tmp_path / "ball.toml").write_text(BALL)
    completed = run_cli("view", "ball.toml", "--screenshot", "shot.png", cwd=tmp_path, umask=0o027)
    assert completed.returncode == 0, completed.stderr
    assert stat.S_IMODE(os.stat(tmp_path / "shot.png").st_mode) == 0o666 & ~0o027  # as output.atomic_path writes
    assert sorted(path.name for path in tmp_path.iterdir()) == ["ball.toml", "shot.png"]


TRIO = """
[render]
width = 160
height = 120
[camera]
position = [0, 0, 6]
look_at = [0, 0, 0]
fov = 40
[[lights]]
type = "point"
position = [3, 4, 6]
[[materials]]
name = "mirror"
k_a = 0.0
k_d = 0.0
k_s = 0.0
k_r = 1.0
[[materials]]
name = "glass"
k_a = 0.0
k_d = 0.0
k_s = 0.0
k_t = 1.0
ior = "glass:BK7"
[[materials]]
name = "lamp"
k_a = 0.0
k_d = 0.0
k_s = 0.0
emission = "colorchecker:blue"
[[materials]]
name = "wall"
diffuse = "colorchecker:red"
"""
TRIO += "".join(f'[[objects]]\ntype = "sphere"\ncenter = [{x}, 0, 0]\nradius = 0.7\nmaterial = "{name}"\n'
                for x, name in [(-1.6, "mirror"), (0.0, "glass"), (1.6, "lamp")])
TRIO += '[[objects]]\ntype = "plane"\npoint = [0, 0, -2]\nnormal = [0, 0, 1]\nmaterial = "wall"\n'


def test_view_draws_mirrors_glass_and_emitters(tmp_path):
    # Lit by direct light alone, all three spheres (no Phong terms) would be black.
    (tmp_path / "trio.toml").write_text(TRIO)
    completed = run_cli("view", "trio.toml", "--screenshot", "shot.png", cwd=tmp_path)
    assert completed.returncode == 0, completed.stderr
    pixels = np.asarray(Image.open(tmp_path / "shot.png").convert("RGB")).astype(float)

    def centre(x):  # mean colour of 5×5 pixels about the image of (x, 0, 0): 60 px are 6 tan 20° scene units
        column = round(80 + x / (6 * math.tan(math.radians(20))) * 60)
        return pixels[58:63, column - 2:column + 3].reshape(-1, 3).mean(axis=0)

    mirror, glass, lamp = centre(-1.6), centre(0.0), centre(1.6)
    wall = pixels[5:10, 5:10].reshape(-1, 3).mean(axis=0)
    assert mirror.min() > 60  # a metal reflecting a bright sky
    assert glass[0] > glass[1] + 30 and glass[0] > glass[2] + 30 and np.abs(glass - wall).max() > 20  # the red wall, veiled
    assert lamp[2] > lamp[0] + 50 and lamp[2] > lamp[1] + 50  # the emission's blue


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
