"""Speed of forward kinematics and frame Jacobians on the Panda, single and batched calls."""

import sys
from pathlib import Path

import pinocchio as pin

sys.path.insert(0, str(Path(__file__).parent))
from _timing import median_seconds  # noqa: E402

from phasemp.robots import load_robot  # noqa: E402

REPEATS = 200
N_BATCH = 100


def main() -> None:
    print(
        f"bench_kinematics: median of {REPEATS} repeats, wall clock; "
        "single-machine figures, expect +/-20% noise between runs"
    )
    robot = load_robot("panda")
    q = robot.random_configuration(0)
    qs = robot.random_configuration(1, n_steps=N_BATCH)
    model, data, fid = robot.model, robot.model.createData(), robot.frame_id()

    def raw_pinocchio() -> None:
        pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)
        _ = data.oMf[fid].homogeneous

    rows = [
        ("forward_kinematics, 1 config", lambda: robot.forward_kinematics(q), 1),
        ("frame_jacobian, 1 config", lambda: robot.frame_jacobian(q), 1),
        (
            "forward_kinematics + frame_jacobian, 1 config",
            lambda: (robot.forward_kinematics(q), robot.frame_jacobian(q)),
            1,
        ),
        ("frame_pose_and_jacobian, 1 config", lambda: robot.frame_pose_and_jacobian(q), 1),
        ("raw pinocchio FK + Jacobian, 1 config", raw_pinocchio, 1),
        (
            f"forward_kinematics + frame_jacobian, batch of {N_BATCH}",
            lambda: (robot.forward_kinematics(qs), robot.frame_jacobian(qs)),
            N_BATCH,
        ),
        (
            f"frame_pose_and_jacobian, batch of {N_BATCH}",
            lambda: robot.frame_pose_and_jacobian(qs),
            N_BATCH,
        ),
    ]
    print(f"{'panda (n_q = 7), frame ' + robot.ee_frame:<52} {'total':>12} {'per config':>12}")
    for label, call, n in rows:
        total = median_seconds(call, REPEATS)
        print(f"{label:<52} {total * 1e6:>9.1f} us {total / n * 1e6:>9.2f} us")


if __name__ == "__main__":
    main()
