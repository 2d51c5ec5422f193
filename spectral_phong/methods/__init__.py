"""Evaluation methods: how a scene's spectra are sampled and shaded, and ``auto``'s choice among them.

The package reads in the order the data flows: ``sampling`` and ``quadrature`` (a scene's spectra at a method's
samples), ``factorized`` (precomputed products of spectra), ``emitters`` (the emitters as lights), ``shading`` (the
Illuminations that shade direct light), ``transport`` (the recursion's set-up), ``path`` (global illumination),
``strategies`` (each method's set-up of a render), ``registry`` (the one list of methods) and ``auto``. Its public names are gathered here.
"""

from .auto import choose_method, dispersion_rows
from .emitters import Emitters, emitter_lights, lit_by_emitters, scene_emitters
from .factorized import FactorizedTerms, factorized_terms, output_functionals, scalar_path_weights, texture_ranks
from .quadrature import composite_rule, emitter_rule, gauss_rule, quadrature_samples
from .registry import METHODS, Method, charted, sampling_for, spectra_for
from .sampling import (
    RGB_WAVELENGTHS_NM,
    EmittedSpectra,
    SpectralSampling,
    adaptive_nodes,
    disperses,
    grid_for_step,
    hero_cdf,
    hero_pdf,
)
from .shading import DirectIllumination, FactorizedIllumination, Illumination, SampledIllumination
from .strategies import Strategy
from .transport import (
    HERO_POLICIES,
    FactorizedTransport,
    PathConstants,
    PathNodes,
    TransportIllumination,
    follow_refraction,
    path_constants,
    radiance_cap,
    unbounded_causes,
)

__all__ = [
    "HERO_POLICIES",
    "METHODS",
    "RGB_WAVELENGTHS_NM",
    "DirectIllumination",
    "EmittedSpectra",
    "Emitters",
    "FactorizedIllumination",
    "FactorizedTerms",
    "FactorizedTransport",
    "Illumination",
    "Method",
    "PathConstants",
    "PathNodes",
    "SampledIllumination",
    "SpectralSampling",
    "Strategy",
    "TransportIllumination",
    "adaptive_nodes",
    "charted",
    "choose_method",
    "composite_rule",
    "disperses",
    "dispersion_rows",
    "emitter_lights",
    "emitter_rule",
    "factorized_terms",
    "follow_refraction",
    "gauss_rule",
    "grid_for_step",
    "hero_cdf",
    "hero_pdf",
    "lit_by_emitters",
    "output_functionals",
    "path_constants",
    "quadrature_samples",
    "radiance_cap",
    "unbounded_causes",
    "sampling_for",
    "scalar_path_weights",
    "scene_emitters",
    "spectra_for",
    "texture_ranks",
]
