"""Ray-casting kernels: primary visibility and hard shadows for spheres and planes.

Notation: o ray origin, d unit ray direction, t ray parameter, c sphere centre,
r sphere radius, q a point on a plane, m the plane's unit normal.
"""

import math

import numpy as np

from .._jit import PARALLEL_TASKS, jit, prange
from .bvh import _STACK, any_triangle, nearest_triangle

MISS = -1
SHADING_FLAT, SHADING_GOURAUD, SHADING_PHONG = 0, 1, 2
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


@jit(inline=True)
def _nearest_hit(ox, oy, oz, dx, dy, dz, t_min, t_max, spheres, candidates, n_candidates, planes):
    """(t, kind, index) of the nearest hit in (t_min, t_max) among the candidate spheres and all
    planes; kind 0 sphere, 1 plane, -1 none."""
    best_t, kind, index = t_max, MISS, MISS
    for c in range(n_candidates):
        s = candidates[c]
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


@jit(inline=True)
def _occluded(ox, oy, oz, dx, dy, dz, t_max, spheres, candidates, light, n_candidates, planes, mesh, stack):
    for c in range(n_candidates):
        s = candidates[light, c]
        if _intersect_sphere(ox, oy, oz, dx, dy, dz, spheres[s, 0], spheres[s, 1], spheres[s, 2], spheres[s, 3], 0.0) < t_max:
            return True
    for s in range(planes.shape[0]):
        t = _intersect_plane(
            ox, oy, oz, dx, dy, dz,
            planes[s, 0], planes[s, 1], planes[s, 2], planes[s, 3], planes[s, 4], planes[s, 5], 0.0,
        )
        if t < t_max:
            return True
    if mesh[5].shape[0] == 0:
        return False
    return any_triangle(ox, oy, oz, dx, dy, dz, t_max, mesh[0], mesh[1], mesh[2], mesh[3], mesh[4], mesh[5], mesh[6], stack)


@jit(inline=True)
def _shadow_lift(px, py, pz):
    return _SHADOW_OFFSET * (1.0 + max(abs(px), abs(py), abs(pz)))


@jit(inline=True)
def _light_geometry(px, py, pz, nx, ny, nz, light_vectors, light_directional, light_shadows, spheres,
                    shadow_candidates, shadow_counts, planes, mesh, stack, point, to_light, light_distance, visibility):
    """Per light: unit vector to it, distance (inf if directional) and shadow factor at point p, testing
    the spheres shadow_candidates[p, :shadow_counts[p]] as occluders."""
    lift = _shadow_lift(px, py, pz)
    sx, sy, sz = px + lift * nx, py + lift * ny, pz + lift * nz
    for p in range(light_vectors.shape[0]):
        if light_directional[p]:
            lx, ly, lz = light_vectors[p, 0], light_vectors[p, 1], light_vectors[p, 2]
            distance = math.inf
        else:
            lx, ly, lz = light_vectors[p, 0] - px, light_vectors[p, 1] - py, light_vectors[p, 2] - pz
            distance = math.sqrt(lx * lx + ly * ly + lz * lz)
            if distance > 0.0:
                lx, ly, lz = lx / distance, ly / distance, lz / distance
        to_light[point, p, 0], to_light[point, p, 1], to_light[point, p, 2] = lx, ly, lz
        light_distance[point, p] = distance
        shadowed = False
        if light_shadows[p] and lx * nx + ly * ny + lz * nz > 0.0:
            shadowed = _occluded(sx, sy, sz, lx, ly, lz, distance, spheres, shadow_candidates, p, shadow_counts[p],
                                 planes, mesh, stack)
        visibility[point, p] = 0.0 if shadowed else 1.0


