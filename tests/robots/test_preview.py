from __future__ import annotations

import base64
import os
import re
import signal
import socket
import subprocess
import sys
import textwrap
import urllib.request
from pathlib import Path
from typing import Any

import numpy as np
import psutil
import pytest
import umsgpack

from phasemp.errors import InvalidParameterError, InvalidViaPointError
from phasemp.generation.via_points import CartesianViaPoint
from phasemp.kinematics.robot import RobotModel
from phasemp.learning.promp import ProMP
from phasemp.preview_cli import add_preview_parser, run_preview
from phasemp.robots.demonstrations import synthetic_demonstrations
from phasemp.robots.preview import FPS, Preview, preview
from phasemp.robots.preview_server import PreviewServer
from phasemp.robots.registry import load_robot


@pytest.fixture(scope="module")
def panda() -> RobotModel:
    return load_robot("panda")


@pytest.fixture(scope="module")
def planar() -> RobotModel:
    return load_robot("planar2")


@pytest.fixture(scope="module")
def planar_promp(planar: RobotModel) -> ProMP:
    return ProMP().fit(synthetic_demonstrations(planar, seed=3, n_demos=6), align=False)


def _commands(page: str) -> list[dict[str, Any]]:
    """The meshcat commands of a page written by Preview.html, decoded."""
    blobs = re.findall(r'"([A-Za-z0-9+/=]{16,})"', page[page.index("new MeshCat.Viewer") :])
    return [umsgpack.unpackb(base64.b64decode(blob)) for blob in blobs]


def _objects(commands: list[dict[str, Any]]) -> dict[str, dict[str, Any]]:
    return {c["path"]: c["object"] for c in commands if c["type"] == "set_object"}


def _trajectory(robot: RobotModel, n_steps: int = 6) -> tuple[np.ndarray, np.ndarray]:
    t = np.linspace(0.0, 1.5, n_steps) ** 1.2  # uneven time stamps, [s]
    q = robot.q_reference + 0.3 * np.sin(2.0 * t)[:, None] * np.ones(robot.n_q)
    return q, t


# ---------------------------------------------------------------- static HTML


def test_static_html_holds_every_robot_mesh_and_an_animation_at_the_time_stamps(
    panda: RobotModel, tmp_path: Path
) -> None:
    q, t = _trajectory(panda)
    children_before = psutil.Process().children(recursive=True)
    path = preview(panda, q, t=t + 0.5, html=tmp_path / "sub" / "panda.html").save_html(
        tmp_path / "again.html"
    )
    assert psutil.Process().children(recursive=True) == children_before  # no server needed
    page = path.read_text()
    assert (tmp_path / "sub" / "panda.html").read_text() == page
    assert "new MeshCat.Viewer" in page and "<script src" not in page  # self-contained
    commands = _commands(page)
    objects = _objects(commands)
    assert panda.visual_model is not None
    names = [obj.name for obj in panda.visual_model.geometryObjects]
    assert len(names) == 11
    for name in names:
        mesh = objects[f"/meshcat/robot/visuals/{name}"]["object"]
        assert mesh["type"] == "_meshfile_object" and len(mesh["data"]) > 1000
    (animation,) = [c for c in commands if c["type"] == "set_animation"]
    assert commands[-1] is animation
    clips = {a["path"]: a["clip"] for a in animation["animations"]}
    assert set(clips) == {f"/meshcat/robot/visuals/{name}" for name in names}
    for clip in clips.values():
        for track in clip["tracks"]:
            times = np.array([key["time"] for key in track["keys"]]) / clip["fps"]
            np.testing.assert_allclose(times, t + 0.5, atol=1e-12)
    assert clips[f"/meshcat/robot/visuals/{names[0]}"]["fps"] == FPS


def test_animation_places_each_mesh_where_forward_kinematics_puts_its_link(
    panda: RobotModel,
) -> None:
    q, t = _trajectory(panda)
    commands = _commands(Preview(panda).animate(q, t).html())
    (animation,) = [c for c in commands if c["type"] == "set_animation"]
    clips = {a["path"]: a["clip"] for a in animation["animations"]}
    hand = clips["/meshcat/robot/visuals/panda_hand_0"]
    (positions,) = [tr["keys"] for tr in hand["tracks"] if tr["name"] == ".position"]
    expected = panda.frame_position(q, "panda_hand")
    np.testing.assert_allclose([k["value"] for k in positions], expected, atol=1e-9)


