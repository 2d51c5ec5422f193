"""How a method evaluates a scene: its spectra, its cost, and its set-up of direct and recursive renders.

A ``Method`` of the registry holds one strategy; the pipeline asks it for an Illumination and never asks which kind
it is. The sampled strategy shades every spectral sample of a SpectralSampling; hero draws its samples per pixel;
adaptive refines a dispersive refraction on the 1 nm grid; factorized combines precomputed products of spectra.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

from ..grid import REFERENCE_GRID
from ..illumination import ShadingConstants
from ..schema import SceneError
from ..texture import texture_maps
from .emitters import emitter_lights, lit_by_emitters
from .factorized import factorized_terms, scalar_path_weights, texture_ranks
from .path import PathIllumination
from .sampling import EmittedSpectra, SpectralSampling, disperses, hero_cdf, reference_sampling
from .shading import DirectIllumination, FactorizedIllumination, Illumination, SampledIllumination
from .transport import FactorizedTransport, TransportIllumination

if TYPE_CHECKING:
    from ..scene import Scene

__all__ = ["AdaptiveStrategy", "FactorizedStrategy", "HeroStrategy", "SampledStrategy", "Spectra", "Strategy", "has_exact_fresnel"]

Spectra = tuple[SpectralSampling, EmittedSpectra]
_EXACT_FRESNEL_COST = 12.0  # one complex Fresnel evaluation in multiply-adds: the cost model's unit is one
_TYPICAL_TABLE_SIZE = 250  # cos θ samples of a table to FRESNEL_TABLE_ERROR (65 for metal:Ag to 281 for metal:Al)


def has_exact_fresnel(scene: Scene) -> bool:
    return any(m.exact_fresnel for m in scene.materials)


def _lights(scene: Scene) -> int:
    """The lights a shading point takes: the point lights and, in the local model, each emitter draw."""
    return len(scene.lights) + (lit_by_emitters(scene) if scene.render.indirect != "path" else 0)


def _pixels(scene: Scene) -> int:
    settings = scene.render
    return settings.width * settings.height * settings.samples_per_pixel


class Strategy:
    """What a method does with a scene: every entry of the registry has one."""

    def spectra(self, scene: Scene, keep_spectral: bool) -> Spectra:
        """Its spectral samples of the scene, with the EmittedSpectra that recursion adds (keep_spectral: with bands)."""
        raise NotImplementedError

    def cost(self, scene: Scene, samples: int) -> float:
        """Estimated operations of its illumination pass (and set-up) at ``samples`` spectral samples per pixel."""
        raise NotImplementedError

    def refusal(self, scene: Scene) -> str:
        """Why it cannot render the scene ("": it can)."""
        return ""

    def prepare(self, scene: Scene, keep_spectral: bool) -> Illumination:
        """The set-up of one render: direct light, the recursion where the scene has mirrors, glass, emitters or a
        background, or path tracing where render.indirect is "path"."""
        raise NotImplementedError

    def prepare_direct(self, scene: Scene, keep_spectral: bool) -> DirectIllumination:
        """The set-up of the scene's direct light alone, whatever else it has (a preview colours surfaces by it)."""
        raise NotImplementedError

    def prepare_probe(self, scene: Scene) -> Illumination:
        """The set-up of one of auto's probe renders, to XYZ (by default the render's own)."""
        return self.prepare(scene, False)


