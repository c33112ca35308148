"""`forehand robot status` and read_status against the fake controller (another process)."""

import json
import math
import socket
import time

import numpy as np
import pytest

from forehand.cli.main import main
from forehand.hrc.arm.fake_rtde import FakeRTDEServer, FakeURState
from forehand.hrc.arm.robot import pose_from_axis_angle
from forehand.hrc.arm.rtde_client import RobotNotAnswering
from forehand.hrc.arm.status import ROBOT_MODES, SAFETY_MODES, mode_name, read_status
from forehand.hrc.arm.ur10e import base_transform, forward_kinematics
from forehand.hrc.cell.workcell import RobotConfig, Workcell

Q = (0.25, -1.7, 1.9, -1.6, -1.3, 0.4)


@pytest.fixture(scope="module")
def server():
    state = FakeURState(
        q=Q, robot_mode=5, safety_mode=3, runtime_state=2, controller_version=(5, 15, 2, 107)
    )
    with FakeRTDEServer(state, port=0) as fake:
        yield fake


def status_cli(capsys, *args):
    code = main(["robot", "status", *args])
    out = capsys.readouterr()
    return code, out.out, out.err


def closed_port():
    """A port on 127.0.0.1 with nothing listening (bound, then released)."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_read_status_reports_exactly_what_the_controller_sends(server):
    """Joints, base-frame TCP pose, modes, runtime state and version come back as the fake has
    them."""
    status = read_status("127.0.0.1", port=server.port, timeout=5.0)
    assert status.q == Q and status.controller_version == (5, 15, 2, 107)
    np.testing.assert_allclose(
        pose_from_axis_angle(np.asarray(status.tcp_pose)),
        forward_kinematics(np.asarray(Q)),
        atol=1e-12,
    )
    assert (status.robot_mode, status.safety_mode, status.runtime_state) == (5, 3, 2)
    assert (status.robot_mode_name, status.safety_mode_name, status.runtime_state_name) == (
        "IDLE",
        "PROTECTIVE_STOP",
        "PLAYING",
    )


def test_mode_names_are_urs_codes():
    """UR's published robot and safety mode codes, and unknown codes named as such."""
    assert [ROBOT_MODES[c] for c in (-1, 3, 7, 8)] == [
        "NO_CONTROLLER",
        "POWER_OFF",
        "RUNNING",
        "UPDATING_FIRMWARE",
    ]
    assert [SAFETY_MODES[c] for c in (1, 3, 7, 13)] == [
        "NORMAL",
        "PROTECTIVE_STOP",
        "ROBOT_EMERGENCY_STOP",
        "SYSTEM_THREE_POSITION_ENABLING_STOP",
    ]
    assert sorted(SAFETY_MODES) == list(range(1, 14)) and sorted(ROBOT_MODES) == list(range(-1, 9))
    assert mode_name(SAFETY_MODES, 42) == "UNKNOWN(42)"


def test_cli_prints_joints_pose_modes_and_version(server, capsys):
    """The text report has the joints in degrees and radians, the TCP pose and mode names."""
    code, out, err = status_cli(capsys, "ur://127.0.0.1", "--port", str(server.port))
    assert code == 0, err
    lines = {line[:12].strip(): line[12:].strip() for line in out.splitlines()}  # label, value
    assert lines["controller"] == "5.15.2.107"
    assert lines["robot mode"] == "5 IDLE" and lines["safety mode"] == "3 PROTECTIVE_STOP"
    degrees = ", ".join(f"{math.degrees(v):.2f}" for v in Q)
    assert lines["joints deg"] == f"[{degrees}]"
    assert lines["joints rad"] == "[0.25000, -1.70000, 1.90000, -1.60000, -1.30000, 0.40000]"
    assert lines["tool (base)"].startswith("[")
    assert "tool (table)" not in out


def test_cli_json_with_workcell_gives_the_table_frame_pose(server, capsys, tmp_path):
    """--json --workcell: the table-frame TCP pose is the workcell's base pose times the
    base-frame one; the joints come in degrees and radians."""
    workcell = Workcell(robot=RobotConfig(base_position=(0.1, 0.7, 0.05), base_yaw=2.0))
    path = tmp_path / "cell.toml"
    path.write_text(workcell.to_toml())
    code, out, err = status_cli(
        capsys, "ur://127.0.0.1", "--port", str(server.port), "--json", "--workcell", str(path)
    )
    assert code == 0, err
    report = json.loads(out)
    assert report["q_rad"] == list(Q)
    np.testing.assert_allclose(report["q_deg"], np.degrees(Q), atol=1e-12)
    assert report["robot_mode"] == {"code": 5, "name": "IDLE"}
    assert report["safety_mode"] == {"code": 3, "name": "PROTECTIVE_STOP"}
    assert report["controller_version"] == "5.15.2.107"
    table = pose_from_axis_angle(np.asarray(report["tcp_pose_table"]))
    expected = base_transform(workcell.robot) @ forward_kinematics(np.asarray(Q))
    np.testing.assert_allclose(table, expected, atol=1e-12)


def test_closed_port_is_a_quick_one_line_error(capsys):
    """Nothing listening: exit 2 within a few seconds, one line naming the robot."""
    start = time.monotonic()
    code, out, err = status_cli(capsys, "ur://127.0.0.1", "--port", str(closed_port()))
    assert code == 2 and out == "" and time.monotonic() - start < 3.0
    assert err.count("\n") == 1 and "Traceback" not in err
    assert err.startswith("forehand robot: error: robot at 127.0.0.1:") and "cannot connect" in err


def test_silent_robot_times_out(capsys):
    """A port that accepts but never answers: exit 2 after --timeout, naming the step."""
    with socket.socket() as listener:
        listener.bind(("127.0.0.1", 0))
        listener.listen(1)
        start = time.monotonic()
        code, _, err = status_cli(
            capsys, "ur://127.0.0.1", "--port", str(listener.getsockname()[1]), "--timeout", "0.4"
        )
        elapsed = time.monotonic() - start
    assert code == 2 and 0.4 <= elapsed < 2.0
    assert "protocol version: no answer within 0.4 s" in err


def test_read_status_raises_robot_not_answering():
    """The library call raises RobotNotAnswering, a ConnectionError."""
    with pytest.raises(RobotNotAnswering, match="cannot connect") as caught:
        read_status("127.0.0.1", port=closed_port(), timeout=1.0)
    assert isinstance(caught.value, ConnectionError)


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["10.0.0.2"], "the robot is ur://HOST"),
        (["ur://"], "must be ur://HOST"),
        (["ur://127.0.0.1", "--timeout", "0"], "--timeout must be positive"),
        (["ur://127.0.0.1", "--workcell", "nope.toml"], "nope.toml"),
    ],
)
def test_bad_arguments_exit_2_with_a_message(capsys, args, message):
    """A malformed robot URL, timeout or missing workcell file: exit 2, the reason on stderr."""
    code, _, err = status_cli(capsys, *args)
    assert code == 2 and message in err