def test_promp_preview_draws_thick_mean_and_thin_samples(
    planar: RobotModel, planar_promp: ProMP
) -> None:
    page = preview(planar, promp=planar_promp, n_samples=4, rng=1).html()
    objects = _objects(_commands(page))
    mean = objects["/meshcat/traces/mean/line"]
    assert mean["object"]["type"] == "Line" and mean["materials"][0]["linewidth"] == 4.0
    assert "/meshcat/traces/mean/tube" in objects
    samples = [p for p in objects if re.fullmatch(r"/meshcat/traces/sample\d/line", p)]
    assert len(samples) == 4
    assert all(objects[p]["materials"][0]["linewidth"] == 1.0 for p in samples)


def test_via_points_are_spheres_for_positions_and_triads_for_poses(
    planar: RobotModel, planar_promp: ProMP
) -> None:
    position = planar.frame_position(planar_promp.mean(phase=[0.5])[0])
    via_points = [
        CartesianViaPoint(0.5, position=position),
        CartesianViaPoint(0.9, position=position + 0.01, rotation=np.eye(3)),
    ]
    objects = _objects(_commands(preview(planar, promp=planar_promp, via_points=via_points).html()))
    assert objects["/meshcat/via_points/0/target/sphere"]["geometries"][0]["type"] == (
        "SphereGeometry"
    )
    assert "/meshcat/via_points/0/target/axes" not in objects
    assert objects["/meshcat/via_points/1/target/axes"]["object"]["type"] == "LineSegments"
    assert {"/meshcat/via_points/0/reached", "/meshcat/via_points/1/reached"} <= set(objects)


def test_robot_can_be_left_out(planar: RobotModel) -> None:
    q, t = _trajectory(planar)
    objects = _objects(_commands(preview(planar, q, t=t, show_robot=False).html()))
    assert not [p for p in objects if p.startswith("/meshcat/robot")]
    assert "/meshcat/traces/motion/line" in objects


@pytest.mark.parametrize(
    ("q", "t", "message"),
    [
        (np.zeros((3, 3)), np.arange(3.0), r"expected finite q of shape \(n_steps, n_q\)"),
        (np.zeros((3, 2)), np.arange(4.0), r"expected finite t of shape \(n_steps,\) = \(3,\)"),
        (np.zeros((3, 2)), np.array([0.0, 1.0, 1.0]), "strictly increasing, got a decrease at 2"),
    ],
)
def test_bad_trajectories_are_rejected_with_what_was_expected(
    planar: RobotModel, q: np.ndarray, t: np.ndarray, message: str
) -> None:
    with pytest.raises(InvalidParameterError, match=message.replace(" at 2", " at index 2")):
        preview(planar, q, t=t)


def test_preview_rejects_wrong_inputs(
    planar: RobotModel, planar_promp: ProMP, panda: RobotModel
) -> None:
    with pytest.raises(InvalidParameterError, match="trajectory or a promp, got both"):
        preview(planar, np.zeros((2, 2)), t=[0, 1], promp=planar_promp)
    with pytest.raises(InvalidParameterError, match=r"n_dims = robot.n_q = 7 \(panda\)"):
        preview(panda, promp=planar_promp)
    with pytest.raises(InvalidViaPointError, match="expected CartesianViaPoint, got tuple"):
        preview(planar, via_points=[(0.1, 0.2, 0.3)])  # type: ignore[list-item]
    with pytest.raises(InvalidViaPointError, match="only a rotation"):
        preview(planar, via_points=[CartesianViaPoint(0.5, rotation=np.eye(3))])


# ---------------------------------------------------------------- the server


def _listening(pid: int) -> list[Any]:
    return [c.laddr for c in psutil.Process(pid).net_connections() if c.status == "LISTEN"]


def test_server_listens_on_loopback_only_and_mirrors_the_scene(planar: RobotModel) -> None:
    with PreviewServer() as server:
        assert server.url is not None and server.url.startswith("http://127.0.0.1:")
        assert server.pid is not None
        addresses = _listening(server.pid)
        assert len(addresses) == 2  # web and ZeroMQ
        assert all(address.ip == "127.0.0.1" for address in addresses)
        with urllib.request.urlopen(server.url, timeout=10) as reply:
            assert b"main.min.js" in reply.read()
        q, t = _trajectory(planar)
        shown = preview(planar, q, t=t, server=server)
        assert shown.url == server.url
        probe = server.connect()
        probe.send(b"get_scene")
        scene = probe.recv().decode()
        commands = scene[scene.index("new MeshCat.Viewer") :]
        blobs = re.findall(r"base64,([A-Za-z0-9+/=]+)", commands)
        paths = {umsgpack.unpackb(base64.b64decode(b))["path"] for b in blobs}
        assert "/meshcat/robot/visuals/link1_capsule" in paths
        assert "/meshcat/traces/motion/line" in paths