@dataclass(frozen=True)
class SampledStrategy(Strategy):
    """Every spectral sample of ``sample``'s SpectralSampling shaded per pixel (shade_sampled), or traced through the
    recursion (transport_pixels), a path of scalar weight summing its nodes through the factorized products of the
    same sampling."""

    sample: Callable[[Scene, bool], Spectra]

    def spectra(self, scene: Scene, keep_spectral: bool) -> Spectra:
        return self.sample(scene, keep_spectral)

    def cost(self, scene: Scene, samples: int) -> float:
        """pixels × samples × (4 + 2 per light, × the exact-Fresnel cost where one is used)."""
        fresnel = _EXACT_FRESNEL_COST if has_exact_fresnel(scene) else 1.0
        return _pixels(scene) * samples * (4 + 2 * _lights(scene) * fresnel)

    def prepare(self, scene: Scene, keep_spectral: bool) -> Illumination:
        if scene.render.indirect == "path":
            return PathIllumination.of(scene, self.sample(scene, keep_spectral), **self._path_options(scene))
        if scene.recursive:
            return TransportIllumination.of(scene, self.sample(scene, keep_spectral), keep_spectral,
                                            **self._transport_options(scene))
        return self.prepare_direct(scene, keep_spectral)

    def prepare_probe(self, scene: Scene) -> Illumination:
        """Where factorized is exact on a direct-light scene, the sampled sum is evaluated through the factorized terms
        of the method's own sampling: the same sum in another order (equal to float rounding), and no sampled
        kernel is compiled just to be ruled out."""
        if scene.recursive or scene.render.indirect == "path" or FactorizedStrategy.exactness(scene) is None:
            return self.prepare(scene, False)
        sampling, _ = self.sample(scene, False)
        terms = factorized_terms(scene, False, sampling)
        return FactorizedIllumination(ShadingConstants.of(scene.materials, scene.lights), terms.band_centres,
                                      sampling.wavelengths.size, terms=terms, maps=texture_maps(scene.textures))

    def _transport_options(self, scene: Scene) -> dict[str, object]:
        return {"scalar_paths": True}

    def _path_options(self, scene: Scene) -> dict[str, object]:
        return {}

    def prepare_direct(self, scene: Scene, keep_spectral: bool) -> DirectIllumination:
        sampling, _ = self.sample(scene, keep_spectral)
        return SampledIllumination(ShadingConstants.of(scene.materials, scene.lights), sampling.band_centres,
                                   sampling.wavelengths.size, sampling=sampling, maps=texture_maps(scene.textures))


@dataclass(frozen=True)
class HeroStrategy(SampledStrategy):
    """``render.samples`` wavelengths drawn per pixel by the visible response, each blending two neighbouring samples
    of the 1 nm grid (shade_hero); in the recursion its secondary wavelengths are dropped where a dispersive
    refraction is taken (``policy`` "refraction"), or as soon as the dielectric is hit ("hit", pbrt-v4's)."""

    policy: str = "refraction"

    def prepare_probe(self, scene: Scene) -> Illumination:
        return self.prepare(scene, False)

    def _transport_options(self, scene: Scene) -> dict[str, object]:
        return {"hero_samples": scene.render.samples, "hero_policy": self.policy, "scalar_paths": False}

    def _path_options(self, scene: Scene) -> dict[str, object]:
        return {"hero_samples": scene.render.samples}

    def prepare_direct(self, scene: Scene, keep_spectral: bool) -> DirectIllumination:
        sampling, _ = self.sample(scene, keep_spectral)
        hero_samples = scene.render.samples
        return SampledIllumination(ShadingConstants.of(scene.materials, scene.lights), sampling.band_centres,
                                   2 * hero_samples,  # hero blends two neighbouring samples per point
                                   sampling=sampling, hero_samples=hero_samples, hero_cdf=hero_cdf(sampling.wavelengths),
                                   seed=scene.render.seed, maps=texture_maps(scene.textures))


@dataclass(frozen=True)
class AdaptiveStrategy(SampledStrategy):
    """grid's sampling on the shared paths; where a dielectric disperses, the coarse nodes of the 1 nm grid, and each
    dispersive refraction's 1 nm paths bisected (transport_pixels' adaptive split)."""

    def _transport_options(self, scene: Scene) -> dict[str, object]:
        return {"scalar_paths": True, "refine_dispersion": disperses(scene)}