@jit
def _shadow_candidates(points, n_points, light_vectors, light_directional, spheres, candidates, counts):
    """Per light, the spheres that may block a shadow ray from any of points[:n_points].

    The rays start within lift of a point p and run to the light (or to infinity along
    a directional light's vector l). With c, ρ the centre and radius of the points'
    bounding box, every point of such a ray, (1 − τ) p + τ q + e, lies within ρ + lift
    of the segment (1 − τ) c + τ q (q the light; for a directional light the ray c + τ l),
    so a sphere farther than its radius plus ρ + lift from that segment is skipped.
    """
    low_x = low_y = low_z = math.inf
    high_x = high_y = high_z = -math.inf
    for i in range(n_points):
        low_x, high_x = min(low_x, points[i, 0]), max(high_x, points[i, 0])
        low_y, high_y = min(low_y, points[i, 1]), max(high_y, points[i, 1])
        low_z, high_z = min(low_z, points[i, 2]), max(high_z, points[i, 2])
    cx, cy, cz = 0.5 * (low_x + high_x), 0.5 * (low_y + high_y), 0.5 * (low_z + high_z)
    spread = 0.5 * math.sqrt((high_x - low_x) ** 2 + (high_y - low_y) ** 2 + (high_z - low_z) ** 2)
    reach = spread + _shadow_lift(max(abs(low_x), abs(high_x)), max(abs(low_y), abs(high_y)), max(abs(low_z), abs(high_z)))
    for p in range(light_vectors.shape[0]):
        if light_directional[p]:
            ex, ey, ez = light_vectors[p, 0], light_vectors[p, 1], light_vectors[p, 2]
        else:
            ex, ey, ez = light_vectors[p, 0] - cx, light_vectors[p, 1] - cy, light_vectors[p, 2] - cz
        length_squared = ex * ex + ey * ey + ez * ez
        count = 0
        for s in range(spheres.shape[0]):
            vx, vy, vz = spheres[s, 0] - cx, spheres[s, 1] - cy, spheres[s, 2] - cz
            along = (vx * ex + vy * ey + vz * ez) / length_squared if length_squared > 0.0 else 0.0
            along = max(along, 0.0) if light_directional[p] else min(max(along, 0.0), 1.0)
            wx, wy, wz = vx - along * ex, vy - along * ey, vz - along * ez
            gap = math.sqrt(wx * wx + wy * wy + wz * wz)
            scale = 1.0 + math.sqrt(vx * vx + vy * vy + vz * vz)
            if gap <= (spheres[s, 3] + reach) * (1.0 + 1e-9) + 1e-12 * scale:
                candidates[p, count] = s
                count += 1
        counts[p] = count


@jit(inline=True)
def _ray(camera, x, y):
    """Origin and unit direction of the camera ray through image-plane point (x, y)."""
    if camera[14] > 0.5:
        ox = camera[0] + x * camera[6] + y * camera[9]
        oy = camera[1] + x * camera[7] + y * camera[10]
        oz = camera[2] + x * camera[8] + y * camera[11]
        return ox, oy, oz, camera[3], camera[4], camera[5]
    dx = camera[3] + x * camera[6] + y * camera[9]
    dy = camera[4] + x * camera[7] + y * camera[10]
    dz = camera[5] + x * camera[8] + y * camera[11]
    length = math.sqrt(dx * dx + dy * dy + dz * dz)
    return camera[0], camera[1], camera[2], dx / length, dy / length, dz / length


