"""Emitters as lights: points drawn on an emitting sphere (uniform in the cone it subtends, by area from inside) or mesh
(by area, each triangle by its share), their densities per solid angle [PharrJakobHumphreys2023] §12.2, and which
emitter a ray has hit. The path tracer and the local model's light loop both draw from here.

Input: ``emitters`` a spectral_phong.methods.emitters.Emitters (per emitter e: its sphere or its triangles with their
cumulative area shares, its area and its material; per sphere and triangle its emitter; render.light_samples).
"""

import math

from .._jit import jit
from .geometry import _SPHERE, _TRIANGLE, SPHERE_CENTRE, SPHERE_RADIUS, _sphere_t, winding_normal

EMITTER_SHRINK = 1e-7  # × the distance: a shadow ray towards an emitter's point stops short of that surface


@jit(inline=True)
def onb(nx, ny, nz):
    """Two unit vectors completing n to a right-handed orthonormal frame [Duff2017]."""
    sign = 1.0 if nz >= 0.0 else -1.0
    a = -1.0 / (sign + nz)
    b = nx * ny * a
    return 1.0 + sign * nx * nx * a, sign * b, -sign * nx, b, sign + ny * ny * a, -ny


@jit(inline=True)
def around(nx, ny, nz, cos_t, sin_t, phi):
    """The unit direction at polar cos_t, sin_t and azimuth phi about unit n."""
    tx, ty, tz, bx, by, bz = onb(nx, ny, nz)
    c, s = math.cos(phi) * sin_t, math.sin(phi) * sin_t
    return c * tx + s * bx + cos_t * nx, c * ty + s * by + cos_t * ny, c * tz + s * bz + cos_t * nz


@jit(inline=True)
def sphere_emitter_pdf(spheres, s, px, py, pz, qx, qy, qz):
    """Density per solid angle, seen from p, of sampling sphere s towards its point q: uniform in the cone it
    subtends from outside, by area from inside or on it."""
    cx, cy, cz, r = spheres[s, SPHERE_CENTRE], spheres[s, SPHERE_CENTRE + 1], spheres[s, SPHERE_CENTRE + 2], spheres[s, SPHERE_RADIUS]
    wx, wy, wz = cx - px, cy - py, cz - pz
    centre2 = wx * wx + wy * wy + wz * wz
    if centre2 > r * r * (1.0 + 1e-9):
        sin2 = r * r / centre2
        cos_max = math.sqrt(max(1.0 - sin2, 0.0))
        return 1.0 / (2.0 * math.pi * (sin2 / (1.0 + cos_max)))
    dx, dy, dz = qx - px, qy - py, qz - pz
    distance2 = dx * dx + dy * dy + dz * dz
    cos_e = abs((qx - cx) * dx + (qy - cy) * dy + (qz - cz) * dz) / (r * math.sqrt(distance2))
    return distance2 / max(cos_e * 4.0 * math.pi * r * r, 1e-300)


@jit(inline=True)
def triangle_emitter_pdf(area, distance2, cos_e):
    """Density per solid angle of sampling a mesh emitter of total ``area`` by area, at distance² and |cos θ_e|."""
    return distance2 / max(cos_e * area, 1e-300)


