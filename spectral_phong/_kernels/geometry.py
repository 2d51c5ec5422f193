"""Ray-casting kernels: primary visibility and hard shadows for spheres, planes and meshes.

Notation: o ray origin, d unit ray direction, t ray parameter, c sphere centre,
r sphere radius, q a point on a plane, m the plane's unit normal.

Kernel inputs are named tuples packed on the Python side and documented there once; a kernel
unpacks them before its parallel loop (numba's parfor lowering would copy a named tuple into
the loop, losing the writes through it), and its helpers take the arrays under the same names:
``scene`` a spectral_phong.geometry.TraceScene (camera row with the columns CAMERA_*
below, sphere rows SPHERE_*, plane rows PLANE_*, the lights), ``mesh`` the
spectral_phong.geometry.MeshArrays of every mesh triangle with its BVH, ``out`` a
spectral_phong.geometry.GeometryBuffer.
"""

import math

import numpy as np

from .._jit import PARALLEL_TASKS, borrowed, jit
from .bvh import _STACK, any_triangle, nearest_triangle

MISS = -1
# Columns of the camera row: origin, forward, right and up (3 each), tan(fov/2) or half the
# orthographic height, width/height, and 1 for an orthographic camera.
CAMERA_ORIGIN, CAMERA_FORWARD, CAMERA_RIGHT, CAMERA_UP = 0, 3, 6, 9
CAMERA_HALF_HEIGHT, CAMERA_ASPECT, CAMERA_ORTHOGRAPHIC = 12, 13, 14
CAMERA_COLUMNS = 15
# Sphere rows: centre (3), radius, then for textures the unit pole w (3), the unit seam direction s (3) ⟂ w
# and the texture's repeat (0: untextured, no texture coordinates computed).
SPHERE_CENTRE, SPHERE_RADIUS, SPHERE_POLE, SPHERE_SEAM, SPHERE_REPEAT, SPHERE_COLUMNS = 0, 3, 4, 7, 10, 11
# Plane rows: a point (3), the unit normal (3), and the u and v axes (3 each) scaled to texture repeats per unit.
PLANE_POINT, PLANE_NORMAL, PLANE_U, PLANE_V, PLANE_COLUMNS = 0, 3, 6, 9, 12
SHADING_FLAT, SHADING_GOURAUD, SHADING_PHONG = 0, 1, 2
_SHADOW_OFFSET = 1e-7  # × (1 + |p|): lifts a shadow-ray origin off its own surface


# A culling tile is _TILE × _TILE pixels; its rays sit in columns k = _TILE i + j of
# (component, k) scratch arrays, so that loops over k vectorise.
_TILE_SHIFT = 4
_TILE = 1 << _TILE_SHIFT
_TILE_PIXELS = _TILE * _TILE


@jit(inline=True)
def _sphere_t(ox, oy, oz, dx, dy, dz, cx, cy, cz, r, t_min):
    """Nearest t > t_min of the ray with the sphere, or inf (branch-free: loops over rays vectorise)."""
    px, py, pz = ox - cx, oy - cy, oz - cz
    b = px * dx + py * dy + pz * dz
    c = px * px + py * py + pz * pz - r * r
    disc = b * b - c
    # q = -(b + sign(b)·√disc) avoids cancellation; roots are q and c/q.
    q = -(b + math.copysign(math.sqrt(max(disc, 0.0)), b))
    other = c / q if q != 0.0 else q
    t_near, t_far = min(q, other), max(q, other)
    t = t_near if t_near > t_min else (t_far if t_far > t_min else math.inf)
    return t if disc >= 0.0 else math.inf


@jit(inline=True)
def _plane_t(ox, oy, oz, dx, dy, dz, planes, s, t_min):
    """t > t_min where the ray meets plane s, or inf (branch-free)."""
    mx, my, mz = planes[s, PLANE_NORMAL], planes[s, PLANE_NORMAL + 1], planes[s, PLANE_NORMAL + 2]
    denominator = mx * dx + my * dy + mz * dz
    qx, qy, qz = planes[s, PLANE_POINT], planes[s, PLANE_POINT + 1], planes[s, PLANE_POINT + 2]
    t = ((qx - ox) * mx + (qy - oy) * my + (qz - oz) * mz) / denominator
    return t if (abs(denominator) >= 1e-15) & (t > t_min) else math.inf


