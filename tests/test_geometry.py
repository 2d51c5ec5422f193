"""The ray caster against a plain-numpy one, and shadows against analytic geometry."""

import numpy as np
import pytest

from spectral_phong.geometry import MISS, Camera, GeometryBuffer, Plane, Sphere, trace
from spectral_phong.illumination import DirectionalLight, PointLight
from spectral_phong.spectra import spectrum

from .reference.raycast import camera_rays, hit_plane, hit_sphere
from .tolerances import GEOMETRY_ABS, SHADOW_EDGE_PIXELS

D65 = spectrum("illuminant:D65")


@pytest.mark.parametrize("orthographic", [False, True])
def test_trace_hits_and_normals_match_numpy_raycast(orthographic):
    camera = Camera(position=(1.0, 2.0, 7.0), look_at=(0.0, 0.0, 0.0), up=(0.0, 1.0, 0.0),
                    type="orthographic" if orthographic else "perspective", fov_deg=35.0, height=5.0)
    spheres = [Sphere((0.0, 0.0, 0.0), 1.0, 0), Sphere((1.5, 0.5, -1.0), 0.7, 1)]
    plane = Plane((0.0, -1.0, 0.0), (0.0, 1.0, 0.0), 2)
    width, height = 48, 32
    light = PointLight((3.0, 4.0, 5.0), D65)
    buffer = trace(camera, (*spheres, plane), (light,), width, height)
    origins, directions = camera_rays(camera.position, camera.look_at, camera.up, 35.0, width, height, orthographic, 5.0)
    ts = np.stack([hit_sphere(origins, directions, s.center, s.radius) for s in spheres]
                  + [hit_plane(origins, directions, plane.point, plane.normal)], axis=-1)
    nearest = np.argmin(ts, axis=-1)
    hit = np.isfinite(ts.min(axis=-1))
    material = np.where(hit, nearest, MISS).ravel()
    np.testing.assert_array_equal(buffer.material_id, material)
    points = origins + ts.min(axis=-1)[..., None] * directions
    normals = np.where(
        (nearest == 2)[..., None], np.array([0.0, 1.0, 0.0]),
        (points - np.array([s.center for s in spheres])[np.minimum(nearest, 1)]) / np.array([1.0, 0.7])[np.minimum(nearest, 1)][..., None],
    ).reshape(-1, 3)
    facing = np.sign(np.sum(normals * -directions.reshape(-1, 3), axis=1))[:, None]
    np.testing.assert_allclose(buffer.normal[hit.ravel()], (normals * facing)[hit.ravel()], atol=GEOMETRY_ABS)
    np.testing.assert_allclose(buffer.to_viewer[hit.ravel()], -directions.reshape(-1, 3)[hit.ravel()], atol=GEOMETRY_ABS)
    to_light = np.array(light.position) - points.reshape(-1, 3)
    distance = np.linalg.norm(to_light, axis=1)
    np.testing.assert_allclose(buffer.light_distance[hit.ravel(), 0], distance[hit.ravel()], atol=GEOMETRY_ABS)


def test_trace_row_bands_equal_the_whole_image():
    camera = Camera()
    objects = (Sphere((0.0, 0.0, 0.0), 1.0, 0),)
    whole = trace(camera, objects, (), 20, 10)
    top, bottom = trace(camera, objects, (), 20, 10, rows=(0, 4)), trace(camera, objects, (), 20, 10, rows=(4, 10))
    np.testing.assert_array_equal(whole.material_id, np.concatenate([top.material_id, bottom.material_id]))
    hit = whole.material_id != MISS  # entries of missed pixels are undefined
    np.testing.assert_array_equal(whole.normal[hit], np.concatenate([top.normal, bottom.normal])[hit])