@jit(inline=True)
def sample_emitter(scene, mesh, emitters, e, px, py, pz, u1, u2):
    """A point q of emitter e drawn from p (u1, u2 uniform): (unit direction to q, distance, density per solid
    angle); a density of 0 where none can be drawn."""
    (camera, width, height, spheres, sphere_material, planes, plane_material, mesh_normals, mesh_material, mesh_shading,
     mesh_uv, light_vectors, light_directional, light_shadows) = scene
    vertices, triangles, order, node_min, node_max, child, leaf, edges = mesh
    (emitter_sphere, emitter_first, emitter_stop, emitter_triangles, emitter_cdf, emitter_area, sphere_emitter,
     triangle_emitter, emitter_material, light_samples) = emitters
    s = emitter_sphere[e]
    if s >= 0:
        cx, cy, cz = spheres[s, SPHERE_CENTRE], spheres[s, SPHERE_CENTRE + 1], spheres[s, SPHERE_CENTRE + 2]
        r = spheres[s, SPHERE_RADIUS]
        wx, wy, wz = cx - px, cy - py, cz - pz
        centre2 = wx * wx + wy * wy + wz * wz
        if centre2 > r * r * (1.0 + 1e-9):
            centre = math.sqrt(centre2)
            sin2 = r * r / centre2
            cos_max = math.sqrt(max(1.0 - sin2, 0.0))
            one_minus = u1 * sin2 / (1.0 + cos_max)  # 1 − cos θ, uniform in [0, 1 − cos θ_max]
            cos_t = 1.0 - one_minus
            sin_t = math.sqrt(max(one_minus * (2.0 - one_minus), 0.0))
            dx, dy, dz = around(wx / centre, wy / centre, wz / centre, cos_t, sin_t, 2.0 * math.pi * u2)
            t = _sphere_t(px, py, pz, dx, dy, dz, cx, cy, cz, r, 0.0)
            if not t < math.inf:
                return dx, dy, dz, 0.0, 0.0
            return dx, dy, dz, t, 1.0 / (2.0 * math.pi * (sin2 / (1.0 + cos_max)))
        z = 1.0 - 2.0 * u1
        ring = math.sqrt(max(1.0 - z * z, 0.0))
        phi = 2.0 * math.pi * u2
        qx, qy, qz = cx + r * ring * math.cos(phi), cy + r * ring * math.sin(phi), cz + r * z
    else:
        first, stop = emitter_first[e], emitter_stop[e]
        low, high = first, stop - 1
        while low < high:  # the triangle whose cell of the cumulative area holds u1
            middle = (low + high) // 2
            if emitter_cdf[middle] <= u1:
                low = middle + 1
            else:
                high = middle
        below = emitter_cdf[low - 1] if low > first else 0.0
        u1 = min(max((u1 - below) / max(emitter_cdf[low] - below, 1e-300), 0.0), 1.0)
        i = emitter_triangles[low]
        a, b, c = triangles[i, 0], triangles[i, 1], triangles[i, 2]
        root = math.sqrt(u1)
        wa, wb = 1.0 - root, u2 * root
        wc = 1.0 - wa - wb
        qx = wa * vertices[a, 0] + wb * vertices[b, 0] + wc * vertices[c, 0]
        qy = wa * vertices[a, 1] + wb * vertices[b, 1] + wc * vertices[c, 1]
        qz = wa * vertices[a, 2] + wb * vertices[b, 2] + wc * vertices[c, 2]
    dx, dy, dz = qx - px, qy - py, qz - pz
    distance2 = dx * dx + dy * dy + dz * dz
    if not distance2 > 0.0:
        return 0.0, 0.0, 1.0, 0.0, 0.0
    distance = math.sqrt(distance2)
    dx, dy, dz = dx / distance, dy / distance, dz / distance
    if s >= 0:
        return dx, dy, dz, distance, sphere_emitter_pdf(spheres, s, px, py, pz, qx, qy, qz)
    gx, gy, gz, _ = winding_normal(vertices, a, b, c)
    cos_e = -(gx * dx + gy * dy + gz * dz)  # a mesh emits on the side its winding faces
    if not cos_e > 0.0:
        return dx, dy, dz, distance, 0.0
    return dx, dy, dz, distance, triangle_emitter_pdf(emitter_area[e], distance2, cos_e)


@jit(inline=True)
def emitter_pdf_at(scene, mesh, emitters, e, px, py, pz, qx, qy, qz, gx, gy, gz):
    """The density sample_emitter gives, from p, to emitter e's point q of unit geometric normal g."""
    (camera, width, height, spheres, sphere_material, planes, plane_material, mesh_normals, mesh_material, mesh_shading,
     mesh_uv, light_vectors, light_directional, light_shadows) = scene
    (emitter_sphere, emitter_first, emitter_stop, emitter_triangles, emitter_cdf, emitter_area, sphere_emitter,
     triangle_emitter, emitter_material, light_samples) = emitters
    s = emitter_sphere[e]
    if s >= 0:
        return sphere_emitter_pdf(spheres, s, px, py, pz, qx, qy, qz)
    dx, dy, dz = qx - px, qy - py, qz - pz
    distance2 = dx * dx + dy * dy + dz * dz
    cos_e = abs(gx * dx + gy * dy + gz * dz) / math.sqrt(distance2)
    return triangle_emitter_pdf(emitter_area[e], distance2, cos_e)


@jit(inline=True)
def hit_emitter(emitters, kind, index):
    """The emitter id of the surface hit (-1: none of the sampled emitters)."""
    (emitter_sphere, emitter_first, emitter_stop, emitter_triangles, emitter_cdf, emitter_area, sphere_emitter,
     triangle_emitter, emitter_material, light_samples) = emitters
    if kind == _SPHERE:
        return sphere_emitter[index]
    if kind == _TRIANGLE:
        return triangle_emitter[index]
    return -1
