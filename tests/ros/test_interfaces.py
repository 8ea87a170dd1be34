"""rollover_interfaces (msgs/): the generated Python types import, carry their constants and
defaults, serialize, and work over DDS (FindGait service, RunSweep action) between two nodes
of one process on loopback.

Needs msgs/ built into the venv (scripts/setup.sh does it).
"""
import os
import pathlib
import re
import time

# Loopback-only discovery and a domain of our own, set before rclpy is imported / initialised.
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
DOMAIN_ID = int(os.environ.get("ROLLOVER_TEST_INTERFACES_DOMAIN_ID", "77"))
os.environ["ROS_DOMAIN_ID"] = str(DOMAIN_ID)

import numpy as np  # noqa: E402
import pytest  # noqa: E402

import rclpy  # noqa: E402
from rclpy.action import ActionClient, ActionServer  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.serialization import deserialize_message, serialize_message  # noqa: E402

try:
    from rollover_interfaces.action import RunSweep
    from rollover_interfaces.msg import (BipedParams, FootShape, GaitEvent, GaitResult,
                                         WalkerEnergy)
    from rollover_interfaces.srv import FindGait
except ImportError as e:  # pragma: no cover - a setup problem, not a test result
    raise ImportError(f"rollover_interfaces is not built into this venv ({e}); "
                      "run scripts/setup.sh") from e

# rosidl's parser (lark) imports the deprecated sre_* modules; not ours to fix.
pytestmark = pytest.mark.filterwarnings("ignore:module 'sre_:DeprecationWarning")

MSGS_DIR = pathlib.Path(__file__).resolve().parents[2] / "msgs"
TIMEOUT = 10.0


# --- types and constants ------------------------------------------------------------------------

def test_type_names():
    assert GaitResult.__module__.startswith("rollover_interfaces.msg")
    for cls, name in [(FootShape, "FootShape"), (BipedParams, "BipedParams"),
                      (GaitResult, "GaitResult"), (GaitEvent, "GaitEvent"),
                      (WalkerEnergy, "WalkerEnergy")]:
        assert cls.__name__ == name
    assert FindGait.Request and FindGait.Response
    assert RunSweep.Goal and RunSweep.Result and RunSweep.Feedback


def test_gait_result_status_constants():
    """GaitResult's STATUS_* constants are the core's Status codes, one for one."""
    from rollover.errors import Status
    expected = {f"STATUS_{s.name}": int(s) for s in Status}
    for name, value in expected.items():
        assert getattr(GaitResult, name) == value, name
    # no other STATUS_ constants sneaked in, so count_by_status can be sized from them
    found = {n for n in dir(GaitResult) if n.startswith("STATUS_")}
    assert found == set(expected)


def test_gait_event_constants():
    assert (GaitEvent.HEEL_STRIKE, GaitEvent.TOE_OFF, GaitEvent.FALL, GaitEvent.RESET) == (0, 1, 2, 3)
    assert (GaitEvent.FOOT_LEFT, GaitEvent.FOOT_RIGHT) == (0, 1)