@jit
def _tile_candidates(camera, x0, x1, y0, y1, spheres, candidates):
    """Spheres that a ray through the image-plane rectangle [x0, x1] × [y0, y1] may hit.

    Perspective: the tile's rays lie in a cone about its centre ray whose half-angle a
    reaches the corners; a sphere can meet it only if its angular distance θ from the
    axis is at most a plus its angular radius b = asin(r / distance). Both a and b are
    at most π/2, so that is cos θ ≥ cos(a + b) = cos a cos b − sin a sin b: no inverse
    trigonometry per sphere. Orthographic: the rays lie in a cylinder of the tile's
    half-diagonal about the centre ray.
    """
    cx, cy = 0.5 * (x0 + x1), 0.5 * (y0 + y1)
    ox, oy, oz, dx, dy, dz = _ray(camera, cx, cy)
    orthographic = camera[14] > 0.5
    spread, cos_spread = 0.0, 1.0
    for corner in range(4):
        corner_x = x0 if corner < 2 else x1
        corner_y = y0 if corner % 2 == 0 else y1
        if orthographic:
            spread = max(spread, math.sqrt((corner_x - cx) ** 2 + (corner_y - cy) ** 2))
        else:
            _, _, _, ex, ey, ez = _ray(camera, corner_x, corner_y)
            cos_spread = min(cos_spread, ex * dx + ey * dy + ez * dz)
    sin_spread = math.sqrt(max(1.0 - cos_spread * cos_spread, 0.0))
    count = 0
    for s in range(spheres.shape[0]):
        vx, vy, vz, r = spheres[s, 0] - ox, spheres[s, 1] - oy, spheres[s, 2] - oz, spheres[s, 3]
        along = vx * dx + vy * dy + vz * dz
        distance = math.sqrt(vx * vx + vy * vy + vz * vz)
        if orthographic:
            across = math.sqrt(max(distance * distance - along * along, 0.0))
            keep = along >= -r and across <= (r + spread) * (1.0 + 1e-9) + 1e-12
        elif distance <= r:
            keep = True
        else:
            sin_radius = r / distance
            cos_radius = math.sqrt(1.0 - sin_radius * sin_radius)
            keep = along / distance >= cos_spread * cos_radius - sin_spread * sin_radius - 1e-9
        if keep:
            candidates[count] = s
            count += 1
    return count


_TILE = 16  # pixels per side of a culling tile


@jit(inline=True)
def primary_hit(camera, x, y, spheres, candidates, n_candidates, sphere_material, planes, plane_material,
                mesh, has_mesh, mesh_normals, mesh_material, mesh_shading, stack, index,
                material_id, normal, to_viewer, triangle, barycentric):
    """The camera ray through image-plane point (x, y): writes its hit at ``index`` of the buffers and
    returns (hit, point, geometric normal facing the viewer)."""
    ox, oy, oz, dx, dy, dz = _ray(camera, x, y)
    t, kind, hit_index = _nearest_hit(ox, oy, oz, dx, dy, dz, 0.0, math.inf, spheres, candidates, n_candidates, planes)
    triangle[index] = -1
    if has_mesh:
        t_mesh, hit, u, v = nearest_triangle(ox, oy, oz, dx, dy, dz, t, mesh[0], mesh[1], mesh[2], mesh[3], mesh[4], mesh[5], mesh[6], stack)
        if hit >= 0:
            t, kind, hit_index = t_mesh, 2, hit
    if kind == MISS:
        material_id[index] = MISS
        return False, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    px, py, pz = ox + t * dx, oy + t * dy, oz + t * dz
    if kind == 0:
        r = spheres[hit_index, 3]
        nx, ny, nz = (px - spheres[hit_index, 0]) / r, (py - spheres[hit_index, 1]) / r, (pz - spheres[hit_index, 2]) / r
        gx, gy, gz = nx, ny, nz
        material_id[index] = sphere_material[hit_index]
    elif kind == 1:
        nx, ny, nz = planes[hit_index, 3], planes[hit_index, 4], planes[hit_index, 5]
        gx, gy, gz = nx, ny, nz
        material_id[index] = plane_material[hit_index]
    else:
        vertices, triangles = mesh[0], mesh[1]
        a, b, c = triangles[hit_index, 0], triangles[hit_index, 1], triangles[hit_index, 2]
        e1x, e1y, e1z = vertices[b, 0] - vertices[a, 0], vertices[b, 1] - vertices[a, 1], vertices[b, 2] - vertices[a, 2]
        e2x, e2y, e2z = vertices[c, 0] - vertices[a, 0], vertices[c, 1] - vertices[a, 1], vertices[c, 2] - vertices[a, 2]
        gx, gy, gz = e1y * e2z - e1z * e2y, e1z * e2x - e1x * e2z, e1x * e2y - e1y * e2x
        length = math.sqrt(gx * gx + gy * gy + gz * gz)
        gx, gy, gz = gx / length, gy / length, gz / length
        material_id[index] = mesh_material[hit_index]
        if mesh_shading[hit_index] == SHADING_FLAT:
            nx, ny, nz = gx, gy, gz
        else:
            # Phong shading: interpolate the vertex normals with the barycentric weights.
            w = 1.0 - u - v
            nx = w * mesh_normals[a, 0] + u * mesh_normals[b, 0] + v * mesh_normals[c, 0]
            ny = w * mesh_normals[a, 1] + u * mesh_normals[b, 1] + v * mesh_normals[c, 1]
            nz = w * mesh_normals[a, 2] + u * mesh_normals[b, 2] + v * mesh_normals[c, 2]
            length = math.sqrt(nx * nx + ny * ny + nz * nz)
            if length > 0.0:
                nx, ny, nz = nx / length, ny / length, nz / length
            else:
                nx, ny, nz = gx, gy, gz
            if mesh_shading[hit_index] == SHADING_GOURAUD:
                triangle[index] = hit_index
                barycentric[index, 0], barycentric[index, 1] = u, v
    # Two-sided shading: the geometric normal decides which side faces the viewer (-d).
    if gx * dx + gy * dy + gz * dz > 0.0:
        nx, ny, nz, gx, gy, gz = -nx, -ny, -nz, -gx, -gy, -gz
    normal[index, 0], normal[index, 1], normal[index, 2] = nx, ny, nz
    to_viewer[index, 0], to_viewer[index, 1], to_viewer[index, 2] = -dx, -dy, -dz
    return True, px, py, pz, gx, gy, gz


