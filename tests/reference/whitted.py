"""Plain-numpy Whitted tracer: the oracle of the recursion, written from docs/equation.md ("Recursion"), not from the kernel.

Per spectral sample λ and camera ray (one through each pixel centre, docs/scene.md "Pixels"):

    I_λ(x, V) = E_λ(x) + I_aλ k_a O_dλ + Σ_p S_p f_att,p I_pλ [ k_d O_dλ (N·L_p) + W_p(θ, λ) (R_p·V)^n ]
              + k_r W_r(θ_v, λ) I_λ(x, R_v) + k_t [ F(θ_v, λ) I_λ(x, R_v) + (1 − F(θ_v, λ)) e^(−σ_λ d) I_λ(x, T_v(λ)) ]

and B_λ for a ray that meets nothing. The tree is expanded breadth first over arrays of rays. A ray either carries all
the samples at once (its geometry does not depend on λ: camera rays, mirror rays, refraction by a constant n) or one
sample alone (after a refraction by a dispersive n(λ), docs/methods.md "Recursion"): a batch holds ``lam`` (K, J)
sample indices and ``weight`` (K, J) path weights, J the sample count or 1.

Conventions, each from the documents:

- N is turned to face the viewer (two-sided shading); θ_v is the angle between V and N, R_v = 2(N·V)N − V.
- Entering or leaving a dielectric is told by the sign of d·N_outward: η = 1/n entering, n leaving (air outside);
  F = ½(r_s² + r_p²) with the r_s, r_p of docs/equation.md, 1 beyond the critical angle;
  T = η d + (η cos θ_v − cos θ_t) N.
- A ray travels in the medium whose surface it last crossed; every length d travelled inside an absorbing dielectric
  weighs e^(−σ_λ d) (the transmitted segment of the equation, and the internally reflected ones after it).
- A path stops after ``max_depth`` bounces (the camera ray is depth 0; its children depth 1), and a branch whose
  largest weight over the samples it carries is below ``min_weight`` is traced to the surface it meets (what it sees
  there counts) but spawns no branches of its own.
- Shadow rays run straight from the point to the light: an opaque surface (k_t = 0) blocks it; a dielectric surface
  passes k_t (1 − F) at the light ray's own angle (η by the same sign rule: a straight chord can meet total internal
  reflection where it leaves), and e^(−σ d) over the length inside.
- The mirror ray R_v of a material that is both mirror and dielectric carries k_r W_r + k_t F: one branch.
- A ray leaving a surface never meets that surface at its own origin: a sphere's other root is −2 (o − c)·d, a plane is
  skipped; no offset is used. A shadow ray starts at the point too, unless ``shadow_lift`` asks for the parallel shift
  a renderer makes to leave its surface. Pixels whose path changes under a small tilt of the camera ray
  (``stable_pixels``) are where another ray caster's rounding may take another path.

- Every ray carries a cone (docs/scene.md, "Textures"): a camera ray's width is 0 at the eye and grows by the pixel's
  angle 2 tan(fov/2)/H per unit length (orthographic: the pixel's height, not growing); a mirror bounce off a surface of
  curvature κ (1/r on a sphere hit from outside, −1/r from inside, 0 on a plane) adds 2κ × width to its growth, a
  refraction of η makes it η × growth − (1 − η) κ width; the width carries over every bounce.

Spheres and planes only; checker textures on planes (A where ⌊u/s⌋ + ⌊v/s⌋ is even, docs/scene.md "Textures"), each
box-filtered over the cone's footprint width / |cos θ| (cos θ between the ray and the plane's normal).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from spectral_phong.validation.numpy_fresnel import fresnel_exact, fresnel_schlick
from spectral_phong.validation.numpy_phong import attenuation

from spectral_phong.colorimetry import integration_weights
from spectral_phong.geometry import Plane, Sphere
from spectral_phong.grid import REFERENCE_GRID, WavelengthGrid
from spectral_phong.illumination import PointLight

from .raycast import camera_rays

__all__ = ["Samples", "WhittedImage", "band_average", "grid_samples", "method_samples", "stable_pixels", "whitted"]


@dataclass(frozen=True)
class Samples:
    """Every spectrum of a scene at S samples: wavelengths (S,) nm; weights (S, 3) XYZ per unit radiance; per material
    (M, S) diffuse O_d, the specular's n and k, emission E × intensity, the dielectric's n and σ; light (P, S) I_p ×
    intensity; ambient (S,) and background (S,) × intensity; checker {material: (A (S,), B (S,), side)}."""

    wavelengths: np.ndarray
    weights: np.ndarray
    diffuse: np.ndarray
    specular_n: np.ndarray
    specular_k: np.ndarray
    emission: np.ndarray
    refraction_n: np.ndarray
    absorption: np.ndarray
    light: np.ndarray
    ambient: np.ndarray
    background: np.ndarray
    checker: dict

    @property
    def dispersive(self) -> np.ndarray:
        """(M,) whether a material's n varies over these samples: its refraction splits a path per sample."""
        return np.ptp(self.refraction_n, axis=1) > 0.0


