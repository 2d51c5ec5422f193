"""Bounding-volume hierarchy over triangles: build, nearest hit, any hit.

Notation: o ray origin, d unit direction, inv 1/d per axis; (u, v) barycentric
weights of vertices 1 and 2 (vertex 0 has 1 − u − v); a triangle's edges record: its vertex a and
its edges b − a and c − a, nine numbers, one row per entry of the leaf order.
"""

import math

import numpy as np

from .._jit import bits_float, float_bits, jit

LEAF_SIZE = 4
_STACK = 256  # traversal stack: nearest_triangle keeps two entries a level, and the build caps the levels below half
_MAX_LEVEL = 120  # levels the build makes at most (a leaf below); ≤ 48 + log2(n) in practice
_MEDIAN_DEPTH = 48  # past this depth every split is at the median: ≤ 48 + log2(n) levels


@jit
def build_bvh(vertices, triangles):
    """Top-down BVH, split at the midpoint of the longest centroid axis (median if degenerate).

    Serves mesh.build_scene_bvh; oracle: brute-force intersection in tests. Returns the
    triangle order, per node its box (min, max), its two children (-1: leaf) and its
    leaf range (start, count) into the order, and the triangles' edges records in that order.
    """
    n = triangles.shape[0]
    lower = np.empty((n, 3))
    upper = np.empty((n, 3))
    centroid = np.empty((n, 3))
    for t in range(n):
        for axis in range(3):
            a, b, c = vertices[triangles[t, 0], axis], vertices[triangles[t, 1], axis], vertices[triangles[t, 2], axis]
            lower[t, axis] = min(a, b, c)
            upper[t, axis] = max(a, b, c)
            centroid[t, axis] = (a + b + c) / 3.0
    order = np.arange(n)
    capacity = max(1, 2 * n)
    node_min = np.empty((capacity, 3))
    node_max = np.empty((capacity, 3))
    child = np.full((capacity, 2), -1, dtype=np.int64)
    leaf = np.zeros((capacity, 2), dtype=np.int64)
    stack = np.empty((_MAX_LEVEL + 8, 4), dtype=np.int64)
    stack[0, 0], stack[0, 1], stack[0, 2], stack[0, 3] = 0, 0, n, 0
    depth, n_nodes = 1, 1
    while depth > 0:
        depth -= 1
        node, start, stop, level = stack[depth, 0], stack[depth, 1], stack[depth, 2], stack[depth, 3]
        c_min = np.full(3, np.inf)
        c_max = np.full(3, -np.inf)
        for axis in range(3):
            node_min[node, axis], node_max[node, axis] = np.inf, -np.inf
        for i in range(start, stop):
            t = order[i]
            for axis in range(3):
                node_min[node, axis] = min(node_min[node, axis], lower[t, axis])
                node_max[node, axis] = max(node_max[node, axis], upper[t, axis])
                c_min[axis] = min(c_min[axis], centroid[t, axis])
                c_max[axis] = max(c_max[axis], centroid[t, axis])
        count = stop - start
        if count <= LEAF_SIZE or level >= _MAX_LEVEL:
            leaf[node, 0], leaf[node, 1] = start, count
            continue
        axis = 0
        for a in range(1, 3):
            if c_max[a] - c_min[a] > c_max[axis] - c_min[axis]:
                axis = a
        split_value = 0.5 * (c_min[axis] + c_max[axis])
        middle = start
        if level < _MEDIAN_DEPTH:
            for i in range(start, stop):
                if centroid[order[i], axis] < split_value:
                    order[i], order[middle] = order[middle], order[i]
                    middle += 1
        if middle == start or middle == stop:
            # All centroids on one side of the midpoint: split at the median instead.
            segment = order[start:stop].copy()
            ranked = np.argsort(centroid[segment, axis])
            order[start:stop] = segment[ranked]
            middle = start + count // 2
        left, right = n_nodes, n_nodes + 1
        n_nodes += 2
        child[node, 0], child[node, 1] = left, right
        stack[depth, 0], stack[depth, 1], stack[depth, 2], stack[depth, 3] = left, start, middle, level + 1
        stack[depth + 1, 0], stack[depth + 1, 1], stack[depth + 1, 2], stack[depth + 1, 3] = right, middle, stop, level + 1
        depth += 2
    return (order, node_min[:n_nodes].copy(), node_max[:n_nodes].copy(), child[:n_nodes].copy(), leaf[:n_nodes].copy(),
            edges_records(vertices, triangles, order))


@jit
def edges_records(vertices, triangles, order):
    """(T, 9) the edges record of triangle order[i] in row i: what intersect_triangle reads, in the order a leaf
    reads it, without the vertex indices."""
    records = np.empty((order.shape[0], 9))
    for i in range(order.shape[0]):
        a, b, c = triangles[order[i], 0], triangles[order[i], 1], triangles[order[i], 2]
        for axis in range(3):
            records[i, axis] = vertices[a, axis]
            records[i, 3 + axis] = vertices[b, axis] - vertices[a, axis]
            records[i, 6 + axis] = vertices[c, axis] - vertices[a, axis]
    return records


@jit(inline=True)
def _inverse(d):
    """1/d for the slab test, ±inf for an axis-parallel ray."""
    return 1.0 / d if d != 0.0 else math.copysign(math.inf, d)


