"""The factorized method with its geometry pass fused in: one kernel, no per-pixel buffers.

Serves ``shading.render`` for method "factorized"; oracle: trace_pixels followed by
shade_factorized (the same inline functions, with the buffers in between).
"""

import numpy as np

from .._jit import jit, prange
from .bvh import _STACK
from .geometry import _TILE, trace_one, tile_set_up
from .phong import factorized_pixel, light_weights


@jit(parallel=True)
def render_factorized(
    camera, width, height, row_start, row_stop,
    spheres, sphere_material, planes, plane_material, mesh, mesh_normals, mesh_material, mesh_shading,
    light_vectors, light_directional, light_shadows, attenuation, coefficients,
    ambient_term, diffuse_term, diffuse_schlick_term, specular_term, specular_schlick_term,
    diffuse_fresnel_table, specular_fresnel_table, mesh_triangles, vertex_outputs, out,
):
    """Rows [row_start, row_stop) of the image into out (pixels, C); Gouraud triangles interpolate vertex_outputs (V, C)."""
    half_height, aspect = camera[12], camera[13]
    has_mesh = mesh[5].shape[0] > 0
    n_lights = light_vectors.shape[0]
    tiles = ((row_stop - row_start + _TILE - 1) // _TILE) * ((width + _TILE - 1) // _TILE)
    for tile in prange(tiles):
        first_row, last_row, first_column, last_column, candidates, n_candidates = tile_set_up(
            camera, width, height, row_start, row_stop, tile, spheres)
        stack = np.empty(_STACK, dtype=np.int64)
        material_id = np.empty(1, dtype=np.int32)
        normal, to_viewer = np.empty((1, 3)), np.empty((1, 3))
        to_light, light_distance, visibility = np.empty((1, n_lights, 3)), np.empty((1, n_lights)), np.empty((1, n_lights))
        triangle, barycentric = np.empty(1, dtype=np.int64), np.empty((1, 2))
        diffuse_weight, specular_weight, cos_incidence = np.empty(n_lights), np.empty(n_lights), np.empty(n_lights)
        for row in range(first_row, last_row):
            y = (1.0 - 2.0 * (row + 0.5) / height) * half_height
            for column in range(first_column, last_column):
                x = (2.0 * (column + 0.5) / width - 1.0) * half_height * aspect
                pixel = (row - row_start) * width + column
                trace_one(camera, x, y, spheres, candidates, n_candidates, sphere_material, planes, plane_material,
                          mesh, has_mesh, mesh_normals, mesh_material, mesh_shading, light_vectors, light_directional,
                          light_shadows, stack, 0, material_id, normal, to_viewer, to_light, light_distance, visibility,
                          triangle, barycentric)
                m = material_id[0]
                if m < 0:
                    out[pixel, :] = 0.0
                    continue
                if triangle[0] >= 0:
                    # Gouraud: the vertices' illumination, interpolated with the barycentric weights.
                    u, v = barycentric[0, 0], barycentric[0, 1]
                    a, b, c = mesh_triangles[triangle[0], 0], mesh_triangles[triangle[0], 1], mesh_triangles[triangle[0], 2]
                    for k in range(out.shape[1]):
                        out[pixel, k] = (1.0 - u - v) * vertex_outputs[a, k] + u * vertex_outputs[b, k] + v * vertex_outputs[c, k]
                    continue
                light_weights(coefficients[m], attenuation, normal, to_viewer, to_light, light_distance, visibility,
                              0, diffuse_weight, specular_weight, cos_incidence)
                factorized_pixel(m, coefficients, diffuse_weight, specular_weight, cos_incidence, ambient_term,
                                 diffuse_term, diffuse_schlick_term, specular_term, specular_schlick_term,
                                 diffuse_fresnel_table, specular_fresnel_table, out, pixel)