def _per_material(scene, values) -> np.ndarray:
    return np.array([values(m) for m in scene.materials]).reshape(len(scene.materials), -1)


def grid_samples(scene, grid: WavelengthGrid = REFERENCE_GRID) -> Samples:
    """Every spectrum on ``grid`` (Spectrum.on_grid: linear between data, lines as hats). The XYZ weights are
    k c̄ Δλ with the scene white (docs/colorimetry.md); off the 1 nm grid each channel is balanced so that the white
    integrates to its 1 nm XYZ (docs/methods.md, grid)."""
    size, zeros = grid.size, np.zeros(grid.size)
    white = scene.white().on_grid(grid)
    weights = integration_weights(grid, scene.render.observer, white)
    if grid != REFERENCE_GRID:
        weights = weights * (scene.white_xyz() / (white @ weights))

    def ior(m, part):
        return m.ior.on_grid(grid)[part] if m.ior is not None else zeros

    checker = {}
    for index, m in enumerate(scene.materials):
        if m.texture is not None:
            checker[index] = _checker(m, lambda spectrum: spectrum.on_grid(grid))
    return Samples(
        wavelengths=np.asarray(grid.wavelengths, dtype=float),
        weights=weights,
        diffuse=_per_material(scene, lambda m: m.diffuse.on_grid(grid)),
        specular_n=_per_material(scene, lambda m: ior(m, 0)),
        specular_k=_per_material(scene, lambda m: ior(m, 1)),
        emission=_per_material(scene, lambda m: m.emission.on_grid(grid) * m.emission_intensity if m.emits else zeros),
        refraction_n=_per_material(scene, lambda m: m.refraction_ior.on_grid(grid)[0] if m.refraction_ior is not None
                                   else np.ones(size)),
        absorption=_per_material(scene, lambda m: m.absorption.on_grid(grid) if m.absorption is not None else zeros),
        light=np.array([light.spectrum.on_grid(grid) * light.intensity for light in scene.lights]).reshape(-1, size),
        ambient=scene.ambient.spectrum.on_grid(grid) * scene.ambient.intensity,
        background=scene.background.spectrum.on_grid(grid) * scene.background.intensity,
        checker=checker,
    )


def method_samples(scene, sampling, emitted) -> Samples:
    """The Samples of a method's own SpectralSampling and EmittedSpectra (its nodes, weights and sampled spectra:
    methods.spectra_for), with each dielectric's n and σ read at its wavelengths (linear between their data)."""
    wavelengths = np.asarray(sampling.wavelengths, dtype=float)
    size = wavelengths.size
    textured = [index for index, m in enumerate(scene.materials) if m.texture is not None]
    checker = {}
    for t, index in enumerate(textured):
        side = _checker(scene.materials[index], lambda spectrum: np.zeros(size))[2]
        checker[index] = (sampling.texture_basis[t, 0], sampling.texture_basis[t, 1], side)

    def refraction(m):
        i = m.refraction_ior
        return np.interp(wavelengths, i.wavelengths, i.n) if i is not None else np.ones(size)

    return Samples(
        wavelengths=wavelengths,
        weights=np.asarray(sampling.cmf_weights, dtype=float),
        diffuse=np.asarray(sampling.diffuse, dtype=float),
        specular_n=np.asarray(sampling.ior_n, dtype=float),
        specular_k=np.asarray(sampling.ior_k, dtype=float),
        emission=np.asarray(emitted.emission, dtype=float),
        refraction_n=_per_material(scene, refraction),
        absorption=_per_material(scene, lambda m: m.absorption.at(wavelengths) if m.absorption is not None else np.zeros(size)),
        light=np.asarray(sampling.light_spd, dtype=float).reshape(-1, size),
        ambient=np.asarray(sampling.ambient_spd, dtype=float),
        background=np.asarray(emitted.background, dtype=float),
        checker=checker,
    )