def test_server_process_is_gone_after_the_with_block() -> None:
    with PreviewServer() as server:
        process = psutil.Process(server.pid)
        assert server.running
    assert not process.is_running()
    assert not server.running and server.url is None
    server.stop()  # idempotent


def test_server_process_is_gone_after_an_exception_in_the_with_block() -> None:
    with pytest.raises(RuntimeError, match="boom"), PreviewServer() as server:
        process = psutil.Process(server.pid)
        raise RuntimeError("boom")
    assert not process.is_running()
    with pytest.raises(ProcessLookupError):
        os.kill(process.pid, 0)


def test_server_exits_when_the_process_that_started_it_dies() -> None:
    script = textwrap.dedent(
        """
        import os
        from phasemp.robots.preview_server import PreviewServer
        server = PreviewServer().start()
        print(server.pid, flush=True)
        os._exit(0)  # no clean-up at all
        """
    )
    out = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, timeout=30, check=True
    )
    pid = int(out.stdout.split()[0])
    try:
        psutil.Process(pid).wait(timeout=10)
    except psutil.NoSuchProcess:
        pass
    assert not psutil.pid_exists(pid) or psutil.Process(pid).status() == psutil.STATUS_ZOMBIE


# ---------------------------------------------------------------- the preview subcommand


def _run(argv: list[str]) -> int:
    import argparse

    parser = argparse.ArgumentParser(prog="phasemp")
    add_preview_parser(parser.add_subparsers(dest="command"))
    args = parser.parse_args(["preview", *argv])
    assert args.func is run_preview
    return run_preview(args)


def test_cli_writes_the_conditioned_preview(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    html = tmp_path / "planar.html"
    assert _run(["planar2", "--via", "0.3", "0.1", "0", "--phase", "0.6", "--html", str(html)]) == 0
    out = capsys.readouterr().out
    assert "via-points reached" in out and str(html) in out
    objects = _objects(_commands(html.read_text()))
    target = objects["/meshcat/via_points/0/target/sphere"]
    assert target is not None and len([p for p in objects if "/sample" in p]) == 10


def test_cli_default_html_path_and_saved_model(
    planar_promp: ProMP, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    model = tmp_path / "model.npz"
    planar_promp.save(model)
    monkeypatch.chdir(tmp_path)
    assert _run(["planar2", "--model", str(model), "--samples", "0"]) == 0
    assert (tmp_path / "results" / "preview_planar2.html").is_file()


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["nosuch"], "robot 'nosuch' not found; phasemp robots are: panda, planar2"),
        (["planar2", "--via", "0.3", "0", "0", "--phase", "1.5"], "phase in [0, 1], got 1.5"),
        (["planar2", "--via", "0.3", "0", "0"], "one --phase per --via, got 1 --via and 0"),
        (["planar2", "--samples", "-1"], "expected --samples >= 0"),
        (["planar2", "--model", "missing.npz"], "missing.npz"),
    ],
)
def test_cli_errors_print_one_line_and_exit_2(
    argv: list[str], message: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert _run(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("phasemp preview: error: ")
    assert message in err


def test_cli_serve_prints_a_loopback_url_and_stops_cleanly_on_ctrl_c() -> None:
    command = [sys.executable, "-m", "phasemp.preview_cli", "planar2", "--serve", "--samples", "2"]
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert process.stdout is not None
        line = process.stdout.readline()
        match = re.search(r"http://127\.0\.0\.1:(\d+)/static/", line)
        assert match, line + process.stderr.read() if process.stderr else line
        port = int(match.group(1))
        children = psutil.Process(process.pid).children(recursive=True)
        assert children
        with urllib.request.urlopen(match.group(0), timeout=10) as reply:
            assert reply.status == 200
        process.send_signal(signal.SIGINT)
        assert process.wait(timeout=20) == 0
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()
    psutil.wait_procs(children, timeout=5)
    assert not any(child.is_running() for child in children)
    with pytest.raises(OSError), socket.create_connection(("127.0.0.1", port), timeout=2):
        pass


def test_examples_write_their_previews_and_reach_the_via_point(tmp_path: Path) -> None:
    root = Path(__file__).resolve().parents[2] / "examples"
    for name in ("panda_cartesian_via_point", "ur5_cartesian_via_point"):
        namespace: dict[str, Any] = {"__name__": name}
        exec(compile((root / f"{name}.py").read_text(), name, "exec"), namespace)
        result = namespace["run"](tmp_path)
        assert result["via_point_residual"] < 1e-5
        assert (tmp_path / f"{name}.html").stat().st_size > 100_000