@jit(inline=True)
def _slab(ox, oy, oz, ix, iy, iz, node_min, node_max, node, t_max):
    """Entry distance of the ray into the node's box, or inf if it misses before t_max."""
    t0x, t1x = (node_min[node, 0] - ox) * ix, (node_max[node, 0] - ox) * ix
    t0y, t1y = (node_min[node, 1] - oy) * iy, (node_max[node, 1] - oy) * iy
    t0z, t1z = (node_min[node, 2] - oz) * iz, (node_max[node, 2] - oz) * iz
    near = max(min(t0x, t1x), min(t0y, t1y), min(t0z, t1z), 0.0)
    far = min(max(t0x, t1x), max(t0y, t1y), max(t0z, t1z), t_max)
    return near if near <= far else math.inf


@jit(inline=True)
def intersect_triangle(ox, oy, oz, dx, dy, dz, edges, i, t_min):
    """Möller–Trumbore [MollerTrumbore1997] on edges record i: (t, u, v) of the hit, t = inf on a miss."""
    ax, ay, az = edges[i, 0], edges[i, 1], edges[i, 2]
    e1x, e1y, e1z = edges[i, 3], edges[i, 4], edges[i, 5]
    e2x, e2y, e2z = edges[i, 6], edges[i, 7], edges[i, 8]
    px, py, pz = dy * e2z - dz * e2y, dz * e2x - dx * e2z, dx * e2y - dy * e2x
    det = e1x * px + e1y * py + e1z * pz
    if abs(det) < 1e-300:
        return math.inf, 0.0, 0.0
    inv = 1.0 / det
    sx, sy, sz = ox - ax, oy - ay, oz - az
    u = (sx * px + sy * py + sz * pz) * inv
    if u < 0.0 or u > 1.0:
        return math.inf, 0.0, 0.0
    qx, qy, qz = sy * e1z - sz * e1y, sz * e1x - sx * e1z, sx * e1y - sy * e1x
    v = (dx * qx + dy * qy + dz * qz) * inv
    if v < 0.0 or u + v > 1.0:
        return math.inf, 0.0, 0.0
    distance = (e2x * qx + e2y * qy + e2z * qz) * inv
    return (distance, u, v) if distance > t_min else (math.inf, 0.0, 0.0)


@jit
def nearest_triangle(ox, oy, oz, dx, dy, dz, t_max, edges, order, node_min, node_max, child, leaf, stack):
    """(t, triangle, u, v) of the nearest hit before t_max; triangle -1 on a miss. Front to back, each box tested
    once: of a node's two children the nearer box is entered at once and the farther kept on the stack (pairs of
    node and entry distance), then skipped if a hit nearer than its entry has been found by the time it is reached."""
    if child.shape[0] == 0:
        return t_max, -1, 0.0, 0.0
    ix, iy, iz = _inverse(dx), _inverse(dy), _inverse(dz)
    best, hit, best_u, best_v = t_max, -1, 0.0, 0.0
    if _slab(ox, oy, oz, ix, iy, iz, node_min, node_max, 0, best) == math.inf:
        return best, hit, best_u, best_v
    node, depth = 0, 0
    while True:
        if child[node, 0] < 0:
            for i in range(leaf[node, 0], leaf[node, 0] + leaf[node, 1]):
                t, u, v = intersect_triangle(ox, oy, oz, dx, dy, dz, edges, i, 0.0)
                if t < best:
                    best, hit, best_u, best_v = t, order[i], u, v
        else:
            near, far = child[node, 0], child[node, 1]
            t_near = _slab(ox, oy, oz, ix, iy, iz, node_min, node_max, near, best)
            t_far = _slab(ox, oy, oz, ix, iy, iz, node_min, node_max, far, best)
            if t_far < t_near:
                near, far, t_near, t_far = far, near, t_far, t_near
            if t_near < math.inf:
                if t_far < math.inf:
                    stack[2 * depth], stack[2 * depth + 1] = far, float_bits(t_far)
                    depth += 1
                node = near
                continue
        node = -1
        while depth > 0:
            depth -= 1
            if bits_float(np.uint64(stack[2 * depth + 1])) < best:
                node = stack[2 * depth]
                break
        if node < 0:
            return best, hit, best_u, best_v


@jit
def any_triangle(ox, oy, oz, dx, dy, dz, t_max, edges, order, node_min, node_max, child, leaf, stack):
    """True if any triangle is hit in (0, t_max): the shadow-ray test."""
    if child.shape[0] == 0:
        return False
    ix, iy, iz = _inverse(dx), _inverse(dy), _inverse(dz)
    stack[0] = 0
    depth = 1
    while depth > 0:
        depth -= 1
        node = stack[depth]
        if _slab(ox, oy, oz, ix, iy, iz, node_min, node_max, node, t_max) == math.inf:
            continue
        if child[node, 0] < 0:
            for i in range(leaf[node, 0], leaf[node, 0] + leaf[node, 1]):
                if intersect_triangle(ox, oy, oz, dx, dy, dz, edges, i, 0.0)[0] < t_max:
                    return True
            continue
        stack[depth] = child[node, 0]
        stack[depth + 1] = child[node, 1]
        depth += 2
    return False