def test_sphere_shadow_on_plane_lies_where_geometry_says():
    # Directional light along L = (1, 1, 0)/√2 behind a sphere at (0, 1, 0): a ground
    # point p is in shadow iff the ray p + sL passes within r of the centre.
    centre, radius = np.array([0.0, 1.0, 0.0]), 0.5
    to_light = np.array([1.0, 1.0, 0.0]) / np.sqrt(2.0)
    camera = Camera(position=(-1.0, 10.0, 0.0), look_at=(-1.0, 0.0, 0.0), up=(0.0, 0.0, -1.0), type="orthographic", height=4.0)
    width = height = 96
    objects = (Sphere(tuple(centre), radius, 0), Plane((0.0, 0.0, 0.0), (0.0, 1.0, 0.0), 1))
    buffer = trace(camera, objects, (DirectionalLight(tuple(to_light), D65),), width, height)
    origins, _ = camera_rays(camera.position, camera.look_at, camera.up, 0, width, height, True, 4.0)
    ground = origins.reshape(-1, 3) * np.array([1.0, 0.0, 1.0])
    offset = centre - ground
    along = offset @ to_light
    miss_distance = np.linalg.norm(offset - along[:, None] * to_light, axis=1)
    on_plane = buffer.material_id == 1
    pixel = 4.0 / height
    clear_of_edge = np.abs(miss_distance - radius) > SHADOW_EDGE_PIXELS * pixel * np.sqrt(2.0)
    expected_shadow = (miss_distance < radius) & (along > 0)
    checked = on_plane & clear_of_edge
    assert np.count_nonzero(checked & expected_shadow) > 100
    np.testing.assert_array_equal(buffer.visibility[checked, 0] == 0.0, expected_shadow[checked])


def test_shadows_false_ignores_occluders():
    objects = (Sphere((0.0, 1.0, 0.0), 0.5, 0), Plane((0.0, 0.0, 0.0), (0.0, 1.0, 0.0), 1))
    camera = Camera(position=(0.0, 10.0, 0.01), look_at=(0.0, 0.0, 0.0), type="orthographic", height=4.0)
    buffer = trace(camera, objects, (DirectionalLight((0.0, 1.0, 0.0), D65, shadows=False),), 16, 16)
    assert np.all(buffer.visibility == 1.0)


@pytest.mark.parametrize(
    "kwargs, message",
    [({"look_at": (0.0, 0.0, 6.0)}, "look_at"), ({"up": (0.0, 0.0, 1.0)}, "parallel"), ({"fov_deg": 0.0}, "fov"),
     ({"type": "fisheye"}, "type"), ({"type": "orthographic", "height": -1.0}, "height")],
)
def test_camera_rejects_degenerate_set_ups(kwargs, message):
    with pytest.raises(ValueError, match=message):
        Camera(**kwargs)


@pytest.mark.parametrize("orthographic", [False, True])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_tile_culling_misses_no_sphere(orthographic, seed):
    # Many small spheres straddling tile borders: culled primary rays must hit exactly
    # what brute-force rays hit.
    rng = np.random.default_rng(seed)
    centres = rng.uniform([-3, -2, -4], [3, 2, 1], size=(60, 3))
    radii = rng.uniform(0.02, 0.4, size=60)
    spheres = tuple(Sphere(tuple(c), float(r), i) for i, (c, r) in enumerate(zip(centres, radii)))
    camera = Camera(position=(0.3, 0.5, 8.0), look_at=(0.0, 0.0, 0.0), fov_deg=45.0,
                    type="orthographic" if orthographic else "perspective", height=6.0)
    width, height = 70, 45
    buffer = trace(camera, spheres, (), width, height)
    origins, directions = camera_rays(camera.position, camera.look_at, camera.up, 45.0, width, height, orthographic, 6.0)
    ts = np.stack([hit_sphere(origins, directions, s.center, s.radius) for s in spheres], axis=-1)
    expected = np.where(np.isfinite(ts.min(axis=-1)), np.argmin(ts, axis=-1), MISS).ravel()
    np.testing.assert_array_equal(buffer.material_id, expected)


def _segment_clearance(starts, directions, lengths, centre, radius):
    """Distance from ``centre`` to each segment start + s·direction, s ∈ [0, length], minus the radius."""
    along = np.clip(np.sum((centre - starts) * directions, axis=1), 0.0, lengths)
    return np.linalg.norm(starts + along[:, None] * directions - centre, axis=1) - radius