def test_field_types_and_defaults():
    r = GaitResult()
    assert r.get_fields_and_field_types() == {
        "header": "std_msgs/Header",
        "foot": "rollover_interfaces/FootShape",
        "params": "rollover_interfaces/BipedParams",
        "found": "boolean", "stable": "boolean",
        "fixed_point": "double[8]",
        "eigenvalues_real": "sequence<double>", "eigenvalues_imag": "sequence<double>",
        "max_abs_eigenvalue": "double", "velocity": "double", "step_length": "double",
        "step_period": "double", "cot": "double", "peak_grf": "double",
        "peak_grf_normalized": "double", "required_friction": "double",
        "iterations": "uint32", "residual": "double", "status": "uint8", "message": "string",
    }
    assert r.fixed_point.shape == (8,) and not r.fixed_point.any()
    assert r.status == GaitResult.STATUS_OK and r.message == ""
    p = BipedParams()
    assert list(p.get_fields_and_field_types()) == [
        "use_defaults", "hip_mass", "foot_mass", "foot_mass_offset", "stiffness", "damping",
        "natural_leg_length", "slope", "gravity"]
    # zero-initialised: every field 0 means "Table I default"
    assert not p.use_defaults and p.hip_mass == 0.0 and p.slope == 0.0
    assert list(FootShape.get_fields_and_field_types()) == ["ra", "rb"]
    assert list(GaitEvent.get_fields_and_field_types()) == [
        "header", "event", "foot", "step_index", "time", "state", "dissipated", "impact_loss", "hip_x",
        "message"]
    assert GaitEvent().state.shape == (8,)
    assert list(WalkerEnergy.get_fields_and_field_types()) == [
        "header", "kinetic", "elastic", "gravitational", "dissipated", "total"]
    assert list(FindGait.Request.get_fields_and_field_types()) == [
        "foot", "params", "use_guess", "initial_guess", "tolerance", "max_iterations",
        "guess_is_gait", "guess_foot", "guess_slope", "guess_jacobian"]
    assert list(FindGait.Response.get_fields_and_field_types()) == ["result"]
    assert list(RunSweep.Goal.get_fields_and_field_types()) == [
        "ra_values", "rb_values", "slopes", "params", "bag_path"]
    assert list(RunSweep.Result.get_fields_and_field_types()) == [
        "bag_path", "total", "found", "stable", "failed", "skipped", "count_by_status"]
    assert list(RunSweep.Feedback.get_fields_and_field_types()) == [
        "done", "total", "current", "current_slope", "stable_so_far"]


def test_fixed_size_arrays_are_enforced_only_when_checking():
    # Jazzy's generated setters check types and sizes only with ROS_PYTHON_CHECK_FIELDS=1 or
    # check_fields=True. Unchecked, a 7-element fixed_point is accepted and serialize_message
    # then reads past its end (the 8th double is garbage): callers must pass 8 values.
    with pytest.raises(AssertionError):
        GaitResult(check_fields=True, fixed_point=[0.0] * 7)
    with pytest.raises(AssertionError):
        FindGait.Request(check_fields=True, initial_guess=[0.0] * 9)
    with pytest.raises(AssertionError):
        GaitEvent(check_fields=True, state=np.zeros(8, dtype=np.float32))
    GaitResult(check_fields=True, fixed_point=np.zeros(8))  # the right shape passes


# --- serialization ------------------------------------------------------------------------------

def _sample_result():
    r = GaitResult()
    r.header.stamp.sec = 1_700_000_000
    r.header.stamp.nanosec = 123_456_789
    r.header.frame_id = ""
    r.foot = FootShape(ra=0.2, rb=0.1)
    r.params = BipedParams(hip_mass=80.0, foot_mass=1.296, foot_mass_offset=0.1485,
                           stiffness=23309.0, damping=909.56, natural_leg_length=1.0,
                           slope=-0.034906585, gravity=9.81)
    r.found = True
    r.stable = True
    r.fixed_point = np.array([0.2, -0.4, 0.98, 1.0, -1.1, 0.3, 0.01, -0.02])
    r.eigenvalues_real = [0.5, -0.25, 1e-3]
    r.eigenvalues_imag = [0.0, 0.1, -0.1]
    r.max_abs_eigenvalue = 0.5
    r.velocity, r.step_length, r.step_period = 0.45, 0.4, 0.89
    r.cot, r.peak_grf, r.peak_grf_normalized, r.required_friction = 0.035, 1200.0, 1.48, 0.21
    r.iterations, r.residual = 7, 3.2e-11
    r.status = GaitResult.STATUS_OK
    r.message = "ok — ünïcode"
    return r


