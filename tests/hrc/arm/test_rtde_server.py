"""The fake UR controller (another process) against the real ur_rtde client and our own client.

ur_rtde always connects to port 30004: those tests skip, saying so, when the port is taken.
Our client's tests use a free port of their own.
"""

import time

import numpy as np
import pytest
from fake_rtde import controller_on_ur_port
from scipy.spatial.transform import Rotation

from forehand.hrc.arm.fake_rtde import FakeRTDEServer, FakeURState
from forehand.hrc.arm.robot import MoveJ, URRTDERobot
from forehand.hrc.arm.rtde_client import RobotNotAnswering, RTDEClient, read_outputs
from forehand.hrc.arm.ur10e import base_transform, forward_kinematics
from forehand.hrc.cell.workcell import RobotConfig, Workcell

Q = (0.3, -1.9, 1.7, -1.2, -1.4, 0.6)


def independent_pose(q):
    """UR's [x, y, z, rx, ry, rz] of the flange, through scipy (not the fake's own code)."""
    flange = forward_kinematics(np.asarray(q))
    return [*flange[:3, 3], *Rotation.from_matrix(flange[:3, :3]).as_rotvec()]


@pytest.fixture(scope="module")
def server():
    """A fake controller on 127.0.0.1:30004 (where ur_rtde connects)."""
    fake = controller_on_ur_port(FakeURState(q=Q))
    yield fake
    fake.stop()


@pytest.fixture
def receive(server):
    import rtde_receive

    server.update(q=Q, qd=(0.0,) * 6, robot_mode=7, safety_mode=1)
    interface = rtde_receive.RTDEReceiveInterface("127.0.0.1")
    yield interface
    interface.disconnect()


def test_ur_rtde_reads_back_exactly_the_fakes_state(server, receive):
    """ur_rtde's receive interface (its default 58 outputs) reads the joints, TCP pose and modes
    the fake was given, exactly."""
    assert receive.getActualQ() == list(Q)
    np.testing.assert_allclose(receive.getActualTCPPose(), independent_pose(Q), atol=1e-12)
    assert receive.getRobotMode() == 7 and receive.getSafetyMode() == 1
    assert receive.getSpeedScaling() == 1.0 and receive.getActualQd() == [0.0] * 6
    assert receive.getPayloadCog() == [0.0, 0.0, 0.0]  # an output the fake does not model


def test_ur_rtde_asks_for_dozens_of_outputs_at_500_hz(server, receive):
    """Without a variable list ur_rtde sets up 58 outputs at 500 Hz (controller 5.15), and the
    fake answers all of them (its trailing empty name dropped)."""
    kind, _, frequency, names = server.setups()[-1]
    assert kind == "outputs" and frequency == 500.0 and len(names) == 58
    assert "" not in names and names[:2] == ("timestamp", "target_q")


def test_state_changes_reach_ur_rtde(server, receive):
    """A protective stop and a new pose set on the fake are what ur_rtde reads next."""
    q = (0.0, -1.0, 1.0, -1.0, -1.0, 0.0)
    server.update(q=q, safety_mode=3, robot_mode=5)
    deadline = time.monotonic() + 2.0
    while receive.getSafetyMode() != 3 and time.monotonic() < deadline:
        time.sleep(0.005)
    assert receive.getSafetyMode() == 3 and receive.getRobotMode() == 5
    assert receive.isProtectiveStopped() and not receive.isEmergencyStopped()
    assert receive.getActualQ() == list(q)


def test_unknown_output_is_not_found_by_ur_rtde(server):
    """A name the controller does not have is answered NOT_FOUND: ur_rtde refuses, naming it."""
    import rtde_receive

    with pytest.raises(RuntimeError, match=r"not found by the controller: \[no_such_output\]"):
        rtde_receive.RTDEReceiveInterface("127.0.0.1", -1.0, ["actual_q", "no_such_output"])


def test_speed_slider_and_input_in_use(server, receive):
    """ur_rtde's IO interface sets the speed slider (seen as target_speed_fraction); a second
    IO client is refused: its input fields are IN_USE."""
    rtde_io = pytest.importorskip("rtde_io")
    io = rtde_io.RTDEIOInterface("127.0.0.1")
    try:
        io.setSpeedSlider(0.3)
        deadline = time.monotonic() + 2.0
        while receive.getTargetSpeedFraction() != 0.3 and time.monotonic() < deadline:
            time.sleep(0.005)
        assert receive.getTargetSpeedFraction() == 0.3
        with pytest.raises(RuntimeError, match="input registers are already in use"):
            rtde_io.RTDEIOInterface("127.0.0.1")
    finally:
        io.disconnect()  # while the server runs: ur_rtde aborts on a dead connection
    server.update(target_speed_fraction=1.0)


class SteadyControl:
    """A control interface that never moves (the receive side under test is real)."""

    def __init__(self, host):
        self.host, self.calls = host, []

    def moveJ(self, *args, **kwargs):
        self.calls.append(("moveJ", args, kwargs))
        return True

    def stopJ(self, *args, **kwargs):
        self.calls.append(("stopJ", args, kwargs))

    def isSteady(self):
        return True

    def stopScript(self):
        self.calls.append(("stopScript",))

    def disconnect(self):
        pass