def _checker(material, sample):
    """(A, B, side) of a checker material: its two spectra through ``sample`` and the squares' side in plane units."""
    texture = material.texture
    if not texture.nearest or texture.rank != 2 or texture.shape != (2, 2):
        raise NotImplementedError(f"the oracle reads checker textures only, not {texture.name}")
    first, second = texture.basis
    return sample(first), sample(second), 1.0 / (2.0 * texture.plane_repeat)


# ------------------------------------------------------------------------------------------------------------ hashing ---

def _mix(*parts) -> np.ndarray:
    """splitmix64 of the parts, combined in order (uint64 arrays, broadcast): the signature of an event."""
    with np.errstate(over="ignore"):
        h = np.uint64(0x9E3779B97F4A7C15)
        for part in parts:
            part = np.asarray(part)
            part = part if part.dtype == np.uint64 else part.astype(np.int64).astype(np.uint64)
            z = (part ^ h) + np.uint64(0x9E3779B97F4A7C15)
            z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
            z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
            h = z ^ (z >> np.uint64(31))
        return np.asarray(h, dtype=np.uint64)


# ---------------------------------------------------------------------------------------------------------- geometry ---

def _dot(a, b):
    return np.einsum("...c,...c->...", a, b)


def _unit(v):
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


@dataclass(frozen=True)
class _Shapes:
    spheres: list  # (object index, centre (3,), radius)
    planes: list  # (object index, point (3,), unit normal (3,))
    material: np.ndarray  # (O,) material of each object


def _shapes(scene) -> _Shapes:
    spheres, planes = [], []
    for index, shape in enumerate(scene.objects):
        if isinstance(shape, Sphere):
            spheres.append((index, np.asarray(shape.center, dtype=float), float(shape.radius)))
        elif isinstance(shape, Plane):
            planes.append((index, np.asarray(shape.point, dtype=float), _unit(np.asarray(shape.normal, dtype=float))))
        else:
            raise NotImplementedError("the oracle traces spheres and planes only")
    return _Shapes(spheres, planes, np.array([shape.material for shape in scene.objects], dtype=np.int64))


def _sphere_roots(origins, directions, centre, radius, own):
    """The two roots t of |o + t d − c| = r (nan on a miss) for unit d; where the ray starts on this sphere (``own``)
    the root at its origin is dropped exactly: the other one is −2 (o − c)·d."""
    oc = origins - centre
    b = _dot(oc, directions)
    disc = b * b - (_dot(oc, oc) - radius * radius)
    root = np.sqrt(np.where(disc >= 0.0, disc, np.nan))
    near, far = -b - root, -b + root
    other = -2.0 * b
    near = np.where(own, np.nan, near)
    far = np.where(own, other, far)
    return near, far


def _nearest(shapes, origins, directions, source):
    """Distance (inf on a miss) and object index (−1) of the first surface along each ray."""
    t = np.full(origins.shape[0], np.inf)
    hit = np.full(origins.shape[0], -1, dtype=np.int64)
    with np.errstate(invalid="ignore", divide="ignore"):
        for index, centre, radius in shapes.spheres:
            near, far = _sphere_roots(origins, directions, centre, radius, source == index)
            candidate = np.where(near > 0.0, near, np.where(far > 0.0, far, np.inf))
            closer = candidate < t
            t, hit = np.where(closer, candidate, t), np.where(closer, index, hit)
        for index, point, normal in shapes.planes:
            candidate = _dot(point - origins, normal) / _dot(directions, normal)
            candidate = np.where((candidate > 0.0) & (source != index), candidate, np.inf)
            closer = candidate < t
            t, hit = np.where(closer, candidate, t), np.where(closer, index, hit)
    return t, hit


def _outward_normals(scene, shapes, points, hit):
    normals = np.zeros_like(points)
    for index, centre, radius in shapes.spheres:
        on = hit == index
        normals[on] = (points[on] - centre) / radius
    for index, _, normal in shapes.planes:
        normals[hit == index] = normal
    return normals


# ----------------------------------------------------------------------------------------------------------- fresnel ---

def dielectric_fresnel(cos_i, eta):
    """F = ½(r_s² + r_p²) at an interface of η = n₁/n₂ seen at cos θ_i, and cos θ_t (F = 1, cos θ_t = 0 beyond the
    critical angle): docs/equation.md, "Recursion"."""
    sin2_t = eta * eta * (1.0 - cos_i * cos_i)
    total = sin2_t >= 1.0
    cos_t = np.sqrt(np.maximum(1.0 - sin2_t, 0.0))
    with np.errstate(invalid="ignore", divide="ignore"):
        r_s = (eta * cos_i - cos_t) / (eta * cos_i + cos_t)
        r_p = (cos_i - eta * cos_t) / (cos_i + eta * cos_t)
    return np.where(total, 1.0, 0.5 * (r_s * r_s + r_p * r_p)), np.where(total, 0.0, cos_t)