def test_serialization_round_trip_gait_result():
    r = _sample_result()
    data = serialize_message(r)
    assert isinstance(data, bytes) and data[:4] == b"\x00\x01\x00\x00"  # CDR little endian
    back = deserialize_message(data, GaitResult)
    assert back == r
    np.testing.assert_array_equal(back.fixed_point, r.fixed_point)
    assert list(back.eigenvalues_imag) == [0.0, 0.1, -0.1]
    assert back.message == "ok — ünïcode"
    assert back.params.slope == -0.034906585


def test_serialization_round_trip_others():
    msgs = [
        GaitEvent(event=GaitEvent.TOE_OFF, foot=GaitEvent.FOOT_RIGHT, step_index=12, time=3.5,
                  state=np.arange(8, dtype=float), message="x"),
        WalkerEnergy(kinetic=1.0, elastic=2.0, gravitational=-3.0, dissipated=0.5, total=0.5),
        FindGait.Request(foot=FootShape(ra=0.3, rb=0.05), use_guess=True,
                         initial_guess=np.ones(8), tolerance=1e-10, max_iterations=50),
        RunSweep.Goal(ra_values=[0.1, 0.2], rb_values=[0.05], slopes=[-0.03],
                      bag_path="/tmp/x"),
        RunSweep.Result(total=2, count_by_status=[2] + [0] * 10),
        RunSweep.Feedback(done=1, total=2, current=FootShape(ra=0.1, rb=0.05)),
    ]
    for m in msgs:
        assert deserialize_message(serialize_message(m), type(m)) == m, type(m).__name__


# --- over DDS between two nodes ------------------------------------------------------------------

@pytest.fixture
def ros_context():
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=DOMAIN_ID)
    try:
        yield ctx
    finally:
        ctx.try_shutdown()


def _spin_until(executor, future, timeout=TIMEOUT):
    deadline = time.monotonic() + timeout
    while not future.done() and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.05)
    assert future.done(), "timed out"
    return future.result()


def test_find_gait_service_between_two_nodes(ros_context):
    server_node = rclpy.create_node("test_gait_server", context=ros_context)
    client_node = rclpy.create_node("test_gait_client", context=ros_context)
    seen = []

    def handle(request, response):
        seen.append(request)
        r = response.result
        r.header.stamp = server_node.get_clock().now().to_msg()
        r.foot, r.params = request.foot, request.params
        if request.foot.ra < 0 or request.params.slope > 0:
            r.status = GaitResult.STATUS_INVALID_REQUEST
            r.message = "negative ra or uphill slope"
            return response
        r.found = r.stable = True
        r.fixed_point = np.asarray(request.initial_guess) * 2.0
        r.eigenvalues_real, r.eigenvalues_imag = [0.3, 0.1], [0.0, 0.0]
        r.max_abs_eigenvalue = 0.3
        r.iterations = request.max_iterations
        r.residual = request.tolerance / 10
        r.status = GaitResult.STATUS_OK
        return response

    executor = SingleThreadedExecutor(context=ros_context)
    try:
        server_node.create_service(FindGait, "find_gait", handle)
        client = client_node.create_client(FindGait, "find_gait")
        executor.add_node(server_node)
        executor.add_node(client_node)
        assert client.wait_for_service(timeout_sec=TIMEOUT)

        req = FindGait.Request(foot=FootShape(ra=0.2, rb=0.1), use_guess=True,
                               initial_guess=np.linspace(-1, 1, 8), tolerance=1e-9,
                               max_iterations=40)
        req.params.use_defaults = True
        resp = _spin_until(executor, client.call_async(req))
        res = resp.result
        assert res.status == GaitResult.STATUS_OK and res.found and res.stable
        np.testing.assert_allclose(res.fixed_point, np.linspace(-2, 2, 8))
        assert res.foot == req.foot and res.params.use_defaults
        assert res.iterations == 40 and res.residual == pytest.approx(1e-10)
        assert list(res.eigenvalues_real) == [0.3, 0.1]
        assert res.header.stamp.sec > 0
        assert len(seen) == 1 and seen[0].use_guess

        bad = FindGait.Request(foot=FootShape(ra=0.2, rb=0.1))
        bad.params.slope = 0.01
        res = _spin_until(executor, client.call_async(bad)).result
        assert res.status == GaitResult.STATUS_INVALID_REQUEST and not res.found
        assert "uphill" in res.message
    finally:
        executor.shutdown()
        server_node.destroy_node()
        client_node.destroy_node()


