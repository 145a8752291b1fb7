"""What tools/bench measures and at which sizes: targets, error keys, goals, the ladders and the
per-size configurations (SIZES), and the per-scene view of them (scene_config)."""

from __future__ import annotations

import itertools
import os
from dataclasses import dataclass
from typing import Any, Dict, List

# The repository: tools/caustic_bench/config.py -> the folder above tools/.
REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
DEFAULT_SCENES = ["glass_sphere", "ring", "flat_mirror", "pool", "bumpy_mirror"]
TARGETS = [0.10, 0.03, 0.01, 0.003]  # relative errors whose time-to-reach is reported
# Error columns from caustic-compare: over the union of active voxels, and `_surface` over the
# voxels within one voxel of a diffuse receiver (what a surface lookup reads).
# `image_*`: the same metrics over the pixels of caustic-render --no-direct images of the run's grid
# and of the reference bake's grid (same camera rays: the images differ only by the grids).
ERROR_KEYS = ["rel_l1", "rel_rmse", "rel_max", "rel_bias",
              "rel_l1_surface", "rel_rmse_surface", "rel_max_surface", "rel_bias_surface",
              "image_rel_l1", "image_rel_rmse", "image_rel_max", "image_rel_bias"]
# Metrics whose time-to-error is tabulated.
TIME_TO_ERROR = [("rel_l1", "rel. L1"), ("rel_rmse", "rel. RMSE"), ("rel_l1_surface", "rel. L1 near receivers"),
                 ("image_rel_l1", "image rel. L1")]
# Metrics whose beams-to-error is tabulated, adaptive against uniform.
BEAMS_TO_ERROR = [("rel_l1", "rel. L1"), ("image_rel_l1", "image rel. L1")]
RUN_TIMEOUT_S = 3600  # one program run
# A series that ends above a target is extrapolated along its last log-log segment (its measured
# convergence order) for at most this factor in beams, and marked as extrapolated.
MAX_EXTRAPOLATION = 4.0


@dataclass(frozen=True)
class Goal:
    """A goal at equal error: at the relative error `target` of `metric`, a ratio of at least
    `least` (beams: uniform / adaptive; speed: photon time / baker time)."""
    metric: str
    target: float
    least: float


# Adaptive against uniform light image at equal error (issue 3): the beams the uniform series needs
# to reach the target over the beams the adaptive series needs, at least `least` (full size only;
# an unmet goal makes the run exit with status 3, goals.EXIT_BEAM_GOAL).
BEAM_GOALS = {"glass_sphere": Goal("rel_l1", 0.01, 5.0), "ring": Goal("rel_l1", 0.01, 5.0)}
# The baker against the photons in time to equal error (issue 13: at least 10x faster at 1% in
# fog; fog size only; an unmet goal makes the run exit with status 4, goals.EXIT_SPEED_GOAL):
# least photon time / baker time.
SPEED_GOALS = {"glass_sphere_fog": Goal("rel_l1", 0.01, 10.0),
               # Issue 32: a glass sphere inside a bounded fog ball (an "interface" shape), where only
               # light with a specular event is baked (tools/bench --size fog --scenes fog_ball_glass).
               "fog_ball_glass": Goal("rel_l1", 0.01, 10.0)}


def ladder(**axes: List[Any]) -> List[Dict[str, Any]]:
    """The Cartesian product of bake settings: ladder(light_image_resolution=[32, 64],
    light_image_max_level=[0, 2]) gives four settings. Keys are scene-file bake keys
    (docs/scene-format.md); a new baker setting is a new keyword here."""
    keys = list(axes)
    return [dict(zip(keys, values)) for values in itertools.product(*(axes[k] for k in keys))]


