"""plan on the Panda hook task: one Cartesian via-point, one sphere, rest to rest, jerk limits.

Targets (issue: motions a robot executes): ``plan`` at most 100 ms after the first call (the
first call, which builds the solvers, printed on its own); the 1 kHz verification (limits by
exact derivatives and exact distances) at most 20 ms. Also printed: the clearance from the
sphere and the Mahalanobis distance to the learned ProMP, with and without the sphere, and how
the timing of each step splits.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from _timing import NOISE_NOTE, interleaved_ratio, median_seconds  # noqa: E402

from phasemp.generation import (  # noqa: E402
    condition_goals,
    new_motion,
    plan,
    refine_path,
    refine_timing,
)
from phasemp.generation.solver_cache import clear_solvers  # noqa: E402
from phasemp.kinematics.obstacles import Sphere  # noqa: E402
from phasemp.learning import ProMP  # noqa: E402
from phasemp.robots import HOOK_LOOP_PHASE, HOOK_LOOP_POSITION, hook_handover, load_robot  # noqa: E402
from phasemp.via_points import CartesianViaPoint  # noqa: E402

RATE = 1000.0  # [Hz]
REPEATS = 15


def main() -> None:
    robot = load_robot("panda")
    promp = ProMP().fit(hook_handover(0, robot=robot))
    loop = CartesianViaPoint(
        HOOK_LOOP_PHASE, position=np.add(HOOK_LOOP_POSITION, [0.03, -0.04, 0.02])
    )
    print(f"bench_plan: panda hook task, one Cartesian via-point; {NOISE_NOTE}")
    clear_solvers()
    start = time.perf_counter()
    free = plan(promp, robot, [loop])
    first_free = time.perf_counter() - start
    q = free.sample(RATE).q
    sphere = Sphere(robot.frame_position(q[int(0.75 * len(q))]), 0.03)  # on the free path
    start = time.perf_counter()
    motion = plan(promp, robot, [loop], obstacles=[sphere])
    first = time.perf_counter() - start

    def run() -> object:
        return plan(promp, robot, [loop], obstacles=[sphere])

    seconds, free_seconds, ratio = interleaved_ratio(
        run, lambda: plan(promp, robot, [loop]), REPEATS
    )
    print(
        f"  plan with the sphere (target <= 100 ms): median {1e3 * seconds:.0f} ms after the "
        f"first call; first call {1e3 * first:.0f} ms (the first plan of the session, without "
        f"the sphere, {1e3 * first_free:.0f} ms with the solvers' builds)"
    )
    print(
        f"  plan without the sphere: median {1e3 * free_seconds:.0f} ms; with / without, "
        f"timed in alternation: {ratio:.2f}"
    )
    path = motion.stats["path"]
    print(
        f"  with the sphere: path by {path.solver} in {path.iterations} steps "
        f"({path.status}), {motion.rounds} refinement rounds after verification, duration "
        f"{motion.duration:.2f} s (without: {free.duration:.2f} s, path by "
        f"{free.stats['path'].solver} in {free.stats['path'].iterations} steps)"
    )
    steps = _steps(promp, robot, loop, sphere)
    print(
        "  steps with the sphere, medians: "
        + ", ".join(f"{k} {1e3 * v:.1f} ms" for k, v in steps.items())
    )
    print(
        f"  the path's SQP: {path.iterations} QPs, {1e3 * steps['path'] / path.iterations:.1f} ms "
        "per QP with its linearisation (the CasADi Jacobian, the rows in reach, DAQP)"
    )
    # A motion keeps the samples of its last check: each run checks a fresh copy, so that
    # the sampling is timed too.
    check_seconds = median_seconds(lambda: motion.replaced().check(RATE), REPEATS)
    limits_seconds = median_seconds(lambda: motion.replaced().check_limits(RATE), REPEATS)
    check = motion.check(RATE)
    print(
        f"  1 kHz verification of {motion.times(RATE).size} samples (target <= 20 ms): "
        f"median {1e3 * check_seconds:.1f} ms ({1e3 * limits_seconds:.1f} ms of it the limits by "
        f"exact derivatives; {check.clearance.n_exact} exact coal distances over "
        f"{len(check.clearance.pair_distances)} pairs)"
    )
    free_checked = free.replaced(obstacles=(sphere,))
    free_check_seconds = median_seconds(lambda: free_checked.replaced().check(RATE), REPEATS)
    print(
        f"  the same verification of the motion planned without the sphere, against it: "
        f"{free_checked.times(RATE).size} samples, median {1e3 * free_check_seconds:.1f} ms"
    )
    clearance_free = free_checked.check(RATE).clearance
    print(
        f"  clearance from the sphere: {1e3 * check.clearance.obstacle_distances[0]:.1f} mm "
        f"(margin {1e3 * motion.margin:.0f} mm) with it, "
        f"{1e3 * clearance_free.obstacle_distances[0]:.1f} mm without (in collision)"
    )
    print(
        f"  Mahalanobis distance to the learned ProMP: {motion.mahalanobis:.2f} with the sphere, "
        f"{free.mahalanobis:.2f} without; worst limit ratio at 1 kHz "
        f"{check.limits.ratios.max():.4f} ({check.limits.worst[0]})"
    )


def _steps(promp: ProMP, robot, loop, sphere) -> dict[str, float]:
    motion = new_motion(promp, robot, [loop], obstacles=[sphere])
    conditioned = condition_goals(motion)
    path = refine_path(conditioned)
    timed = refine_timing(path)
    return {
        "conditioning": median_seconds(lambda: condition_goals(motion), REPEATS),
        "path": median_seconds(lambda: refine_path(conditioned), REPEATS),
        "timing with its 1 kHz limit check": median_seconds(lambda: refine_timing(path), REPEATS),
        "verification": median_seconds(lambda: timed.replaced().check(RATE), REPEATS),
    }


if __name__ == "__main__":
    main()