@jit(inline=True)
def _shadow_lift(px, py, pz):
    return _SHADOW_OFFSET * (1.0 + max(abs(px), abs(py), abs(pz)))


@jit(inline=True)
def _shadow_rays(
    points, n_points, point_pixels, light_vectors, light_directional, light_shadows, spheres, shadow_candidates,
    shadow_counts, planes, edges, order, node_min, node_max, child, leaf, has_mesh, stack, rays, reach,
    lit, to_light, light_distance, visibility,
):
    """Per light: unit vector to it, distance (inf if directional) and shadow factor S at each of
    points[:, :n_points] (rows: point, then the geometric normal it is lifted along), written at
    entry point_pixels[i] of the buffers. Spheres shadow_candidates[p, :shadow_counts[p]] are the
    only occluders tested; rays, reach (2, n) and lit (n,) are scratch."""
    for p in range(light_vectors.shape[0]):
        directional = light_directional[p] != 0
        qx, qy, qz = light_vectors[p, 0], light_vectors[p, 1], light_vectors[p, 2]
        cast = light_shadows[p] != 0
        for i in range(n_points):
            px, py, pz, gx, gy, gz = points[0, i], points[1, i], points[2, i], points[3, i], points[4, i], points[5, i]
            vx, vy, vz = qx - px, qy - py, qz - pz
            distance = math.sqrt(vx * vx + vy * vy + vz * vz)
            inverse = 1.0 / distance if distance > 0.0 else 0.0
            lx, ly, lz = (qx, qy, qz) if directional else (vx * inverse, vy * inverse, vz * inverse)
            distance = math.inf if directional else distance
            lift = _shadow_lift(px, py, pz)
            rays[0, i], rays[1, i], rays[2, i] = px + lift * gx, py + lift * gy, pz + lift * gz
            rays[3, i], rays[4, i], rays[5, i] = lx, ly, lz
            # A shadow ray is cast only towards a light in front of the surface; reach −1 blocks nothing.
            reach[0, i] = distance
            reach[1, i] = distance if cast & (lx * gx + ly * gy + lz * gz > 0.0) else -1.0
            lit[i] = 1.0
        for c in range(shadow_counts[p]):
            s = shadow_candidates[p, c]
            cx, cy, cz, r = (
                spheres[s, SPHERE_CENTRE],
                spheres[s, SPHERE_CENTRE + 1],
                spheres[s, SPHERE_CENTRE + 2],
                spheres[s, SPHERE_RADIUS],
            )
            for i in range(n_points):
                t = _sphere_t(rays[0, i], rays[1, i], rays[2, i], rays[3, i], rays[4, i], rays[5, i], cx, cy, cz, r, 0.0)
                lit[i] = 0.0 if t < reach[1, i] else lit[i]
        for s in range(planes.shape[0]):
            for i in range(n_points):
                t = _plane_t(rays[0, i], rays[1, i], rays[2, i], rays[3, i], rays[4, i], rays[5, i], planes, s, 0.0)
                lit[i] = 0.0 if t < reach[1, i] else lit[i]
        for i in range(n_points):
            if (
                has_mesh
                and lit[i] > 0.0
                and reach[1, i] > 0.0
                and any_triangle(
                    rays[0, i], rays[1, i], rays[2, i], rays[3, i], rays[4, i], rays[5, i], reach[1, i], edges,
                    order, node_min, node_max, child, leaf, stack,
                )
            ):
                lit[i] = 0.0
            pixel = point_pixels[i]
            to_light[pixel, p, 0], to_light[pixel, p, 1], to_light[pixel, p, 2] = rays[3, i], rays[4, i], rays[5, i]
            light_distance[pixel, p] = reach[0, i]
            visibility[pixel, p] = lit[i]