def _specular_fresnel(material, cos, n, k):
    """The specular's F(θ, λ) (docs/equation.md, "Specular weight"): Schlick with F0 of n + ik, or exact."""
    if material.specular == "schlick":
        return fresnel_schlick(cos, n, k)
    return fresnel_exact(cos, n, k)


# -------------------------------------------------------------------------------------------------------------- rays ---

@dataclass(frozen=True)
class _Batch:
    pixel: np.ndarray  # (K,)
    lam: np.ndarray  # (K, J) sample indices
    weight: np.ndarray  # (K, J)
    origin: np.ndarray  # (K, 3)
    direction: np.ndarray  # (K, 3) unit
    medium: np.ndarray  # (K,) material the ray travels in (−1: air)
    source: np.ndarray  # (K,) object it leaves (−1: the camera)
    code: np.ndarray  # (K,) uint64 hash of the path's branches
    width: np.ndarray  # (K,) the ray cone's width at its origin
    spread: np.ndarray  # (K,) its growth per unit length
    last: np.ndarray  # (K,) bool: its weight is under min_weight, so it spawns no branches

    def take(self, keep):
        return _Batch(*(getattr(self, f)[keep] for f in ("pixel", "lam", "weight", "origin", "direction", "medium", "source",
                                                           "code", "width", "spread", "last")))


def _shadow_transmittance(scene, shapes, samples, point, to_light, distance, source, lam):
    """(K, J) straight-line transmittance of the shadow ray from ``point`` towards a light ``distance`` away, and a
    (K,) hash of which surfaces it meets (its signature)."""
    k, j = lam.shape
    transmitted = np.ones((k, j))
    blocked = np.zeros(k, dtype=bool)
    pattern = np.zeros(k, dtype=np.uint64)
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        crossings = []  # (object index, t (K,), outward normal (K, 3)) of every crossing in (0, distance)
        for index, centre, radius in shapes.spheres:
            near, far = _sphere_roots(point, to_light, centre, radius, source == index)
            for t in (near, far):
                inside = (t > 0.0) & (t < distance)
                normal = (point + np.where(inside, t, 0.0)[:, None] * to_light - centre) / radius
                crossings.append((index, np.where(inside, t, np.nan), normal))
        for index, plane_point, normal in shapes.planes:
            t = _dot(plane_point - point, normal) / _dot(to_light, normal)
            inside = (t > 0.0) & (t < distance) & (source != index)
            crossings.append((index, np.where(inside, t, np.nan), np.broadcast_to(normal, point.shape)))
        entered = {}
        for index, t, normal in crossings:
            crossed = np.isfinite(t)
            if not crossed.any():
                continue
            pattern = np.where(crossed, _mix(pattern, index), pattern)
            m = shapes.material[index]
            material = scene.materials[m]
            if material.k_t == 0.0:
                blocked |= crossed
                continue
            cos = _dot(to_light, normal)
            eta = np.where((cos < 0.0)[:, None], 1.0 / samples.refraction_n[m][lam], samples.refraction_n[m][lam])
            fresnel, _ = dielectric_fresnel(np.abs(cos)[:, None], eta)
            transmitted = np.where(crossed[:, None], transmitted * material.k_t * (1.0 - fresnel), transmitted)
            entering = crossed & (cos < 0.0)
            start = entered.get(index, np.full(k, np.nan))
            entered[index] = np.where(entering, t, start)
            leaving = crossed & (cos >= 0.0)
            length = np.where(leaving, t - np.where(np.isfinite(start), start, 0.0), np.nan)
            sigma = samples.absorption[m][lam]
            absorbed = np.where(sigma > 0.0, np.exp(-sigma * np.where(np.isfinite(length), length, 0.0)[:, None]), 1.0)
            transmitted = np.where(leaving[:, None], transmitted * absorbed, transmitted)
        for index, start in entered.items():  # entered a half-space and never left it before the light
            if any(index == sphere[0] for sphere in shapes.spheres):
                continue
            m = shapes.material[index]
            open_ = np.isfinite(start)
            sigma = samples.absorption[m][lam]
            length = np.where(open_, distance - np.where(open_, start, 0.0), 0.0)
            absorbed = np.where(sigma > 0.0, np.exp(-sigma * length[:, None]), 1.0)
            transmitted = np.where(open_[:, None], transmitted * absorbed, transmitted)
    transmitted[blocked] = 0.0
    return transmitted, _mix(pattern, blocked)