def test_run_sweep_action_between_two_nodes(ros_context):
    server_node = rclpy.create_node("test_sweep_server", context=ros_context)
    client_node = rclpy.create_node("test_sweep_client", context=ros_context)
    n_status = len([n for n in dir(GaitResult) if n.startswith("STATUS_")])

    def execute(goal_handle):
        g = goal_handle.request
        points = [(ra, rb, s) for ra in g.ra_values for rb in g.rb_values for s in g.slopes]
        counts = [0] * n_status
        fb = RunSweep.Feedback(total=len(points))
        for i, (ra, rb, s) in enumerate(points):
            fb.done, fb.current, fb.current_slope = i + 1, FootShape(ra=ra, rb=rb), s
            fb.stable_so_far = i + 1
            goal_handle.publish_feedback(fb)
            counts[GaitResult.STATUS_OK] += 1
        goal_handle.succeed()
        return RunSweep.Result(bag_path=g.bag_path, total=len(points), found=len(points),
                               stable=len(points), count_by_status=counts)

    executor = SingleThreadedExecutor(context=ros_context)
    server = ActionServer(server_node, RunSweep, "run_sweep", execute)
    client = ActionClient(client_node, RunSweep, "run_sweep")
    feedback = []
    try:
        executor.add_node(server_node)
        executor.add_node(client_node)
        assert client.wait_for_server(timeout_sec=TIMEOUT)
        goal = RunSweep.Goal(ra_values=[0.1, 0.2], rb_values=[0.05, 0.1, 0.15],
                             slopes=[-0.03], bag_path="out/sweep_test")
        goal_handle = _spin_until(
            executor, client.send_goal_async(goal, feedback_callback=lambda m: feedback.append(m.feedback)))
        assert goal_handle.accepted
        wrapped = _spin_until(executor, goal_handle.get_result_async())
        res = wrapped.result
        assert res.total == 6 and res.stable == 6 and res.bag_path == "out/sweep_test"
        assert list(res.count_by_status) == [6] + [0] * (n_status - 1)
        # Feedback and result travel on different topics: feedback that arrives after the
        # result is dropped by the client, so only ask for an in-order, consistent subset.
        expected = [FootShape(ra=ra, rb=rb) for ra in goal.ra_values for rb in goal.rb_values]
        assert feedback, "no feedback received"
        dones = [f.done for f in feedback]
        assert dones == sorted(set(dones)) and set(dones) <= set(range(1, 7))
        for f in feedback:
            assert f.total == 6 and f.current == expected[f.done - 1]
            assert f.current_slope == pytest.approx(-0.03) and f.stable_so_far == f.done
    finally:
        client.destroy()
        server.destroy()
        executor.shutdown()
        server_node.destroy_node()
        client_node.destroy_node()


# --- the .msg sources document their units ------------------------------------------------------

def _interface_files():
    return sorted(p for ext in ("msg", "srv", "action") for p in MSGS_DIR.glob(f"{ext}/*.{ext}"))


def test_every_field_is_commented():
    files = _interface_files()
    assert len(files) == 7
    field = re.compile(r"^[A-Za-z_][\w/]*(\[\d*\])?\s+\w+")
    for path in files:
        prev_comment = False
        for no, line in enumerate(path.read_text().splitlines(), 1):
            s = line.strip()
            if not s:
                continue
            if s.startswith("#"):
                prev_comment = True
                continue
            if s == "---":
                prev_comment = False
                continue
            assert field.match(s), f"{path.name}:{no}: unexpected line {s!r}"
            assert prev_comment or "#" in s, f"{path.name}:{no}: field without a comment: {s!r}"
            # a comment block documents the fields that follow it, up to the next blank line
            # (consecutive field lines share it)