# Benchmark sizes.
#   bake:             bake-setting overrides for every run of that size (smoke: coarser voxels)
#   baker:            the baker ladder, as named series of settings; each series is one curve.
#                     A new baker dimension is a new key in ladder(...), a new regime a new series.
#   photons:          the photon ladder (photon counts)
#   reference_bake:   the reference bake (a uniform light image: no refinement heuristics, with
#                     edge refinement at the silhouettes; its error the voxel-centre outline)
#   The uniform series has no edge refinement either (edge_refine_levels 0): it is the plain
#   non-adaptive method; the adaptive series uses the scene's settings (edge refinement included).
#   reference_photons the photon count of the cross-check
#   image:            caustic-render size (pixels) and samples per pixel of the image metrics
#   tolerance:        the largest relative L1 disagreement (fluence grid, all active voxels)
#                     allowed between a reference and its cross-checks; beyond it the run fails.
#   beam_goals, speed_goals: scene -> Goal (goals.py checks them)
# The tolerances cover what the two estimators cannot remove at the reference budget: photon noise,
# the analytic reference's quadrature, the baker's silhouette loss (light-image triangles whose rays
# disagree on the path are dropped, paper section 5.2: first order in the cell size) and the baker's
# outline (voxel centres decide where a point-sampled beam region ends, photons give the exact box
# average: a voxel-level error that does not shrink with the light image, and that coarse voxels
# make larger, hence the smoke size's wider tolerance). The measured shares behind the values are in
# docs/benchmarks.md ("Addendum 4": tolerances and references).
SIZES: Dict[str, Dict[str, Any]] = {
    "smoke": {
        "repeats": 1,
        "bake": {"voxel_size": 0.04},
        "baker": {
            "adaptive": ladder(light_image_resolution=[16], light_image_max_level=[0, 1, 2, 3]),
            "uniform": ladder(light_image_resolution=[16, 32, 64], light_image_max_level=[0], edge_refine_levels=[0]),
        },
        "photons": [10**4, 3 * 10**4, 10**5, 3 * 10**5],
        "reference_bake": {"light_image_resolution": 256, "light_image_max_level": 0, "edge_refine_levels": 4},
        "reference_photons": 10**6,
        "image": {"width": 80, "height": 60, "spp": 1},
        "mirror_samples": 8,
        "tolerance": 0.12,
        "beam_goals": {},
    },
    # Participating media (issue 13): the glass sphere in fog (data/scenes/glass_sphere_fog.json),
    # where every beam is rasterized through the whole fog volume and every photon deposits its
    # whole track (tools/bench --size fog --scenes glass_sphere_fog). The reference is a uniform
    # light image of 2048 cells per face edge (the spot's cone covers about 360 x 360 of them):
    # finer than the ladder's finest level, 32 * 2^5 = 1024, whose rays are a uniform 1024's own
    # (how far the two are apart, and what 1% costs: docs/benchmarks.md, "Addendum 4").
    "fog": {
        "default_scenes": ["glass_sphere_fog"],
        "repeats": 1,
        "bake": {},
        "baker": {
            "adaptive": ladder(light_image_resolution=[32], light_image_max_level=[0, 1, 2, 3, 4, 5]),
        },
        "photons": [10**5, 3 * 10**5, 10**6, 3 * 10**6, 10**7, 3 * 10**7],
        # Every section on the grid's own voxels (bake.weak_media_coarsening 1): the ladder's
        # coarse grid for weak branches in fog is an approximation the reference must not share.
        "reference_bake": {"light_image_resolution": 2048, "light_image_max_level": 0, "edge_refine_levels": 4,
                           "weak_media_coarsening": 1},
        "reference_photons": 3 * 10**7,
        "image": {"width": 320, "height": 240, "spp": 1},
        "mirror_samples": 8,
        "tolerance": 0.06,
        "beam_goals": {},
        "speed_goals": SPEED_GOALS,
        "scenes": {
            # Issue 32: the glass sphere in a fog ball of radius 1.2 (data/scenes/fog_ball_glass.json).
            # Its light image covers the glass from 32 cells per face edge; the reference is a uniform
            # 1024 (about 200 x 200 cells over the sphere), finer than the ladder's 32 * 2^4 = 512.
            "fog_ball_glass": {
                "baker": {
                    "adaptive": ladder(light_image_resolution=[32], light_image_max_level=[0, 1, 2, 3, 4]),
                },
                "photons": [10**5, 3 * 10**5, 10**6, 3 * 10**6, 10**7],
                "reference_bake": {"light_image_resolution": 1024, "light_image_max_level": 0,
                                   "edge_refine_levels": 4, "weak_media_coarsening": 1},
                "reference_photons": 10**7,
            },
        },
    },
    # Dispersion (issue 14): the BK7 prism (data/scenes/prism.json: a 0.35-degree spot through the
    # prism onto a wall) and the crystal pyramid (data/scenes/crystal_pyramid.json, Fig. 11 right:
    # a 16-degree spot through a pyramid of n_d 1.65, V_d 25, onto the floor); tools/bench --size
    # dispersion. Beams split into 8 wavelength samples with the spread between them; photons carry
    # one wavelength each. The prism's reference is a uniform light image of 4096 cells per face
    # edge (the spot's cone covers about 30 x 30 of them); the pyramid's ladders are its own
    # ("scenes" below).
    "dispersion": {
        "default_scenes": ["prism", "crystal_pyramid"],
        "repeats": 3,
        "bake": {},
        "baker": {
            "uniform": ladder(light_image_resolution=[256, 512, 1024, 2048], light_image_max_level=[0]),
        },
        "photons": [10**5, 3 * 10**5, 10**6, 3 * 10**6, 10**7],
        "reference_bake": {"light_image_resolution": 4096, "light_image_max_level": 0, "edge_refine_levels": 4},
        "reference_photons": 3 * 10**7,
        "image": {"width": 320, "height": 240, "spp": 1},
        "mirror_samples": 8,
        "tolerance": 0.06,
        "beam_goals": {},
        "scenes": {
            # A 16-degree spot over the pyramid: its cone covers about 150 x 150 cells of a 512
            # light image. Reference: uniform 2048.
            "crystal_pyramid": {
                "baker": {
                    "adaptive": ladder(light_image_resolution=[64], light_image_max_level=[0, 1, 2, 3]),
                    "uniform": ladder(light_image_resolution=[128, 256, 512, 1024], light_image_max_level=[0]),
                },
                "reference_bake": {"light_image_resolution": 2048, "light_image_max_level": 0, "edge_refine_levels": 4},
            },
        },
    },
    "full": {
        "repeats": 3,
        "bake": {},
        "baker": {
            "adaptive": ladder(light_image_resolution=[32], light_image_max_level=[0, 1, 2, 3, 4, 5]),
            "uniform": ladder(light_image_resolution=[32, 64, 128, 256, 512, 1024], light_image_max_level=[0],
                              edge_refine_levels=[0]),
        },
        "photons": [10**5, 3 * 10**5, 10**6, 3 * 10**6, 10**7, 3 * 10**7],
        "reference_bake": {"light_image_resolution": 2048, "light_image_max_level": 0, "edge_refine_levels": 4},
        "reference_photons": 10**8,
        "image": {"width": 320, "height": 240, "spp": 1},
        "mirror_samples": 16,
        "tolerance": 0.06,
        "beam_goals": BEAM_GOALS,
    },
}


def scene_config(size: str, name: str) -> Dict[str, Any]:
    """The size's configuration for one scene: a size's "scenes" entry overrides any of its keys
    (baker, photons, reference_bake, ...) for the scene of that name, so scenes whose light images
    need other ladders can share a size."""
    cfg = {k: v for k, v in SIZES[size].items() if k != "scenes"}
    cfg.update(SIZES[size].get("scenes", {}).get(name, {}))
    return cfg


def estimator_names(cfgs: List[Dict[str, Any]]) -> List[str]:
    """The estimators of one or more scene configurations, in ladder order, each once."""
    names: List[str] = []
    for cfg in cfgs:
        for e in ["baker-" + series for series in cfg["baker"]]:
            if e not in names:
                names.append(e)
    return names + ["photons"]