@pytest.mark.parametrize("seed", [0, 1])
@pytest.mark.parametrize("directional", [False, True])
def test_shadow_culling_misses_no_occluder(seed, directional):
    # A cluster of small spheres over a ground plane, lit from close by: every shadow ray
    # the culled kernel casts must find exactly the occluders that brute force finds.
    rng = np.random.default_rng(seed)
    centres = rng.uniform([-2, 0.1, -2], [2, 1.5, 2], size=(40, 3))
    radii = rng.uniform(0.05, 0.3, size=40)
    spheres = tuple(Sphere(tuple(c), float(r), i) for i, (c, r) in enumerate(zip(centres, radii)))
    plane = Plane((0.0, 0.0, 0.0), (0.0, 1.0, 0.0), len(spheres))
    light = (DirectionalLight((0.4, 1.0, 0.3), D65) if directional else PointLight((0.5, 2.5, 0.5), D65))
    camera = Camera(position=(0.0, 6.0, 6.0), look_at=(0.0, 0.5, 0.0), fov_deg=50.0)
    width, height = 80, 64
    buffer = trace(camera, (*spheres, plane), (light,), width, height)

    origins, directions = camera_rays(camera.position, camera.look_at, camera.up, 50.0, width, height)
    origins, directions = origins.reshape(-1, 3), directions.reshape(-1, 3)
    ts = np.stack([hit_sphere(origins, directions, s.center, s.radius) for s in spheres]
                  + [hit_plane(origins, directions, plane.point, plane.normal)], axis=-1)
    hit = np.argmin(ts, axis=1)
    np.testing.assert_array_equal(buffer.material_id, np.where(np.isfinite(ts.min(axis=1)), hit, MISS))
    lit = (buffer.material_id != MISS) & (np.sum(buffer.normal * buffer.to_light[:, 0], axis=1) > 0.0)
    points = origins[lit] + ts.min(axis=1)[lit, None] * directions[lit]
    to_light = buffer.to_light[lit, 0]
    lengths = np.full(points.shape[0], 1e3) if directional else buffer.light_distance[lit, 0]
    clearances = np.stack([_segment_clearance(points, to_light, lengths, c, r) for c, r in zip(centres, radii)], axis=1)
    clearances[hit[lit][:, None] == np.arange(len(spheres))] = np.inf  # a ray leaving a sphere cannot re-enter it
    decided = np.abs(clearances).min(axis=1) > GEOMETRY_ABS * 1e3  # rays that graze a sphere could go either way
    expected_shadow = (clearances < 0.0).any(axis=1)
    assert np.count_nonzero(expected_shadow & decided) > 100 and np.count_nonzero(~expected_shadow & decided) > 100
    np.testing.assert_array_equal((buffer.visibility[lit, 0] == 0.0)[decided], expected_shadow[decided])


def test_trace_into_a_reused_buffer_equals_fresh_trace():
    camera = Camera()
    objects = (Sphere((0.0, 0.0, 0.0), 1.0, 0), Sphere((0.8, 0.6, -1.0), 0.5, 1))
    lights = (PointLight((3.0, 4.0, 5.0), D65),)
    band = GeometryBuffer.empty(6 * 20, 1)
    for rows in [(0, 6), (6, 10)]:  # the second band is smaller than the buffer
        fresh = trace(camera, objects, lights, 20, 10, rows)
        reused = trace(camera, objects, lights, 20, 10, rows, out=band)
        assert reused.material_id.shape == fresh.material_id.shape
        hit = fresh.material_id != MISS
        np.testing.assert_array_equal(reused.material_id, fresh.material_id)
        for name in ("normal", "to_viewer", "to_light", "light_distance", "visibility"):
            np.testing.assert_array_equal(getattr(reused, name)[hit], getattr(fresh, name)[hit])
    with pytest.raises(ValueError, match="out holds 120 pixels × 1 lights, need 200 × 1"):
        trace(camera, objects, lights, 20, 10, out=band)