@jit
def _shadow_candidates(points, n_points, light_vectors, light_directional, spheres, candidates, counts):
    """Per light, the spheres that may block a shadow ray from any of points[0:3, :n_points].

    The rays start within lift of a point p and run to the light (or to infinity along
    a directional light's vector l). With c, ρ the centre and radius of the points'
    bounding box, every point of such a ray, (1 − τ) p + τ q + e, lies within ρ + lift
    of the segment (1 − τ) c + τ q (q the light; for a directional light the ray c + τ l),
    so a sphere farther than its radius plus ρ + lift from that segment is skipped.
    """
    low_x = low_y = low_z = math.inf
    high_x = high_y = high_z = -math.inf
    for i in range(n_points):
        low_x, high_x = min(low_x, points[0, i]), max(high_x, points[0, i])
        low_y, high_y = min(low_y, points[1, i]), max(high_y, points[1, i])
        low_z, high_z = min(low_z, points[2, i]), max(high_z, points[2, i])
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
            vx, vy, vz = spheres[s, SPHERE_CENTRE] - cx, spheres[s, SPHERE_CENTRE + 1] - cy, spheres[s, SPHERE_CENTRE + 2] - cz
            along = (vx * ex + vy * ey + vz * ez) / length_squared if length_squared > 0.0 else 0.0
            along = max(along, 0.0) if light_directional[p] else min(max(along, 0.0), 1.0)
            wx, wy, wz = vx - along * ex, vy - along * ey, vz - along * ez
            gap = math.sqrt(wx * wx + wy * wy + wz * wz)
            scale = 1.0 + math.sqrt(vx * vx + vy * vy + vz * vz)
            if gap <= (spheres[s, SPHERE_RADIUS] + reach) * (1.0 + 1e-9) + 1e-12 * scale:
                candidates[p, count] = s
                count += 1
        counts[p] = count


@jit(inline=True)
def _ray(camera, x, y):
    """Origin and unit direction of the camera ray through image-plane point (x, y): the image-plane
    offset x·right + y·up moves the origin (orthographic) or tilts the direction (perspective)."""
    orthographic = camera[CAMERA_ORTHOGRAPHIC] > 0.5
    right, up, forward, origin = CAMERA_RIGHT, CAMERA_UP, CAMERA_FORWARD, CAMERA_ORIGIN
    sx = x * camera[right] + y * camera[up]
    sy = x * camera[right + 1] + y * camera[up + 1]
    sz = x * camera[right + 2] + y * camera[up + 2]
    origin_scale = 1.0 if orthographic else 0.0
    tilt = 1.0 - origin_scale
    dx, dy, dz = camera[forward] + tilt * sx, camera[forward + 1] + tilt * sy, camera[forward + 2] + tilt * sz
    inverse = 1.0 / math.sqrt(dx * dx + dy * dy + dz * dz)
    return (
        camera[origin] + origin_scale * sx,
        camera[origin + 1] + origin_scale * sy,
        camera[origin + 2] + origin_scale * sz,
        dx * inverse,
        dy * inverse,
        dz * inverse,
    )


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
    orthographic = camera[CAMERA_ORTHOGRAPHIC] > 0.5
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
        vx, vy, vz = spheres[s, SPHERE_CENTRE] - ox, spheres[s, SPHERE_CENTRE + 1] - oy, spheres[s, SPHERE_CENTRE + 2] - oz
        r = spheres[s, SPHERE_RADIUS]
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


_SPHERE, _PLANE, _TRIANGLE = 0, 1, 2  # kinds of primary hit


@jit(inline=True)
def winding_normal(vertices, a, b, c):
    """Unit normal (b − a) × (c − a) of the triangle abc (out of a closed mesh wound anticlockwise from outside), and
    |(b − a) × (c − a)|."""
    e1x, e1y, e1z = vertices[b, 0] - vertices[a, 0], vertices[b, 1] - vertices[a, 1], vertices[b, 2] - vertices[a, 2]
    e2x, e2y, e2z = vertices[c, 0] - vertices[a, 0], vertices[c, 1] - vertices[a, 1], vertices[c, 2] - vertices[a, 2]
    gx, gy, gz = e1y * e2z - e1z * e2y, e1z * e2x - e1x * e2z, e1x * e2y - e1y * e2x
    length = math.sqrt(gx * gx + gy * gy + gz * gz)
    return gx / length, gy / length, gz / length, length


@jit(inline=True)
def camera_cone(camera, height):
    """(width at the camera, spread per unit of t) of a pixel's ray cone [AkenineMoller2019]: a pixel's height
    2 tan(fov/2) / H as its spread (perspective), or as its width (orthographic)."""
    pixel = 2.0 * camera[CAMERA_HALF_HEIGHT] / height
    if camera[CAMERA_ORTHOGRAPHIC] > 0.5:
        return pixel, 0.0
    return 0.0, pixel