class FactorizedStrategy(Strategy):
    """XYZ and bands of each spectral product precomputed on the 1 nm grid, combined per pixel with scalar weights
    (shade_factorized); in the recursion, each path node's products times its path's scalar weight
    (transport_nodes), where every path weight is a scalar."""

    def spectra(self, scene: Scene, keep_spectral: bool) -> Spectra:
        """The 1 nm grid's: the products are integrated on it."""
        return reference_sampling(scene, keep_spectral)

    def cost(self, scene: Scene, samples: int) -> float:
        """pixels × outputs × (1 + 2 per light), plus the products' set-up (and the Fresnel tables')."""
        outputs = 3 + _band_count(scene)
        lights = _lights(scene)
        table = _TYPICAL_TABLE_SIZE * (_EXACT_FRESNEL_COST + outputs) if has_exact_fresnel(scene) else 0
        setup = max(1, len(scene.materials)) * max(1, lights) * REFERENCE_GRID.size * (5 * outputs + table)
        return _pixels(scene) * outputs * (1 + 2 * lights) + setup

    def refusal(self, scene: Scene) -> str:
        """Where a path's weight varies with λ (scalar_path_weights), which its products cannot carry, and path mode,
        whose products per sequence of materials are not tabled."""
        if scene.render.indirect == "path":
            return ("global illumination by path tracing needs the products of each path's sequence of materials, which "
                    "factorized does not table")
        return scalar_path_weights(scene)

    def prepare(self, scene: Scene, keep_spectral: bool) -> Illumination:
        if not scene.recursive and scene.render.indirect != "path":
            return self.prepare_direct(scene, keep_spectral)
        why = self.refusal(scene)
        if why:
            raise SceneError(scene.source, "render.method", f"'factorized' sums precomputed products of spectra with scalar "
                                                            f"weights, which cannot describe this scene's paths ({why}): use "
                                                            f"reference, grid, quadrature or hero")
        spectra = reference_sampling(scene, keep_spectral)
        lit, constants = emitter_lights(scene, spectra, ShadingConstants.of(scene.materials, scene.lights))
        return FactorizedTransport.of(scene, self._products(scene, keep_spectral, lit[0], constants), spectra)

    def prepare_direct(self, scene: Scene, keep_spectral: bool) -> FactorizedIllumination:
        """The products on the 1 nm grid, each texture on its fewest basis spectra within the tolerance."""
        return self._products(scene, keep_spectral, None, ShadingConstants.of(scene.materials, scene.lights))

    @staticmethod
    def _products(scene: Scene, keep_spectral: bool, base: SpectralSampling | None, constants: ShadingConstants
                  ) -> FactorizedIllumination:
        """The FactorizedIllumination of the products of ``base``'s lights (the scene's on the 1 nm grid where None)."""
        terms = factorized_terms(scene, keep_spectral, base)
        ranks, error = texture_ranks(scene)
        return FactorizedIllumination(constants, terms.band_centres, REFERENCE_GRID.size, terms=terms,
                                      maps=texture_maps(scene.textures, ranks), texture_error=error)

    @staticmethod
    def exactness(scene: Scene) -> str | None:
        """Why factorized is exact on ``scene``, or None where it is not."""
        if scene.render.indirect == "path" or has_exact_fresnel(scene) or (scene.recursive and scalar_path_weights(scene)):
            return None
        if scene.recursive and not scene.textures:
            return "exact: every path weight is a scalar, so each path node's XYZ of spectral products is summed with it"
        if not scene.textures:
            return "exact: XYZ of each spectral product precomputed"
        ranks, error = texture_ranks(scene)
        return (f"exact but for the textures' projection on {', '.join(map(str, ranks))} basis spectra "
                f"(ΔE2000 ≤ {error:.2g} on their texels, within the tolerance)")


def _band_count(scene: Scene) -> int:
    settings = scene.render
    span = settings.spectral_range_nm[1] - settings.spectral_range_nm[0]
    return int(span / settings.spectral_step_nm + 1) if settings.spectral_step_nm else 0