def _odd_share(x, box):
    """The share of [x − box/2, x + box/2] where ⌊x⌋ is odd: the square wave's integral, y/2 minus a triangle wave, at
    the box's ends over its width (⌊x⌋ mod 2 itself for an empty box)."""
    def integral(y):
        return 0.5 * y - 0.5 * (1.0 - np.abs(np.mod(y, 2.0) - 1.0))

    with np.errstate(invalid="ignore", divide="ignore"):
        share = (integral(x + 0.5 * box) - integral(x - 0.5 * box)) / box
    return np.where(box > 0.0, share, np.mod(np.floor(x), 2.0))


def _checker_share(scene, points, hit, material_index, side, footprint):
    """(K,) the share of a checker's B squares (⌊u/side⌋ + ⌊v/side⌋ odd, plane texture units) in a box of ``footprint``
    scene units about each point: B where exactly one of ⌊u/side⌋, ⌊v/side⌋ is odd, the two independent in a box."""
    share = np.zeros(points.shape[0])
    for index, o in enumerate(scene.objects):
        on = hit == index
        if not on.any() or o.material != material_index:
            continue
        if not isinstance(o, Plane):
            raise NotImplementedError("the oracle reads checker textures on planes only")
        u_axis, v_axis = o.texture_axes()
        offsets = points[on] - np.asarray(o.point, dtype=float)
        u, v = offsets @ u_axis / o.texture_scale, offsets @ v_axis / o.texture_scale
        box = footprint[on] / o.texture_scale / side
        odd_u, odd_v = _odd_share(u / side, box), _odd_share(v / side, box)
        share[on] = odd_u * (1.0 - odd_v) + odd_v * (1.0 - odd_u)
    return share


def _direct(scene, shapes, samples, batch, points, normal, to_viewer, hit, m_hit, shadow_lift, footprint):
    """(K, J) I_aλ k_a O_dλ + Σ_p S_p f_att,p I_pλ [k_d O_dλ (N·L_p) + W_p(θ, λ) (R_p·V)^n] (docs/equation.md), a checker
    read over ``footprint`` (K,) scene units, and a (K,) hash of its discontinuities (the side of each light, the
    shadow pattern)."""
    lam = batch.lam
    out = np.zeros(lam.shape)
    events = np.zeros(lam.shape[0], dtype=np.uint64)
    for m in np.unique(m_hit):
        material = scene.materials[m]
        rows = np.flatnonzero(m_hit == m)
        if material.k_a == 0.0 and material.k_d == 0.0 and material.k_s == 0.0:
            continue
        lm = lam[rows]
        if m in samples.checker:
            first, second, side = samples.checker[m]
            share = _checker_share(scene, points[rows], hit[rows], m, side, footprint[rows])[:, None]
            diffuse = (1.0 - share) * first[lm] + share * second[lm]
        else:
            diffuse = samples.diffuse[m][lm]
        term = samples.ambient[lm] * material.k_a * diffuse
        n_vec, v_vec, p = normal[rows], to_viewer[rows], points[rows]
        for index, light in enumerate(scene.lights):
            if isinstance(light, PointLight):
                offset = np.asarray(light.position, dtype=float) - p
                distance = np.linalg.norm(offset, axis=-1)
                to_light = offset / distance[:, None]
                model = light.attenuation
                f_att = attenuation(model.model, model.c1, model.c2, model.c3, distance)
            else:
                to_light = np.broadcast_to(_unit(np.asarray(light.direction, dtype=float)), p.shape)
                distance = np.full(rows.size, np.inf)
                f_att = np.ones(rows.size)
            n_dot_l = _dot(n_vec, to_light)
            lit = n_dot_l > 0.0
            events[rows] = _mix(events[rows], index, lit)
            if light.shadows:
                if shadow_lift > 0.0:
                    lift = shadow_lift * (1.0 + np.abs(p).max(axis=1))
                    start, source = p + lift[:, None] * n_vec, np.full(rows.size, -1)
                else:
                    start, source = p, hit[rows]
                visibility, pattern = _shadow_transmittance(scene, shapes, samples, start, to_light, distance, source, lm)
                events[rows] = _mix(events[rows], np.where(lit, pattern, 0))
            else:
                visibility = np.ones(lm.shape)
            mirror = 2.0 * n_dot_l[:, None] * n_vec - to_light
            lobe = np.maximum(_dot(mirror, v_vec), 0.0) ** material.shininess
            if material.model == "normalized":
                lobe = lobe * np.maximum(n_dot_l, 0.0) * (material.shininess + 2.0) / 2.0
            cos = np.clip(n_dot_l, 0.0, 1.0)[:, None]
            if material.specular == "constant":
                fresnel = np.ones(lm.shape)
            else:
                fresnel = _specular_fresnel(material, cos, samples.specular_n[m][lm], samples.specular_k[m][lm])
            body = 1.0 - fresnel if material.diffuse_fresnel else 1.0
            radiance = material.k_d * diffuse * body * np.maximum(n_dot_l, 0.0)[:, None] + material.k_s * fresnel * lobe[:, None]
            term = term + np.where(lit[:, None], visibility * f_att[:, None] * samples.light[index][lm] * radiance, 0.0)
        out[rows] = term
    return out, events