@jit(inline=True)
def _tile_rays(camera, width, height, first_row, first_column, n_rays, rays):
    """Camera rays through the first n_rays pixel centres of the tile at (first_row, first_column):
    pixel (first_row + k // _TILE, first_column + k % _TILE) in column k of rays (rows: origin, unit
    direction). Rows are whole: pixels past the image's right edge get rays too, which the caller ignores."""
    half_height, aspect = camera[CAMERA_HALF_HEIGHT], camera[CAMERA_ASPECT]
    x_step, y_step = 2.0 * half_height * aspect / width, 2.0 * half_height / height
    for k in range(n_rays):
        x = (first_column + (k & (_TILE - 1)) + 0.5) * x_step - half_height * aspect
        y = half_height - (first_row + (k >> _TILE_SHIFT) + 0.5) * y_step
        rays[0, k], rays[1, k], rays[2, k], rays[3, k], rays[4, k], rays[5, k] = _ray(camera, x, y)


@jit(inline=True)
def _tile_nearest(rays, n_rays, spheres, candidates, n_candidates, planes, nearest_t, nearest_kind, nearest_index):
    """Nearest hit (t, kind, index; MISS if none) of each of the first n_rays tile rays among the
    candidate spheres and all planes, one shape at a time over all rays."""
    for k in range(n_rays):
        nearest_t[k], nearest_kind[k], nearest_index[k] = math.inf, MISS, MISS
    for c in range(n_candidates):
        s = candidates[c]
        cx, cy, cz, r = spheres[s, SPHERE_CENTRE], spheres[s, SPHERE_CENTRE + 1], spheres[s, SPHERE_CENTRE + 2], spheres[s, SPHERE_RADIUS]
        for k in range(n_rays):
            t = _sphere_t(rays[0, k], rays[1, k], rays[2, k], rays[3, k], rays[4, k], rays[5, k], cx, cy, cz, r, 0.0)
            closer = t < nearest_t[k]
            nearest_t[k] = t if closer else nearest_t[k]
            nearest_kind[k] = _SPHERE if closer else nearest_kind[k]
            nearest_index[k] = s if closer else nearest_index[k]
    for s in range(planes.shape[0]):
        for k in range(n_rays):
            t = _plane_t(rays[0, k], rays[1, k], rays[2, k], rays[3, k], rays[4, k], rays[5, k], planes, s, 0.0)
            closer = t < nearest_t[k]
            nearest_t[k] = t if closer else nearest_t[k]
            nearest_kind[k] = _PLANE if closer else nearest_kind[k]
            nearest_index[k] = s if closer else nearest_index[k]