@jit(inline=True)
def tile_set_up(camera, width, height, row_start, row_stop, tile, spheres, candidates):
    """Pixel range of one culling tile, and the spheres its rays may hit written into ``candidates``."""
    half_height, aspect = camera[12], camera[13]
    tile_columns = (width + _TILE - 1) // _TILE
    first_row = row_start + (tile // tile_columns) * _TILE
    first_column = (tile % tile_columns) * _TILE
    last_row, last_column = min(first_row + _TILE, row_stop), min(first_column + _TILE, width)
    n_candidates = _tile_candidates(
        camera,
        (2.0 * first_column / width - 1.0) * half_height * aspect, (2.0 * last_column / width - 1.0) * half_height * aspect,
        (1.0 - 2.0 * last_row / height) * half_height, (1.0 - 2.0 * first_row / height) * half_height,
        spheres, candidates,
    )
    return first_row, last_row, first_column, last_column, n_candidates


@jit(parallel=True)
def trace_pixels(
    camera, width, height, row_start, row_stop,
    spheres, sphere_material, planes, plane_material, mesh, mesh_normals, mesh_material, mesh_shading,
    light_vectors, light_directional, light_shadows,
    material_id, normal, to_viewer, to_light, light_distance, visibility, triangle, barycentric,
):
    """Geometry pass of ``shading.render``; oracle: tests/reference/raycast.py.

    camera: (16,) origin, forward, right, up (each 3), half-height, aspect, orthographic, 0.
    mesh: (vertices, triangles, BVH order, node_min, node_max, child, leaf) of every
    mesh triangle; mesh_normals (V, 3) shading normals, mesh_material and mesh_shading
    per triangle. light_vectors: (P, 3) position of a point light, or unit direction
    towards a directional one. Writes per pixel of rows [row_start, row_stop): the
    material id (MISS where the ray escapes), the unit shading normal facing the viewer,
    the unit vector to the viewer, per light the vector to it, its distance and S; and
    for a Gouraud triangle its index and barycentric (u, v) (triangle -1 otherwise).

    Tile by tile, tiles dealt round-robin to PARALLEL_TASKS tasks: primary rays test
    only the spheres that survive _tile_candidates, and shadow rays, cast once the
    tile's hits are known, those that survive _shadow_candidates.
    """
    n_spheres, n_lights = spheres.shape[0], light_vectors.shape[0]
    half_height, aspect = camera[12], camera[13]
    has_mesh = mesh[5].shape[0] > 0  # skip the BVH calls (and their array reference counting) when empty
    tiles = ((row_stop - row_start + _TILE - 1) // _TILE) * ((width + _TILE - 1) // _TILE)
    tasks = min(tiles, PARALLEL_TASKS)
    for task in prange(tasks):
        candidates = np.empty(n_spheres, dtype=np.int64)
        shadow_candidates = np.empty((n_lights, n_spheres), dtype=np.int64)
        shadow_counts = np.empty(n_lights, dtype=np.int64)
        stack = np.empty(_STACK, dtype=np.int64)
        hits = np.empty((_TILE * _TILE, 6))  # point and geometric normal of each hit of a tile
        hit_pixels = np.empty(_TILE * _TILE, dtype=np.int64)
        for tile in range(task, tiles, tasks):
            first_row, last_row, first_column, last_column, n_candidates = tile_set_up(
                camera, width, height, row_start, row_stop, tile, spheres, candidates)
            if n_candidates == 0 and planes.shape[0] == 0 and not has_mesh:
                # Nothing for this tile's rays to hit.
                for row in range(first_row, last_row):
                    for column in range(first_column, last_column):
                        material_id[(row - row_start) * width + column] = MISS
                        triangle[(row - row_start) * width + column] = -1
                continue
            n_hits = 0
            for row in range(first_row, last_row):
                y = (1.0 - 2.0 * (row + 0.5) / height) * half_height
                for column in range(first_column, last_column):
                    x = (2.0 * (column + 0.5) / width - 1.0) * half_height * aspect
                    index = (row - row_start) * width + column
                    hit, px, py, pz, gx, gy, gz = primary_hit(
                        camera, x, y, spheres, candidates, n_candidates, sphere_material, planes, plane_material,
                        mesh, has_mesh, mesh_normals, mesh_material, mesh_shading, stack, index,
                        material_id, normal, to_viewer, triangle, barycentric)
                    if hit:
                        hits[n_hits, 0], hits[n_hits, 1], hits[n_hits, 2] = px, py, pz
                        hits[n_hits, 3], hits[n_hits, 4], hits[n_hits, 5] = gx, gy, gz
                        hit_pixels[n_hits] = index
                        n_hits += 1
            if n_hits:
                _shadow_candidates(hits, n_hits, light_vectors, light_directional, spheres, shadow_candidates, shadow_counts)
            for h in range(n_hits):
                _light_geometry(hits[h, 0], hits[h, 1], hits[h, 2], hits[h, 3], hits[h, 4], hits[h, 5],
                                light_vectors, light_directional, light_shadows, spheres, shadow_candidates, shadow_counts,
                                planes, mesh, stack, hit_pixels[h], to_light, light_distance, visibility)


@jit(parallel=True)
def trace_points(
    camera, points, point_normals, spheres, planes, mesh, light_vectors, light_directional, light_shadows,
    normal, to_viewer, to_light, light_distance, visibility,
):
    """Geometry of given surface points (Gouraud vertices) as trace_pixels writes it for pixels."""
    orthographic = camera[14] > 0.5
    every_sphere = np.empty((light_vectors.shape[0], spheres.shape[0]), dtype=np.int64)
    every_sphere[:] = np.arange(spheres.shape[0])
    every_count = np.full(light_vectors.shape[0], spheres.shape[0], dtype=np.int64)
    for point in prange(points.shape[0]):
        stack = np.empty(_STACK, dtype=np.int64)
        px, py, pz = points[point, 0], points[point, 1], points[point, 2]
        if orthographic:
            vx, vy, vz = -camera[3], -camera[4], -camera[5]
        else:
            vx, vy, vz = camera[0] - px, camera[1] - py, camera[2] - pz
            length = math.sqrt(vx * vx + vy * vy + vz * vz)
            vx, vy, vz = vx / length, vy / length, vz / length
        nx, ny, nz = point_normals[point, 0], point_normals[point, 1], point_normals[point, 2]
        if nx * vx + ny * vy + nz * vz < 0.0:
            nx, ny, nz = -nx, -ny, -nz
        normal[point, 0], normal[point, 1], normal[point, 2] = nx, ny, nz
        to_viewer[point, 0], to_viewer[point, 1], to_viewer[point, 2] = vx, vy, vz
        _light_geometry(px, py, pz, nx, ny, nz, light_vectors, light_directional, light_shadows, spheres,
                        every_sphere, every_count, planes, mesh, stack, point, to_light, light_distance, visibility)