@dataclass(frozen=True)
class WhittedImage:
    """radiance (H, W, S) at the samples' wavelengths; xyz (H, W, 3) = radiance · weights; signature (H, W) uint64 hash
    of every path's discrete events (surfaces met, shadow patterns, branches dropped)."""

    radiance: np.ndarray
    xyz: np.ndarray
    signature: np.ndarray
    wavelengths: np.ndarray


def _camera(scene):
    camera = scene.camera
    settings = scene.render
    if settings.samples_per_pixel != 1:
        raise NotImplementedError("the oracle traces one ray per pixel")
    origins, directions = camera_rays(camera.position, camera.look_at, camera.up, camera.fov_deg, settings.width, settings.height,
                                      orthographic=camera.type == "orthographic", ortho_height=camera.height)
    return np.array(origins, dtype=float).reshape(-1, 3), np.array(directions, dtype=float).reshape(-1, 3)


def _camera_cone(scene):
    """(width, spread) of a camera ray's cone: 0 and a pixel's angle 2 tan(fov/2)/H, or orthographic a pixel's height
    and 0."""
    camera, height = scene.camera, scene.render.height
    if camera.type == "orthographic":
        return camera.height / height, 0.0
    return 0.0, 2.0 * np.tan(np.radians(camera.fov_deg) / 2.0) / height


def whitted(scene, samples: Samples | None = None, max_depth: int | None = None, min_weight: float | None = None,
            rays=None, shadow_lift: float = 0.0) -> WhittedImage:
    """The Whitted recursion of ``scene`` at ``samples`` (default: the 1 nm grid), to ``max_depth`` bounces and
    ``min_weight`` (default: the scene's render settings). ``rays``: (origins, directions) (N, 3) in place of the
    camera's pixel rays (N = H·W). A branch spawns no branches of its own where the largest over its samples of its
    weight at the bounce (k_r W_r + k_t F, or k_t (1 − F), times its parent's) is below ``min_weight``; its absorption
    along the segment it then travels does not count towards that weight.
    ``shadow_lift`` > 0 starts each shadow ray shadow_lift (1 + |p|∞) off the point along N instead of exactly at it (the
    light's direction and distance still from the point), as a renderer that lifts its shadow rays does."""
    samples = samples or grid_samples(scene)
    max_depth = scene.render.max_depth if max_depth is None else max_depth
    min_weight = scene.render.min_weight if min_weight is None else min_weight
    shapes = _shapes(scene)
    origins, directions = rays if rays is not None else _camera(scene)
    n_pixels, n_samples = origins.shape[0], samples.wavelengths.size
    radiance = np.zeros(n_pixels * n_samples)
    signature = np.zeros(n_pixels, dtype=np.uint64)

    def add(batch, values, keep=None):
        flat = batch.pixel[:, None] * n_samples + batch.lam
        if keep is not None:
            flat, values = flat[keep], values[keep]
        radiance[:] += np.bincount(flat.ravel(), values.ravel(), minlength=radiance.size)

    def record(batch, events):
        with np.errstate(over="ignore"):
            np.add.at(signature, batch.pixel, _mix(batch.code, events))

    width, spread = _camera_cone(scene)
    shared = _Batch(np.arange(n_pixels), np.broadcast_to(np.arange(n_samples), (n_pixels, n_samples)),
                    np.ones((n_pixels, n_samples)), origins, _unit(directions), np.full(n_pixels, -1), np.full(n_pixels, -1),
                    np.zeros(n_pixels, dtype=np.uint64), np.full(n_pixels, width), np.full(n_pixels, spread),
                    np.zeros(n_pixels, dtype=bool))
    batches = [shared]
    for depth in range(max_depth + 1):
        children = []
        for batch in batches:
            children += _step(scene, shapes, samples, batch, depth < max_depth, min_weight, shadow_lift, add, record)
        batches = [c for c in children if c.pixel.size]
        if not batches:
            break
    values = radiance.reshape(n_pixels, n_samples)
    height, width = scene.render.height, scene.render.width
    if rays is not None and n_pixels != height * width:
        height, width = 1, n_pixels
    return WhittedImage(values.reshape(height, width, n_samples), (values @ samples.weights).reshape(height, width, 3),
                        signature.reshape(height, width), samples.wavelengths)


