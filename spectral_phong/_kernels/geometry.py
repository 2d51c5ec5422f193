"""Ray-casting kernels: primary visibility and hard shadows for spheres and planes.

Notation: o ray origin, d unit ray direction, t ray parameter, c sphere centre,
r sphere radius, q a point on a plane, m the plane's unit normal.
"""

import math

import numpy as np

from .._jit import jit, prange

MISS = -1
_SHADOW_OFFSET = 1e-7  # × (1 + |p|): lifts a shadow-ray origin off its own surface


@jit
def _intersect_sphere(ox, oy, oz, dx, dy, dz, cx, cy, cz, r, t_min):
    """Nearest t > t_min of the ray with the sphere, or inf."""
    px, py, pz = ox - cx, oy - cy, oz - cz
    b = px * dx + py * dy + pz * dz
    c = px * px + py * py + pz * pz - r * r
    disc = b * b - c
    if disc < 0.0:
        return math.inf
    # q = -(b + sign(b)·√disc) avoids cancellation; roots are q and c/q.
    q = -(b + math.copysign(math.sqrt(disc), b))
    t_near, t_far = q, (c / q if q != 0.0 else q)
    if t_near > t_far:
        t_near, t_far = t_far, t_near
    if t_near > t_min:
        return t_near
    if t_far > t_min:
        return t_far
    return math.inf


@jit
def _intersect_plane(ox, oy, oz, dx, dy, dz, qx, qy, qz, mx, my, mz, t_min):
    denominator = mx * dx + my * dy + mz * dz
    if abs(denominator) < 1e-15:
        return math.inf
    t = ((qx - ox) * mx + (qy - oy) * my + (qz - oz) * mz) / denominator
    return t if t > t_min else math.inf


@jit
def _nearest_hit(ox, oy, oz, dx, dy, dz, t_min, t_max, spheres, planes):
    """(t, kind, index) of the nearest hit in (t_min, t_max); kind 0 sphere, 1 plane, -1 none."""
    best_t, kind, index = t_max, MISS, MISS
    for s in range(spheres.shape[0]):
        t = _intersect_sphere(ox, oy, oz, dx, dy, dz, spheres[s, 0], spheres[s, 1], spheres[s, 2], spheres[s, 3], t_min)
        if t < best_t:
            best_t, kind, index = t, 0, s
    for s in range(planes.shape[0]):
        t = _intersect_plane(
            ox, oy, oz, dx, dy, dz,
            planes[s, 0], planes[s, 1], planes[s, 2], planes[s, 3], planes[s, 4], planes[s, 5], t_min,
        )
        if t < best_t:
            best_t, kind, index = t, 1, s
    return best_t, kind, index


@jit
def _occluded(ox, oy, oz, dx, dy, dz, t_max, spheres, planes):
    for s in range(spheres.shape[0]):
        if _intersect_sphere(ox, oy, oz, dx, dy, dz, spheres[s, 0], spheres[s, 1], spheres[s, 2], spheres[s, 3], 0.0) < t_max:
            return True
    for s in range(planes.shape[0]):
        t = _intersect_plane(
            ox, oy, oz, dx, dy, dz,
            planes[s, 0], planes[s, 1], planes[s, 2], planes[s, 3], planes[s, 4], planes[s, 5], 0.0,
        )
        if t < t_max:
            return True
    return False


@jit(parallel=True)
def trace_pixels(
    camera, width, height, row_start, row_stop,
    spheres, sphere_material, planes, plane_material,
    light_vectors, light_directional, light_shadows,
    material_id, normal, to_viewer, to_light, light_distance, visibility,
):
    """Geometry pass of ``shading.render``; oracle: tests/reference/raycast.py.

    camera: (16,) origin, forward, right, up (each 3), half-height, aspect, orthographic, 0.
    light_vectors: (P, 3) position of a point light, or unit direction towards a
    directional one. Writes per pixel of rows [row_start, row_stop): material id
    (MISS where the ray escapes), the unit normal facing the viewer, the unit
    vector to the viewer, and per light the unit vector to it, its distance (inf
    if directional) and the shadow factor S (0 or 1).
    """
    half_height, aspect, orthographic = camera[12], camera[13], camera[14] > 0.5
    n_lights = light_vectors.shape[0]
    for row in prange(row_start, row_stop):
        y = (1.0 - 2.0 * (row + 0.5) / height) * half_height
        for column in range(width):
            pixel = (row - row_start) * width + column
            x = (2.0 * (column + 0.5) / width - 1.0) * half_height * aspect
            if orthographic:
                ox = camera[0] + x * camera[6] + y * camera[9]
                oy = camera[1] + x * camera[7] + y * camera[10]
                oz = camera[2] + x * camera[8] + y * camera[11]
                dx, dy, dz = camera[3], camera[4], camera[5]
            else:
                ox, oy, oz = camera[0], camera[1], camera[2]
                dx = camera[3] + x * camera[6] + y * camera[9]
                dy = camera[4] + x * camera[7] + y * camera[10]
                dz = camera[5] + x * camera[8] + y * camera[11]
                length = math.sqrt(dx * dx + dy * dy + dz * dz)
                dx, dy, dz = dx / length, dy / length, dz / length
            t, kind, index = _nearest_hit(ox, oy, oz, dx, dy, dz, 0.0, math.inf, spheres, planes)
            if kind == MISS:
                material_id[pixel] = MISS
                continue
            px, py, pz = ox + t * dx, oy + t * dy, oz + t * dz
            if kind == 0:
                r = spheres[index, 3]
                nx, ny, nz = (px - spheres[index, 0]) / r, (py - spheres[index, 1]) / r, (pz - spheres[index, 2]) / r
                material_id[pixel] = sphere_material[index]
            else:
                nx, ny, nz = planes[index, 3], planes[index, 4], planes[index, 5]
                material_id[pixel] = plane_material[index]
            # Two-sided shading: the normal faces the viewer (-d).
            if nx * dx + ny * dy + nz * dz > 0.0:
                nx, ny, nz = -nx, -ny, -nz
            normal[pixel, 0], normal[pixel, 1], normal[pixel, 2] = nx, ny, nz
            to_viewer[pixel, 0], to_viewer[pixel, 1], to_viewer[pixel, 2] = -dx, -dy, -dz
            lift = _SHADOW_OFFSET * (1.0 + max(abs(px), abs(py), abs(pz)))
            sx, sy, sz = px + lift * nx, py + lift * ny, pz + lift * nz
            for p in range(n_lights):
                if light_directional[p]:
                    lx, ly, lz = light_vectors[p, 0], light_vectors[p, 1], light_vectors[p, 2]
                    distance = math.inf
                else:
                    lx, ly, lz = light_vectors[p, 0] - px, light_vectors[p, 1] - py, light_vectors[p, 2] - pz
                    distance = math.sqrt(lx * lx + ly * ly + lz * lz)
                    if distance > 0.0:
                        lx, ly, lz = lx / distance, ly / distance, lz / distance
                to_light[pixel, p, 0], to_light[pixel, p, 1], to_light[pixel, p, 2] = lx, ly, lz
                light_distance[pixel, p] = distance
                shadowed = False
                if light_shadows[p] and lx * nx + ly * ny + lz * nz > 0.0:
                    shadowed = _occluded(sx, sy, sz, lx, ly, lz, distance, spheres, planes)
                visibility[pixel, p] = 0.0 if shadowed else 1.0
