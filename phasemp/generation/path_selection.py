"""Which link spheres and sphere pairs enter the path program: those near on the warm start.

docs/design.md, "Motions a robot executes". A sphere enters an obstacle's clearance rows where
it comes within a horizon of the obstacle on the warm start (the conditioned mean), a sphere
pair where it comes within a horizon of its clearance; the exact check afterwards catches
anything the selection left out.

Internal API of :mod:`phasemp.generation` (not re-exported).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from phasemp.generation.motion import Motion
from phasemp.kinematics.collision import joint_frames

__all__ = ["near_obstacles", "near_pairs"]


def near_pairs(
    motion: Motion, spheres: Any, warm: np.ndarray, clearances: np.ndarray, horizon: float
) -> tuple[tuple[int, tuple[int, int]], ...]:
    """Self-collision sphere pairs within ``horizon`` [m] of their clearance on the warm start.

    Each as (its index in ``spheres.pairs``, its two sphere indices); ``warm`` holds the warm
    start's configurations on a uniform phase grid, (grid, n_q) [rad]; ``clearances`` each
    sphere pair's clearance, (n_p,) [m]. A pair whose spheres come nearer than its clearance on
    the learned mean (a demonstrated, collision-free motion) is an artefact of the spheres, not
    a collision: it is left to the exact check.
    """
    if not spheres.pairs.size:
        return ()
    grid = warm.shape[0]
    prior_q = motion.promp.mean(np.linspace(0.0, 1.0, grid))
    # The warm start's and the prior's grids in one batch of the kinematics.
    gaps = _pair_gaps(motion, spheres, np.vstack([warm, prior_q]))
    near_warm, prior = gaps[:grid].min(axis=0), gaps[grid:].min(axis=0)
    near = np.flatnonzero((near_warm < clearances + horizon) & (prior >= clearances))
    return tuple((int(k), (int(spheres.pairs[k, 0]), int(spheres.pairs[k, 1]))) for k in near)


def near_obstacles(
    motion: Motion, spheres: Any, warm: np.ndarray, clearance: float, horizon: float
) -> tuple[tuple[str, tuple[int, ...]], ...]:
    """Per obstacle its kind and the moving spheres within ``horizon`` of its clearance.

    ``warm`` holds the warm start's configurations on the phase grid, (grid, n_q) [rad].
    """
    if not motion.obstacles:
        return ()
    centres = _centres(motion, spheres, warm)
    out = []
    for obstacle in motion.obstacles:
        gaps = obstacle.distance(centres).min(axis=0) - spheres.radii
        near = np.flatnonzero((gaps < clearance + horizon + 0.1) & (spheres.joints > 0))
        out.append((type(obstacle).__name__, tuple(int(k) for k in near)))
    return tuple(out)


def _centres(motion: Motion, spheres: Any, q: np.ndarray) -> np.ndarray:
    """Sphere centres in the world for configurations q (n, n_q): (n, n_spheres, 3) [m]."""
    F = joint_frames(motion.robot, q)[:, spheres.joints]  # (n, n_s, 4, 4)
    return np.einsum("gsij,sj->gsi", F[..., :3, :3], spheres.centers) + F[..., :3, 3]


def _pair_gaps(motion: Motion, spheres: Any, q: np.ndarray) -> np.ndarray:
    """Distance between the spheres of each pair at configurations q (n, n_q): (n, n_p) [m]."""
    centres = _centres(motion, spheres, q)
    a, b = spheres.pairs[:, 0], spheres.pairs[:, 1]
    gaps = np.linalg.norm(centres[:, a] - centres[:, b], axis=2)
    return np.asarray(gaps - spheres.radii[a] - spheres.radii[b])
