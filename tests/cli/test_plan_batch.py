"""Tests of ``python -m phasemp plan-batch`` (phasemp/cli/plan_batch.py)."""

from __future__ import annotations

import csv
import logging
from pathlib import Path

import numpy as np
import pytest

from phasemp.cli import main
from phasemp.cli.plan_batch import SUMMARY_COLUMNS
from phasemp.generation import JointTrajectory
from phasemp.io import write_goal_sets
from phasemp.learning.promp import ProMP
from phasemp.robots import HOOK_LOOP_PHASE, HOOK_LOOP_POSITION, hook_handover
from phasemp.via_points import CartesianViaPoint

N_GOALS = 20
RATE = 1000.0  # [Hz]
UNREACHABLE = CartesianViaPoint(HOOK_LOOP_PHASE, position=[3.0, 0.0, 0.5])  # [m]


@pytest.fixture(scope="module")
def files(tmp_path_factory, panda) -> dict[str, Path]:
    """A saved hook ProMP, 20 reachable goal sets (one or two goals each) and a failing file."""
    folder = tmp_path_factory.mktemp("plan_batch")
    model = folder / "hook.npz"
    ProMP().fit(hook_handover(0, n_demos=6, robot=panda)).save(model)
    rng = np.random.default_rng(20)
    sets = []
    for k in range(N_GOALS):
        loop = np.add(HOOK_LOOP_POSITION, rng.uniform(-0.04, 0.04, 3))  # [m]
        goals = [CartesianViaPoint(float(rng.uniform(0.4, 0.6)), position=loop)]
        if k % 4 == 3:  # a second goal later, the hand-over near its learned place
            later = panda.frame_position(ProMP.load(model).mean(np.array([0.9]))[0])
            goals.append(CartesianViaPoint(0.9, position=later + rng.uniform(-0.02, 0.02, 3)))
        sets.append(goals)
    goals_csv = write_goal_sets(folder / "goals.csv", sets, [f"reach {k}" for k in range(N_GOALS)])
    mixed = write_goal_sets(folder / "mixed.csv", [sets[0], [UNREACHABLE]], ["first", "far"])
    return {"model": model, "goals": goals_csv, "mixed": mixed, "folder": folder}


def _summary(folder: Path) -> list[dict[str, str]]:
    with (folder / "summary.csv").open(newline="") as f:
        reader = csv.DictReader(f)
        assert tuple(reader.fieldnames or ()) == SUMMARY_COLUMNS
        return list(reader)


def _argv(files: dict[str, Path], goals: str, out: Path, *extra: str) -> list[str]:
    model = str(files["model"])
    return [
        "plan-batch",
        str(files[goals]),
        "--robot",
        "panda",
        "--model",
        model,
        "--out",
        str(out),
        *extra,
    ]


def test_twenty_goal_sets_give_twenty_motions_at_1khz_and_the_summary(files, panda, capsys):
    out = files["folder"] / "twenty"
    assert main(_argv(files, "goals", out)) == 0
    captured = capsys.readouterr()
    assert (
        f"planned {N_GOALS} of {N_GOALS}" in captured.out and f"{N_GOALS}/{N_GOALS}" in captured.err
    )
    rows = _summary(out)
    assert [r["goal"] for r in rows] == [f"reach {k}" for k in range(N_GOALS)]
    assert len(list(out.glob("*.npz"))) == len(list(out.glob("*.csv"))) - 1 == N_GOALS
    for row in rows:
        assert row["success"] == "True" and row["error"] == ""
        assert 0.0 < float(row["worst_limit_ratio"]) <= 1.0 + 1e-9
        assert float(row["solver_time"]) > 0.0
        file = row["goal"].replace(" ", "_")
        trajectory = JointTrajectory.from_npz(out / f"{file}.npz")
        again = JointTrajectory.from_csv(out / f"{file}.csv")
        assert trajectory.joint_names == again.joint_names == panda.joint_names
        np.testing.assert_array_equal(again.q, trajectory.q)
        assert trajectory.rate == pytest.approx(RATE)
        assert trajectory.t[-1] == pytest.approx(float(row["duration"]), abs=1.0 / RATE)


def test_on_worker_processes_a_failing_goal_set_is_reported_and_the_others_written(files, capsys):
    out = files["folder"] / "workers"
    assert main(_argv(files, "mixed", out, "--workers", "2")) == 1
    first, far = _summary(out)
    assert first["success"] == "True" and far["success"] == "False"
    assert "returned Infeasible_Problem_Detected" in far["error"] and far["duration"] == ""
    assert sorted(p.name for p in out.iterdir()) == ["first.csv", "first.npz", "summary.csv"]
    assert "planned 1 of 2" in capsys.readouterr().out


def test_on_a_dask_scheduler_the_motions_are_those_planned_serially(files):
    from distributed import LocalCluster

    serial, dask = files["folder"] / "serial", files["folder"] / "dask"
    assert main(_argv(files, "mixed", serial)) == 1
    with LocalCluster(
        n_workers=1,
        processes=False,
        protocol="tcp://",  # the command connects over loopback TCP, as to a remote one
        host="127.0.0.1",
        dashboard_address="127.0.0.1:0",  # loopback, any free port
        silence_logs=logging.ERROR,
    ) as cluster:
        assert main(_argv(files, "mixed", dask, "--scheduler", cluster.scheduler_address)) == 1
    assert (dask / "first.csv").read_bytes() == (serial / "first.csv").read_bytes()
    assert [r["success"] for r in _summary(dask)] == ["True", "False"]


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--workers", "0"], "expected --workers >= 1, got 0"),
        (["--robot", "nosuch"], "robot 'nosuch' not found"),
    ],
)
def test_bad_input_exits_2_with_one_line(files, tmp_path, capsys, extra, message):
    assert main(_argv(files, "mixed", tmp_path / "x", *extra)) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0] and err[0].startswith("phasemp plan-batch: error:")


def test_a_missing_goal_file_exits_2(files, tmp_path, capsys):
    argv = _argv(files, "mixed", tmp_path / "x")
    argv[1] = str(tmp_path / "absent.csv")
    assert main(argv) == 2
    assert "absent.csv" in capsys.readouterr().err