class ControlModule:
    def __init__(self):
        self.made = []

    def RTDEControlInterface(self, host):
        self.made.append(SteadyControl(host))
        return self.made[-1]


def test_urrtde_robot_observes_the_fake_in_the_world_frame(server):
    """URRTDERobot over the real rtde_receive reports the fake's joints, and its TCP as the
    workcell's base pose times the fake's base-frame pose."""
    import rtde_receive

    server.update(q=Q, qd=(0.0,) * 6, robot_mode=7, safety_mode=1)
    workcell = Workcell(robot=RobotConfig(base_position=(0.05, 0.6, 0.02), base_yaw=1.4))
    control = ControlModule()
    robot = URRTDERobot("127.0.0.1", workcell, modules=(control, rtde_receive))
    robot.connect()
    try:
        observation = robot.observe()
        assert observation.q.tolist() == list(Q)
        expected = base_transform(workcell.robot) @ forward_kinematics(np.asarray(Q))
        np.testing.assert_allclose(observation.tcp_pose, expected, atol=1e-12)
        assert robot.robot_mode == 7 and robot.safety_mode == 1
        robot.send(MoveJ(np.asarray(Q) + 0.1))
        assert control.made[0].calls[0][0] == "moveJ"  # to the fake control, not the server
    finally:
        robot.disconnect()


# -- our own client, on a port of its own ------------------------------------------------------


@pytest.fixture(scope="module")
def moving():
    """A fake controller on a free port whose joints move at a constant velocity."""
    with FakeRTDEServer(FakeURState(q=Q, qd=(0.1, -0.2, 0.0, 0.05, 0.0, -0.3)), port=0) as fake:
        yield fake


def test_client_reads_version_and_a_kinematic_state(moving):
    """Consecutive packages move the joints by exactly qd times the timestamp difference."""
    with RTDEClient("127.0.0.1", moving.port, timeout=5.0) as client:
        client.negotiate_protocol()
        assert client.controller_version() == (5, 15, 0, 0)
        recipe = client.setup_outputs(["timestamp", "actual_q", "actual_qd"], 250.0)
        assert recipe.types == ("DOUBLE", "VECTOR6D", "VECTOR6D")
        client.start()
        first, second = client.receive(recipe), client.receive(recipe)
    dt = second["timestamp"] - first["timestamp"]
    assert dt > 0
    np.testing.assert_allclose(
        np.subtract(second["actual_q"], first["actual_q"]),
        np.multiply(first["actual_qd"], dt),
        atol=1e-12,
    )


def test_stream_is_not_faster_than_asked(moving):
    """21 packages at 100 Hz span at least 0.2 s of controller time."""
    with RTDEClient("127.0.0.1", moving.port, timeout=5.0) as client:
        client.negotiate_protocol()
        recipe = client.setup_outputs(["timestamp"], 100.0)
        client.start()
        stamps = [client.receive(recipe)["timestamp"] for _ in range(21)]
    assert stamps[-1] - stamps[0] >= 0.2 - 1e-3
    assert all(b > a for a, b in zip(stamps, stamps[1:], strict=False))


def test_client_names_the_missing_output(moving):
    """Asking our client for an unknown output is a ValueError naming it."""
    with RTDEClient("127.0.0.1", moving.port, timeout=5.0) as client:
        client.negotiate_protocol()
        with pytest.raises(ValueError, match=r"no output field\(s\) \['bogus'\]"):
            client.setup_outputs(["actual_q", "bogus"], 10.0)


def test_silent_controller_times_out_at_the_first_package():
    """A controller that completes the handshake but never streams: RobotNotAnswering within
    the timeout, naming the step."""
    with FakeRTDEServer(port=0, send_data=False) as fake:
        start = time.monotonic()
        with pytest.raises(RobotNotAnswering, match="first data package: no answer within 0.3 s"):
            read_outputs("127.0.0.1", ["actual_q"], port=fake.port, timeout=0.3)
        assert time.monotonic() - start < 2.0


def test_bad_update_is_refused_by_the_server(moving):
    """An invalid state change is a ValueError from the server; the state stays as it was."""
    with pytest.raises(ValueError, match="FakeURState.q must be 6 finite numbers"):
        moving.update(q=(0.0, 1.0))
    _, values = read_outputs("127.0.0.1", ["robot_mode"], port=moving.port, timeout=5.0)
    assert values["robot_mode"] == 7


def test_fake_state_validates_its_fields():
    """FakeURState refuses malformed joints, modes and versions, naming the field."""
    with pytest.raises(ValueError, match="FakeURState.qd must be 6 finite"):
        FakeURState(qd=(0.0,) * 5)
    with pytest.raises(ValueError, match="FakeURState.robot_mode must be an integer code"):
        FakeURState(robot_mode=7.0)
    with pytest.raises(ValueError, match="FakeURState.controller_version must be 4"):
        FakeURState(controller_version=(5, 15))