@jit(inline=True)
def _surface(
    rays, k, t, kind, hit_index, u, v, spheres, sphere_material, planes, plane_material, vertices, triangles,
    mesh_normals, mesh_material, mesh_shading, mesh_uv, index, material_id, normal, to_viewer, triangle, barycentric,
    uv, footprint, cone_width, cone_spread, hits, column, textured,
):
    """Writes the primary hit of tile ray k at ``index`` of the GeometryBuffer arrays, and its point and
    geometric normal facing the viewer in hits[:, column]; returns whether the ray hit anything. On a textured
    surface the footprint there of the pixel's ray cone, of ``cone_width`` at the camera and ``cone_spread`` per unit
    of t."""
    triangle[index] = -1
    if kind == MISS:
        material_id[index] = MISS
        return False
    dx, dy, dz = rays[3, k], rays[4, k], rays[5, k]
    px, py, pz = rays[0, k] + t * dx, rays[1, k] + t * dy, rays[2, k] + t * dz
    if kind == _SPHERE:
        inverse_r = 1.0 / spheres[hit_index, SPHERE_RADIUS]
        nx = (px - spheres[hit_index, SPHERE_CENTRE]) * inverse_r
        ny = (py - spheres[hit_index, SPHERE_CENTRE + 1]) * inverse_r
        nz = (pz - spheres[hit_index, SPHERE_CENTRE + 2]) * inverse_r
        gx, gy, gz = nx, ny, nz
        material_id[index] = sphere_material[hit_index]
        density = 0.0
        if textured:
            if spheres[hit_index, SPHERE_REPEAT] > 0.0:
                density = sphere_uv(spheres, hit_index, nx, ny, nz, uv, index)
    elif kind == _PLANE:
        nx, ny, nz = planes[hit_index, PLANE_NORMAL], planes[hit_index, PLANE_NORMAL + 1], planes[hit_index, PLANE_NORMAL + 2]
        gx, gy, gz = nx, ny, nz
        material_id[index] = plane_material[hit_index]
        density = 0.0
        if textured:
            density = plane_density(planes, hit_index)
            qx, qy = px - planes[hit_index, PLANE_POINT], py - planes[hit_index, PLANE_POINT + 1]
            qz = pz - planes[hit_index, PLANE_POINT + 2]
            uv[index, 0] = qx * planes[hit_index, PLANE_U] + qy * planes[hit_index, PLANE_U + 1] + qz * planes[hit_index, PLANE_U + 2]
            uv[index, 1] = qx * planes[hit_index, PLANE_V] + qy * planes[hit_index, PLANE_V + 1] + qz * planes[hit_index, PLANE_V + 2]
    else:
        a, b, c = triangles[hit_index, 0], triangles[hit_index, 1], triangles[hit_index, 2]
        e1x, e1y, e1z = vertices[b, 0] - vertices[a, 0], vertices[b, 1] - vertices[a, 1], vertices[b, 2] - vertices[a, 2]
        e2x, e2y, e2z = vertices[c, 0] - vertices[a, 0], vertices[c, 1] - vertices[a, 1], vertices[c, 2] - vertices[a, 2]
        gx, gy, gz = e1y * e2z - e1z * e2y, e1z * e2x - e1x * e2z, e1x * e2y - e1y * e2x
        length = math.sqrt(gx * gx + gy * gy + gz * gz)
        gx, gy, gz = gx / length, gy / length, gz / length
        material_id[index] = mesh_material[hit_index]
        w = 1.0 - u - v
        density = 0.0
        if textured:
            density = triangle_density(mesh_uv, a, b, c, length)
            uv[index, 0] = w * mesh_uv[a, 0] + u * mesh_uv[b, 0] + v * mesh_uv[c, 0]
            uv[index, 1] = w * mesh_uv[a, 1] + u * mesh_uv[b, 1] + v * mesh_uv[c, 1]
        if mesh_shading[hit_index] == SHADING_FLAT:
            nx, ny, nz = gx, gy, gz
        else:
            # Phong shading: interpolate the vertex normals with the barycentric weights.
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
    if textured:
        footprint[index] = cone_footprint(cone_width + cone_spread * t, density, dx, dy, dz, gx, gy, gz)
    # Two-sided shading: the geometric normal decides which side faces the viewer (-d).
    if gx * dx + gy * dy + gz * dz > 0.0:
        nx, ny, nz, gx, gy, gz = -nx, -ny, -nz, -gx, -gy, -gz
    normal[index, 0], normal[index, 1], normal[index, 2] = nx, ny, nz
    to_viewer[index, 0], to_viewer[index, 1], to_viewer[index, 2] = -dx, -dy, -dz
    hits[0, column], hits[1, column], hits[2, column] = px, py, pz
    hits[3, column], hits[4, column], hits[5, column] = gx, gy, gz
    return True


@jit(inline=True)
def sphere_uv(spheres, s, nx, ny, nz, uv, index):
    """Texture coordinates of sphere s at the outward unit normal n: u = φ/2π, φ the angle about its pole w
    from its seam direction s towards e = w × s (eastwards: u grows to the right seen from outside);
    v = 1 − θ/π, θ the angle from w (the pole w is the texture's top row); both times its repeat R. Returns the
    texture coordinates' density there, √(dA_uv / dA) = R / (π r √(2 sin θ)) per scene unit (sin θ floored at 1e-12)."""
    wx, wy, wz = spheres[s, SPHERE_POLE], spheres[s, SPHERE_POLE + 1], spheres[s, SPHERE_POLE + 2]
    sx, sy, sz = spheres[s, SPHERE_SEAM], spheres[s, SPHERE_SEAM + 1], spheres[s, SPHERE_SEAM + 2]
    ex, ey, ez = wy * sz - wz * sy, wz * sx - wx * sz, wx * sy - wy * sx
    turn = math.atan2(nx * ex + ny * ey + nz * ez, nx * sx + ny * sy + nz * sz) / (2.0 * math.pi)
    turn = turn + 1.0 if turn < 0.0 else turn
    cos_theta = min(max(nx * wx + ny * wy + nz * wz, -1.0), 1.0)
    repeat = spheres[s, SPHERE_REPEAT]
    uv[index, 0], uv[index, 1] = turn * repeat, (1.0 - math.acos(cos_theta) / math.pi) * repeat
    sin_theta = max(math.sqrt(1.0 - cos_theta * cos_theta), 1e-12)
    return repeat / (math.pi * spheres[s, SPHERE_RADIUS] * math.sqrt(2.0 * sin_theta))