def _step(scene, shapes, samples, batch, spawn, min_weight, shadow_lift, add, record):
    """Trace one level of ``batch``: add what each ray sees (background, emission, direct light) times its weight and
    return its reflected and transmitted children."""
    t, hit = _nearest(shapes, batch.origin, batch.direction, batch.source)
    in_medium = batch.medium >= 0
    weight = batch.weight
    if in_medium.any():
        sigma = np.where(in_medium[:, None], samples.absorption[np.maximum(batch.medium, 0)[:, None], batch.lam], 0.0)
        with np.errstate(invalid="ignore", over="ignore"):
            weight = np.where(sigma > 0.0, weight * np.exp(-sigma * t[:, None]), weight)
        batch = replace(batch, weight=weight)
    missed = hit < 0
    record(batch.take(missed), np.full(int(missed.sum()), -1))
    add(batch, weight * samples.background[batch.lam], missed)
    batch, t, hit = batch.take(~missed), t[~missed], hit[~missed]
    if not batch.pixel.size:
        return []
    weight = batch.weight
    points = batch.origin + t[:, None] * batch.direction
    outward = _outward_normals(scene, shapes, points, hit)
    to_viewer = -batch.direction
    facing = np.where((_dot(outward, to_viewer) >= 0.0)[:, None], outward, -outward)
    cos_v = np.clip(_dot(facing, to_viewer), 0.0, 1.0)
    m_hit = shapes.material[hit]
    width = batch.width + batch.spread * t  # the cone where it meets the surface
    footprint = np.abs(width) / np.abs(_dot(batch.direction, outward))
    curvature = np.zeros(hit.size)  # seen from the ray: convex from outside a sphere, concave from inside
    for index, _, radius in shapes.spheres:
        on = hit == index
        curvature[on] = np.where(_dot(batch.direction[on], outward[on]) < 0.0, 1.0, -1.0) / radius
    add(batch, weight * samples.emission[m_hit[:, None], batch.lam])
    direct, events = _direct(scene, shapes, samples, batch, points, facing, to_viewer, hit, m_hit, shadow_lift, footprint)
    add(batch, weight * direct)
    events = _mix(hit, events)
    children = []
    k_r = np.array([m.k_r for m in scene.materials])[m_hit]
    k_t = np.array([m.k_t for m in scene.materials])[m_hit]
    mirrored = 2.0 * cos_v[:, None] * facing - to_viewer
    spawning = ~batch.last
    if spawn:
        # The mirror ray R_v carries k_r W_r and, of a dielectric, k_t F: one branch, one direction.
        w_r = np.zeros(weight.shape)
        for m in np.unique(m_hit[k_r > 0.0]):
            material = scene.materials[m]
            rows = np.flatnonzero(m_hit == m)
            lm = batch.lam[rows]
            if material.specular == "constant":
                w_r[rows] = material.k_r
            else:
                w_r[rows] = material.k_r * _specular_fresnel(material, cos_v[rows][:, None], samples.specular_n[m][lm],
                                                             samples.specular_k[m][lm])
        entering = _dot(batch.direction, outward) < 0.0
        n = samples.refraction_n[m_hit[:, None], batch.lam]
        eta = np.where(entering[:, None], 1.0 / n, n)
        fresnel, cos_t = dielectric_fresnel(cos_v[:, None], eta)
        reflected = weight * (w_r + k_t[:, None] * fresnel)
        transmitted = weight * k_t[:, None] * (1.0 - fresnel)
        weak_r = reflected.max(axis=1) < min_weight
        keep_r = spawning & (reflected.max(axis=1) > 0.0)
        events = _mix(events, keep_r & weak_r)
        mirror_spread = batch.spread + 2.0 * curvature * width
        children.append(_Batch(batch.pixel[keep_r], batch.lam[keep_r], reflected[keep_r], points[keep_r], _unit(mirrored[keep_r]),
                               batch.medium[keep_r], hit[keep_r], _mix(batch.code[keep_r], 1), width[keep_r],
                               mirror_spread[keep_r], weak_r[keep_r]))
        glass = k_t > 0.0
        if glass.any():
            splits = glass & samples.dispersive[m_hit] & (batch.lam.shape[1] > 1)
            medium = np.where(entering, m_hit, -1)
            # one direction for the samples of a ray (constant n, or a ray of one sample), else one ray per sample
            whole = glass & ~splits
            direction = eta[:, :1] * batch.direction + (eta[:, :1] * cos_v[:, None] - cos_t[:, :1]) * facing
            weak_t = transmitted.max(axis=1) < min_weight
            keep_t = spawning & whole & (transmitted.max(axis=1) > 0.0)
            events = _mix(events, keep_t & weak_t)
            # Gauss's refraction at a sphere, n₂/s₂ = n₁/s₁ − (n₂ − n₁)/R, for a cone's apex distance s = width/growth.
            refracted_spread = eta * batch.spread[:, None] - (1.0 - eta) * (curvature * width)[:, None]
            children.append(_Batch(batch.pixel[keep_t], batch.lam[keep_t], transmitted[keep_t], points[keep_t],
                                   _unit(direction[keep_t]), medium[keep_t], hit[keep_t], _mix(batch.code[keep_t], 2),
                                   width[keep_t], refracted_spread[keep_t, 0], weak_t[keep_t]))
            if splits.any():
                rows = np.flatnonzero(splits)
                j = batch.lam.shape[1]
                per = eta[rows][:, :, None] * batch.direction[rows][:, None, :] + (
                    eta[rows] * cos_v[rows][:, None] - cos_t[rows])[:, :, None] * facing[rows][:, None, :]
                w = transmitted[rows]
                keep = spawning[rows][:, None] & (w > 0.0)
                dropped = keep & (w < min_weight)
                events[rows] = _mix(events[rows], np.bitwise_xor.reduce(np.where(dropped, _mix(np.arange(j)), np.uint64(0)), axis=1))
                r, s = np.nonzero(keep)
                children.append(_Batch(batch.pixel[rows][r], batch.lam[rows][r, s][:, None], w[r, s][:, None], points[rows][r],
                                       _unit(per[r, s]), medium[rows][r], hit[rows][r],
                                       _mix(batch.code[rows][r], 3, batch.lam[rows][r, s]), width[rows][r],
                                       refracted_spread[rows][r, s], w[r, s] < min_weight))
    record(batch, events)
    return children


