"""Plain-numpy oracle for the ray caster: textbook quadratic for spheres, plane equation."""

import numpy as np


def camera_rays(position, look_at, up, fov_deg, width, height, orthographic=False, ortho_height=2.0):
    """Origins and unit directions (H, W, 3) through pixel centres, the formula of docs/scene.md ("Pixels")."""
    forward = np.subtract(look_at, position) / np.linalg.norm(np.subtract(look_at, position))
    right = np.cross(forward, up)
    right /= np.linalg.norm(right)
    true_up = np.cross(right, forward)
    half = ortho_height / 2 if orthographic else np.tan(np.radians(fov_deg) / 2)
    i = np.arange(width) + 0.5
    j = np.arange(height) + 0.5
    x = (2 * i / width - 1) * half * width / height
    y = (1 - 2 * j / height) * half
    xx, yy = np.meshgrid(x, y)
    offsets = xx[..., None] * right + yy[..., None] * true_up
    if orthographic:
        return np.asarray(position) + offsets, np.broadcast_to(forward, offsets.shape)
    directions = forward + offsets
    return np.broadcast_to(np.asarray(position, float), offsets.shape), directions / np.linalg.norm(directions, axis=-1, keepdims=True)


def hit_sphere(origins, directions, center, radius):
    """Nearest positive t (inf on a miss): t = -b ± √(b² − c) for a unit direction."""
    oc = origins - np.asarray(center)
    b = np.sum(oc * directions, axis=-1)
    c = np.sum(oc * oc, axis=-1) - radius**2
    disc = b * b - c
    root = np.sqrt(np.where(disc >= 0, disc, np.nan))
    near, far = -b - root, -b + root
    t = np.where(near > 0, near, np.where(far > 0, far, np.inf))
    return np.where(disc >= 0, t, np.inf)


def hit_plane(origins, directions, point, normal):
    normal = np.asarray(normal, float) / np.linalg.norm(normal)
    denominator = directions @ normal
    with np.errstate(divide="ignore", invalid="ignore"):
        t = ((np.asarray(point) - origins) @ normal) / denominator
    return np.where(t > 0, t, np.inf)