@jit(inline=True)
def plane_density(planes, s):
    """The texture coordinates' density on plane s, √(|u axis| |v axis|) per scene unit."""
    uu = planes[s, PLANE_U] ** 2 + planes[s, PLANE_U + 1] ** 2 + planes[s, PLANE_U + 2] ** 2
    vv = planes[s, PLANE_V] ** 2 + planes[s, PLANE_V + 1] ** 2 + planes[s, PLANE_V + 2] ** 2
    return math.sqrt(math.sqrt(uu * vv))


@jit(inline=True)
def triangle_density(mesh_uv, a, b, c, doubled_area):
    """The texture coordinates' density on the triangle abc whose |e1 × e2| is ``doubled_area``: √(its area in
    texture coordinates / its area) per scene unit, constant across it."""
    du1, dv1 = mesh_uv[b, 0] - mesh_uv[a, 0], mesh_uv[b, 1] - mesh_uv[a, 1]
    du2, dv2 = mesh_uv[c, 0] - mesh_uv[a, 0], mesh_uv[c, 1] - mesh_uv[a, 1]
    return math.sqrt(abs(du1 * dv2 - dv1 * du2) / doubled_area) if doubled_area > 0.0 else 0.0


@jit(inline=True)
def cone_footprint(width, density, dx, dy, dz, gx, gy, gz):
    """The footprint in texture coordinates of a ray cone of ``width`` meeting a surface of unit normal g along d:
    |width| / |d·g| × density [AkenineMoller2019] (|d·g| floored at 1e-9: grazing, the coarsest filter)."""
    return abs(width) * density / max(abs(dx * gx + dy * gy + dz * gz), 1e-9)