def stable_pixels(scene, samples: Samples | None = None, delta: float = 1e-7, image: WhittedImage | None = None,
                  **settings) -> np.ndarray:
    """(H, W) pixels whose path signature is the same for the camera ray and for it tilted by ``delta`` (radians; an
    orthographic camera's shifted by ``delta`` × its height) along ±right and ±up: no silhouette, shadow edge or
    truncation threshold passes within about that of the ray (or of any sample's ray after a dispersive split),
    so rounding in another ray caster's arithmetic cannot change the path there. ``image``: the unperturbed ``whitted``
    image of the same settings, if already traced."""
    samples = samples or grid_samples(scene)
    origins, directions = _camera(scene)
    forward, right, up = scene.camera.basis()
    reference = (image or whitted(scene, samples, rays=(origins, directions), **settings)).signature
    stable = np.ones(reference.shape, dtype=bool)
    for axis in (right, -right, up, -up):
        if scene.camera.type == "orthographic":
            rays = (origins + delta * scene.camera.height * axis, directions)
        else:
            rays = (origins, _unit(directions + delta * axis))
        stable &= whitted(scene, samples, rays=rays, **settings).signature == reference
    return stable


def band_average(radiance, wavelengths, step, spectral_range):
    """(…, B) the radiance box-averaged into bands of ``step`` nm centred on ``spectral_range`` (docs/colorimetry.md,
    "Spectral image"), and the centres (B,)."""
    start, stop = spectral_range
    centres = start + step * np.arange(int(np.floor((stop - start) / step + 1e-9)) + 1)
    band = np.floor((np.asarray(wavelengths) - start) / step + 0.5).astype(np.int64)
    out = np.stack([radiance[..., band == b].mean(axis=-1) for b in range(centres.size)], axis=-1)
    return out, centres