@jit(inline=True)
def tile_set_up(camera, width, height, row_start, row_stop, tile, spheres, candidates):
    """Pixel range of one culling tile, and the spheres its rays may hit written into ``candidates``."""
    half_height, aspect = camera[CAMERA_HALF_HEIGHT], camera[CAMERA_ASPECT]
    tile_columns = (width + _TILE - 1) // _TILE
    first_row = row_start + (tile // tile_columns) * _TILE
    first_column = (tile % tile_columns) * _TILE
    last_row, last_column = min(first_row + _TILE, row_stop), min(first_column + _TILE, width)
    n_candidates = _tile_candidates(
        camera,
        (2.0 * first_column / width - 1.0) * half_height * aspect,
        (2.0 * last_column / width - 1.0) * half_height * aspect,
        (1.0 - 2.0 * last_row / height) * half_height,
        (1.0 - 2.0 * first_row / height) * half_height,
        spheres,
        candidates,
    )
    return first_row, last_row, first_column, last_column, n_candidates


@jit(inline=True)
def _task_tiles(task, tasks, tiles, round_robin):
    """(start, stop, step) of the tiles of one task: a contiguous run (factorized shading splits its
    pixels the same way, so a thread shades what it traced), or every tasks-th tile where a BVH makes
    the cost per tile uneven and contiguous runs would leave a thread idle."""
    if round_robin:
        return task, tiles, tasks
    return task * tiles // tasks, (task + 1) * tiles // tasks, 1


@jit
def trace_pixels(scene, mesh, row_start, row_stop, out, worker, workers):
    """Geometry pass of ``render`` for rows [row_start, row_stop) into ``out``, for a scene without
    a mesh (``mesh`` empty) or textures: _trace_tiles with the BVH calls and texture coordinates
    pruned at compile time, so that a first render does not compile them at all."""
    _trace_tiles(scene, mesh, row_start, row_stop, out, worker, workers, False, False)


@jit
def trace_mesh_pixels(scene, mesh, row_start, row_stop, out, worker, workers):
    """trace_pixels for a scene with a mesh."""
    _trace_tiles(scene, mesh, row_start, row_stop, out, worker, workers, True, False)


@jit
def trace_textured_pixels(scene, mesh, row_start, row_stop, out, worker, workers):
    """trace_pixels for a scene with textures (texture coordinates in ``out.uv``)."""
    _trace_tiles(scene, mesh, row_start, row_stop, out, worker, workers, False, True)


@jit
def trace_textured_mesh_pixels(scene, mesh, row_start, row_stop, out, worker, workers):
    """trace_pixels for a scene with a mesh and textures."""
    _trace_tiles(scene, mesh, row_start, row_stop, out, worker, workers, True, True)


@jit(inline=True)
def _trace_tiles(scene, mesh, row_start, row_stop, out, worker, workers, has_mesh, textured):
    """The geometry pass of rows [row_start, row_stop) into ``out``; oracle: tests/reference/raycast.py.
    ``has_mesh`` and ``textured`` are constants of each caller, so the BVH code and the texture
    coordinates compile only where they run.

    Writes per pixel (see GeometryBuffer): the material id (MISS where the ray escapes),
    the unit shading normal facing the viewer, the unit vector to the viewer, per light the
    vector to it, its distance and S; and for a Gouraud triangle its index and barycentric
    (u, v) (triangle -1 otherwise).

    Tile by tile, tiles dealt to PARALLEL_TASKS tasks by _task_tiles: primary rays test
    only the spheres that survive _tile_candidates, and shadow rays, cast once the
    tile's hits are known, those that survive _shadow_candidates. Spheres and planes
    are tested against all of a tile's rays at once (vectorised); the mesh BVH ray by ray.
    """
    (
        camera, width, height, spheres, sphere_material, planes, plane_material, mesh_normals, mesh_material,
        mesh_shading, mesh_uv, light_vectors, light_directional, light_shadows,
    ) = borrowed(scene)
    vertices, triangles, order, node_min, node_max, child, leaf, edges = borrowed(mesh)
    material_id, normal, to_viewer, to_light, light_distance, visibility, triangle, barycentric, uv, footprint = borrowed(out)
    n_spheres, n_lights = spheres.shape[0], light_vectors.shape[0]
    cone_width, cone_spread = camera_cone(camera, height)
    tiles = ((row_stop - row_start + _TILE - 1) // _TILE) * ((width + _TILE - 1) // _TILE)
    tasks = min(tiles, PARALLEL_TASKS)
    for task in range(worker, tasks, workers):
        candidates = np.empty(n_spheres, dtype=np.int64)
        shadow_candidates = np.empty((n_lights, n_spheres), dtype=np.int64)
        shadow_counts = np.empty(n_lights, dtype=np.int64)
        stack = np.empty(_STACK, dtype=np.int64)
        rays = np.empty((6, _TILE_PIXELS))
        nearest_t = np.empty(_TILE_PIXELS)
        nearest_kind = np.empty(_TILE_PIXELS, dtype=np.int64)
        nearest_index = np.empty(_TILE_PIXELS, dtype=np.int64)
        hits = np.empty((6, _TILE_PIXELS))  # point and geometric normal of each hit of a tile
        hit_pixels = np.empty(_TILE_PIXELS, dtype=np.int64)
        reach = np.empty((2, _TILE_PIXELS))
        lit = np.empty(_TILE_PIXELS)
        for tile in range(*_task_tiles(task, tasks, tiles, has_mesh)):
            first_row, last_row, first_column, last_column, n_candidates = tile_set_up(
                camera, width, height, row_start, row_stop, tile, spheres, candidates
            )
            if n_candidates == 0 and planes.shape[0] == 0 and not has_mesh:
                # Nothing for this tile's rays to hit.
                for row in range(first_row, last_row):
                    for column in range(first_column, last_column):
                        material_id[(row - row_start) * width + column] = MISS
                        triangle[(row - row_start) * width + column] = -1
                continue
            n_rays = (last_row - first_row) << _TILE_SHIFT
            _tile_rays(camera, width, height, first_row, first_column, n_rays, rays)
            _tile_nearest(rays, n_rays, spheres, candidates, n_candidates, planes, nearest_t, nearest_kind, nearest_index)
            n_hits = np.int64(0)  # not the literal 0: that would compile _shadow_candidates a second time
            for row in range(first_row, last_row):
                for column in range(first_column, last_column):
                    k = ((row - first_row) << _TILE_SHIFT) + column - first_column
                    index = (row - row_start) * width + column
                    t, kind, hit_index, u, v = nearest_t[k], nearest_kind[k], nearest_index[k], 0.0, 0.0
                    if has_mesh:
                        t_mesh, hit, u_mesh, v_mesh = nearest_triangle(
                            rays[0, k], rays[1, k], rays[2, k], rays[3, k], rays[4, k], rays[5, k], t, edges,
                            order, node_min, node_max, child, leaf, stack,
                        )
                        if hit >= 0:
                            t, kind, hit_index, u, v = t_mesh, _TRIANGLE, hit, u_mesh, v_mesh
                    if _surface(
                        rays, k, t, kind, hit_index, u, v, spheres, sphere_material, planes, plane_material, vertices,
                        triangles, mesh_normals, mesh_material, mesh_shading, mesh_uv, index, material_id, normal,
                        to_viewer, triangle, barycentric, uv, footprint, cone_width, cone_spread, hits, n_hits, textured,
                    ):
                        hit_pixels[n_hits] = index
                        n_hits += 1
            if n_hits:
                _shadow_candidates(hits, n_hits, light_vectors, light_directional, spheres, shadow_candidates, shadow_counts)
                _shadow_rays(
                    hits, n_hits, hit_pixels, light_vectors, light_directional, light_shadows, spheres,
                    shadow_candidates, shadow_counts, planes, edges, order, node_min, node_max, child,
                    leaf, has_mesh, stack, rays, reach, lit, to_light, light_distance, visibility,
                )


@jit
def trace_points(scene, mesh, points, point_normals, out, worker, workers):
    """Geometry of given surface points (N, 3) with normals (N, 3), e.g. Gouraud vertices, written into
    ``out`` as trace_pixels writes it for pixels (material id and triangle left alone), in chunks of
    _TILE_PIXELS points with every sphere a shadow candidate."""
    (camera, width, height, spheres, sphere_material, planes, plane_material, mesh_normals, mesh_material, mesh_shading,
     mesh_uv, light_vectors, light_directional, light_shadows) = borrowed(scene)
    vertices, triangles, order, node_min, node_max, child, leaf, edges = borrowed(mesh)
    material_id, normal, to_viewer, to_light, light_distance, visibility, triangle, barycentric, uv, footprint = borrowed(out)
    points, point_normals = borrowed((points, point_normals))
    orthographic = camera[CAMERA_ORTHOGRAPHIC] > 0.5
    n_points, n_lights = points.shape[0], light_vectors.shape[0]
    has_mesh = child.shape[0] > 0
    every_sphere = np.empty((n_lights, spheres.shape[0]), dtype=np.int64)
    every_sphere[:] = np.arange(spheres.shape[0])
    every_count = np.full(n_lights, spheres.shape[0], dtype=np.int64)
    for chunk in range(worker, (n_points + _TILE_PIXELS - 1) // _TILE_PIXELS, workers):
        stack = np.empty(_STACK, dtype=np.int64)
        rays = np.empty((6, _TILE_PIXELS))
        reach = np.empty((2, _TILE_PIXELS))
        lit = np.empty(_TILE_PIXELS)
        surface = np.empty((6, _TILE_PIXELS))  # point and normal facing the viewer
        point_index = np.empty(_TILE_PIXELS, dtype=np.int64)
        first = chunk * _TILE_PIXELS
        count = min(_TILE_PIXELS, n_points - first)
        for i in range(count):
            point = first + i
            px, py, pz = points[point, 0], points[point, 1], points[point, 2]
            if orthographic:
                vx, vy, vz = -camera[CAMERA_FORWARD], -camera[CAMERA_FORWARD + 1], -camera[CAMERA_FORWARD + 2]
            else:
                vx, vy, vz = camera[CAMERA_ORIGIN] - px, camera[CAMERA_ORIGIN + 1] - py, camera[CAMERA_ORIGIN + 2] - pz
                length = math.sqrt(vx * vx + vy * vy + vz * vz)
                vx, vy, vz = vx / length, vy / length, vz / length
            nx, ny, nz = point_normals[point, 0], point_normals[point, 1], point_normals[point, 2]
            if nx * vx + ny * vy + nz * vz < 0.0:
                nx, ny, nz = -nx, -ny, -nz
            normal[point, 0], normal[point, 1], normal[point, 2] = nx, ny, nz
            to_viewer[point, 0], to_viewer[point, 1], to_viewer[point, 2] = vx, vy, vz
            surface[0, i], surface[1, i], surface[2, i] = px, py, pz
            surface[3, i], surface[4, i], surface[5, i] = nx, ny, nz
            point_index[i] = point
        _shadow_rays(
            surface, count, point_index, light_vectors, light_directional, light_shadows, spheres, every_sphere,
            every_count, planes, edges, order, node_min, node_max, child, leaf, has_mesh, stack, rays,
            reach, lit, to_light, light_distance, visibility,
        )
