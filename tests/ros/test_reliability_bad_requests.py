"""Issue 6, item 1: bad requests never hurt the service.

One gait server, started once, and one long-lived client in this process. Hypothesis sends well
over a thousand FindGait requests with random, extreme and malformed values (NaN, inf, negative,
zero, 1e300, radii above the leg length, slopes of 0 = default and uphill, huge iteration counts,
tiny tolerances, bad initial guesses, guess_is_gait with a bad guess_foot / guess_slope /
guess_jacobian, an 8 MB guess_jacobian). Most are invalid (answered at once with
STATUS_INVALID_REQUEST); about one in twelve is valid but hard, bounded by the server's
time_limit_s, set to 0.2 s through the parameter service for the run. Every request gets an
answer within a bounded wait with a status from GaitResult's STATUS_* set and a consistent
result; the server's RSS stays flat after warm-up; and good requests right after get the core's
answers (to 1e-9).

Node parameters likewise: invalid values (wrong types, NaN, out of range, unset, undeclared
names) sent through each node's parameter service (rclpy AsyncParameterClient) are rejected with
a reason and change nothing, for the gait server, the sweep manager and the simulator.
(The CLI is fuzzed in tests/test_fuzz_cli.py.)
"""
from __future__ import annotations

import math
import time

import numpy as np
import pytest
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st

from relutil import rss_kb
from test_gait_server import assert_matches_core

pytestmark = pytest.mark.filterwarnings("ignore:module 'sre_:DeprecationWarning")

N_FUZZ = 1200                 # hypothesis examples (plus the explicit cases)
WARMUP = 200                  # requests before the RSS baseline
RSS_GROWTH_KB = 30 * 1024
ANSWER_BOUND_S = 60.0         # every answer within this (time_limit_s 0.2 s bounds the hard ones)
TIME_LIMIT_S = 0.2

nan, inf = math.nan, math.inf
BIPED = ("hip_mass", "foot_mass", "foot_mass_offset", "stiffness", "damping", "natural_leg_length", "slope",
         "gravity")
EXTREME = [nan, inf, -inf, 0.0, -0.0, 1e300, -1e300, 5e-324, -5e-324, 1e-300, -1.0, 1.5, 2.0, 1e9, 101.0]
any_float = st.one_of(st.sampled_from(EXTREME), st.floats(allow_nan=True, allow_infinity=True))

# one field (or a group) made invalid for sure; (setter, words expected in the reason or None)
INVALID = [
    ("ra", nan), ("ra", inf), ("ra", -inf), ("ra", -0.1), ("ra", 1e300), ("ra", 1.5), ("rb", nan), ("rb", -1e-9),
    ("rb", 1.0000001), ("rb", 1e300), ("hip_mass", -80.0), ("hip_mass", nan), ("hip_mass", 1e300),
    ("foot_mass", -1.0), ("foot_mass", inf), ("foot_mass_offset", -0.1), ("foot_mass_offset", 5.0),
    ("stiffness", -1.0), ("stiffness", 2e9), ("stiffness", nan), ("damping", -5.0), ("damping", 1e300),
    ("natural_leg_length", -1.0), ("natural_leg_length", 1e300), ("natural_leg_length", nan),
    ("slope", 0.05), ("slope", 5e-324), ("slope", 1e300), ("slope", -1.0), ("slope", -inf), ("slope", nan),
    ("gravity", -9.81), ("gravity", nan), ("tolerance", nan), ("tolerance", -1e-9), ("tolerance", inf),
    ("tolerance", 1.0), ("tolerance", 1e300), ("guess", nan), ("guess", inf), ("guess", -inf),
    ("guess_foot", nan), ("guess_foot", -1.0), ("guess_foot", 1e300), ("guess_slope", 0.0), ("guess_slope", 0.1),
    ("guess_slope", nan), ("guess_slope", -1.0), ("jacobian", 63), ("jacobian", 65), ("jacobian", 1),
    ("jacobian", nan), ("jacobian", inf),
]


def documented_statuses() -> set[int]:
    from rollover_interfaces.msg import GaitResult
    return {getattr(GaitResult, n) for n in dir(GaitResult) if n.startswith("STATUS_")}


def base_request(draw):
    """A valid request near the nominal walker (as a dict of fields)."""
    from rollover.params import NOMINAL
    d = {"ra": draw(st.floats(0.1, 0.55)), "rb": draw(st.floats(0.1, 0.55)),
         "params": {f: 0.0 for f in BIPED}, "use_defaults": draw(st.booleans()),
         "use_guess": False, "guess": None, "guess_is_gait": False, "guess_foot": (0.0, 0.0),
         "guess_slope": NOMINAL.slope, "jacobian": [], "tolerance": 0.0, "max_iterations": 0}
    return d


@st.composite
def requests(draw):
    """(kind, request fields): 'invalid' (one or more fields invalid for sure), 'hard' (valid but
    costly: tiny tolerances, huge iteration counts, odd guesses, walkers far from Table I) or
    'random' (every field from the wide float strategy)."""
    kind = draw(st.sampled_from(["invalid"] * 17 + ["hard"] + ["random"] * 2))
    d = base_request(draw)
    if kind == "random":
        d["ra"], d["rb"] = draw(any_float), draw(any_float)
        d["params"] = {f: draw(st.one_of(st.just(0.0), any_float)) for f in BIPED}
        d["tolerance"] = draw(st.one_of(st.just(0.0), any_float))
        d["max_iterations"] = draw(st.integers(0, 2**32 - 1))
        d["use_guess"] = draw(st.booleans())
        d["guess"] = draw(st.lists(any_float, min_size=8, max_size=8))
        d["guess_is_gait"] = draw(st.booleans())
        d["guess_foot"] = (draw(any_float), draw(any_float))
        d["guess_slope"] = draw(any_float)
        d["jacobian"] = draw(st.one_of(st.just([]), st.lists(any_float, min_size=64, max_size=64),
                                       st.lists(any_float, max_size=80)))
        return kind, d
    if kind == "hard":
        d["tolerance"] = draw(st.sampled_from([0.0, 5e-324, 1e-300, 1e-16, 1e-13, 1e-9, 1e-3]))
        d["max_iterations"] = draw(st.sampled_from([0, 1, 2, 200, 10**6, 2**32 - 1]))
        for f in draw(st.lists(st.sampled_from(BIPED), max_size=3, unique=True)):
            d["params"][f] = {"hip_mass": draw(st.floats(1.0, 1e5)), "foot_mass": draw(st.floats(0.01, 100.0)),
                              "foot_mass_offset": draw(st.floats(0.0, 0.9)), "stiffness": draw(st.floats(1.0, 1e9)),
                              "damping": draw(st.floats(0.0, 1e7)), "natural_leg_length": draw(st.floats(0.6, 3.0)),
                              "slope": draw(st.floats(-0.5, -1e-6)), "gravity": draw(st.floats(0.1, 100.0))}[f]
        g = draw(st.sampled_from(["none", "newton", "gait"]))
        if g != "none":
            d["use_guess"] = True
            d["guess"] = draw(st.lists(st.floats(-3.0, 3.0), min_size=8, max_size=8))
        if g == "gait":
            d["guess_is_gait"] = True
            d["guess_foot"] = (draw(st.floats(0.0, 0.6)), draw(st.floats(0.01, 0.6)))
            d["guess_slope"] = draw(st.floats(-0.5, -1e-3))
            d["jacobian"] = draw(st.one_of(st.just([]), st.lists(st.floats(-1e3, 1e3), min_size=64, max_size=64),
                                           st.just([0.0] * 64)))
        return kind, d
    # invalid: break one to three fields for sure; the rest random-but-valid
    d["params"]["natural_leg_length"] = 0.0          # Table I leg (1 m): radii above it are invalid
    for what, v in draw(st.lists(st.sampled_from(INVALID), min_size=1, max_size=3)):
        if what in ("ra", "rb", "tolerance"):
            d[what] = v
        elif what == "guess":
            d["use_guess"] = True
            d["guess"] = [0.1, -0.2, 0.95, 0.95, -1.0, 1.0, 0.0, 0.0]
            d["guess"][draw(st.integers(0, 7))] = v
        elif what in ("guess_foot", "guess_slope", "jacobian"):
            d["use_guess"] = d["guess_is_gait"] = True
            d["guess"] = d["guess"] or [0.1, -0.2, 0.95, 0.95, -1.0, 1.0, 0.0, 0.0]
            if what == "guess_foot":
                d["guess_foot"] = (v, 0.3) if draw(st.booleans()) else (0.3, v)
            elif what == "guess_slope":
                d["guess_slope"] = v
            else:
                d["jacobian"] = [1.0] * v if isinstance(v, int) else [0.5] * 63 + [v]
        else:
            d["params"][what] = v
            d["use_defaults"] = False
    return kind, d


def to_msg(d):
    from rollover_interfaces.msg import FootShape
    from rollover_interfaces.srv import FindGait
    req = FindGait.Request(foot=FootShape(ra=float(d["ra"]), rb=float(d["rb"])))
    for f in BIPED:
        setattr(req.params, f, float(d["params"][f]))
    req.params.use_defaults = bool(d["use_defaults"])
    req.use_guess = bool(d["use_guess"])
    if d["guess"] is not None:
        req.initial_guess = np.asarray(d["guess"], dtype=float)
    req.guess_is_gait = bool(d["guess_is_gait"])
    req.guess_foot = FootShape(ra=float(d["guess_foot"][0]), rb=float(d["guess_foot"][1]))
    req.guess_slope = float(d["guess_slope"])
    req.guess_jacobian = [float(v) for v in d["jacobian"]]
    req.tolerance = float(d["tolerance"])
    req.max_iterations = int(d["max_iterations"])
    return req


def check_result(res, statuses):
    """A well-formed GaitResult with a documented status."""
    from rollover_interfaces.msg import GaitResult
    assert res.status in statuses, (res.status, res.message)
    assert res.found == (res.status == GaitResult.STATUS_OK), (res.status, res.found, res.message)
    assert not res.stable or res.found
    assert len(res.fixed_point) == 8 and len(res.eigenvalues_real) == len(res.eigenvalues_imag)
    assert res.found or res.message, "a failure without a reason"
    assert not res.message.startswith("internal error"), res.message     # the server's catch-all


def set_params(ros, pc, params, timeout=20):
    return list(ros.result(pc.set_parameters(params), timeout, "set_parameters").results)


def get_params(ros, pc, names, timeout=20):
    from rclpy.parameter import parameter_value_to_python
    vals = ros.result(pc.get_parameters(names), timeout, "get_parameters").values
    return {n: parameter_value_to_python(v) for n, v in zip(names, vals)}


def test_bad_requests_never_hurt_the_gait_server(procs, ros):
    from rclpy.parameter import Parameter
    from rclpy.parameter_client import AsyncParameterClient
    from rollover.gait import find_gait
    from rollover.params import NOMINAL
    from rollover_interfaces.msg import FootShape, GaitResult
    from rollover_interfaces.srv import FindGait

    server = procs.module("gait", "rollover_ros.gait_server", "--index", "5")
    cli = ros.node.create_client(FindGait, "/rollover/gait_5/find_gait")
    pc = AsyncParameterClient(ros.node, "/rollover/gait_5")
    ros.spin_until(lambda: cli.service_is_ready() and pc.services_are_ready(), 40, "the gait server")
    statuses = documented_statuses()
    ok = set_params(ros, pc, [Parameter("time_limit_s", value=TIME_LIMIT_S)])
    assert ok[0].successful, ok[0].reason

    stats = {"requests": 0, "by_kind": {}, "by_status": {}, "max_s": {}, "rss": []}

    def call(req, kind):
        t0 = time.monotonic()
        res = ros.result(cli.call_async(req), ANSWER_BOUND_S, f"an answer to a {kind} request").result
        dt = time.monotonic() - t0
        stats["requests"] += 1
        stats["by_kind"][kind] = stats["by_kind"].get(kind, 0) + 1
        stats["by_status"][res.status] = stats["by_status"].get(res.status, 0) + 1
        stats["max_s"][kind] = max(stats["max_s"].get(kind, 0.0), dt)
        if stats["requests"] == WARMUP:
            stats["rss"].append(rss_kb(server.pid))
        check_result(res, statuses)
        return res

    # explicit cases first: each kind of bad value named in the issue, at least once
    explicit = []
    for what, v in INVALID:
        explicit.append(("invalid", {"kind": what, "v": v}))
    for kind, spec in explicit:
        d = {"ra": 0.3, "rb": 0.3, "params": {f: 0.0 for f in BIPED}, "use_defaults": False, "use_guess": False,
             "guess": None, "guess_is_gait": False, "guess_foot": (0.3, 0.3), "guess_slope": NOMINAL.slope,
             "jacobian": [], "tolerance": 0.0, "max_iterations": 0}
        what, v = spec["kind"], spec["v"]
        if what in ("ra", "rb", "tolerance"):
            d[what] = v
        elif what == "guess":
            d["use_guess"], d["guess"] = True, [v] * 8
        elif what in ("guess_foot", "guess_slope", "jacobian"):
            d["use_guess"] = d["guess_is_gait"] = True
            d["guess"] = list(NOMINAL_FP)
            if what == "guess_foot":
                d["guess_foot"] = (v, 0.3)
            elif what == "guess_slope":
                d["guess_slope"] = v
            else:
                d["jacobian"] = [1.0] * v if isinstance(v, int) else [v] * 64
        else:
            d["params"][what] = v
        res = call(to_msg(d), "explicit invalid")
        assert res.status == GaitResult.STATUS_INVALID_REQUEST, (what, v, res.status, res.message)
    huge = {"ra": 0.3, "rb": 0.3, "params": {f: 0.0 for f in BIPED}, "use_defaults": True, "use_guess": True,
            "guess": list(NOMINAL_FP), "guess_is_gait": True, "guess_foot": (0.363, 0.363),
            "guess_slope": NOMINAL.slope, "jacobian": [0.0] * 1_000_000, "tolerance": 1e-300,
            "max_iterations": 2**32 - 1}
    res = call(to_msg(huge), "explicit invalid")                    # an 8 MB request
    assert res.status == GaitResult.STATUS_INVALID_REQUEST and "guess_jacobian" in res.message
    for d in ({"ra": 0.363, "rb": 0.363, "tolerance": 5e-324, "max_iterations": 2**32 - 1},      # clamped
              {"ra": 0.0, "rb": 0.0, "tolerance": 0.0, "max_iterations": 0},                     # point foot
              {"ra": 0.5, "rb": 0.05, "tolerance": 1e-16, "max_iterations": 10**6}):
        full = {"params": {f: 0.0 for f in BIPED}, "use_defaults": False, "use_guess": False, "guess": None,
                "guess_is_gait": False, "guess_foot": (0.0, 0.0), "guess_slope": NOMINAL.slope, "jacobian": [],
                **d}
        call(to_msg(full), "explicit hard")

    @settings(max_examples=N_FUZZ, deadline=None, database=None, derandomize=True,
              phases=(Phase.explicit, Phase.generate, Phase.shrink),
              suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
    @given(requests())
    def prop(kind_d):
        kind, d = kind_d
        res = call(to_msg(d), kind)
        if kind == "invalid":
            assert res.status == GaitResult.STATUS_INVALID_REQUEST, (d, res.status, res.message)

    prop()
    stats["rss"].append(rss_kb(server.pid))
    assert server.poll() is None, "the server died"
    assert stats["requests"] >= 1000
    growth = stats["rss"][-1] - stats["rss"][0]
    assert growth < RSS_GROWTH_KB, f"RSS grew by {growth} kB after warm-up: {stats['rss']}"

    # good requests right after: the core's answers (the server's default time limit back)
    assert set_params(ros, pc, [Parameter("time_limit_s", value=30.0)])[0].successful
    nominal = find_gait(NOMINAL)
    assert_matches_core(call(FindGait.Request(foot=FootShape(ra=NOMINAL.ra, rb=NOMINAL.rb)), "good"), nominal)
    warm = to_msg({"ra": 0.3, "rb": 0.25, "params": {f: 0.0 for f in BIPED}, "use_defaults": True, "use_guess": True,
                   "guess": list(nominal.fixed_point), "guess_is_gait": False, "guess_foot": (0.0, 0.0),
                   "guess_slope": 0.0, "jacobian": [], "tolerance": 0.0, "max_iterations": 0})
    assert_matches_core(call(warm, "good"), find_gait(NOMINAL.replace(ra=0.3, rb=0.25), guess=nominal.fixed_point))
    names = {int(getattr(GaitResult, n)): n[7:] for n in dir(GaitResult) if n.startswith("STATUS_")}
    print(f"\nFindGait requests: {stats['requests']} ({stats['by_kind']}); statuses: "
          f"{ {names.get(s, s): c for s, c in sorted(stats['by_status'].items())} }; slowest answer per kind (s): "
          f"{ {k: round(v, 3) for k, v in stats['max_s'].items()} }; RSS after warm-up {stats['rss'][0]} kB, "
          f"at the end {stats['rss'][-1]} kB")


NOMINAL_FP = [0.18, -0.36, 0.99, 0.99, -1.1, 1.6, -0.01, 0.0]   # a plausible state (not the fixed point)


# --- parameters ------------------------------------------------------------------------------

Parameter_NOT_SET = object()    # stands for "unset" (Parameter.Type.NOT_SET)
TEXT = st.text(st.characters(blacklist_categories=("Cs", "Cc")), max_size=8)


def _bad_common():
    """Values that are invalid for every parameter of these nodes, whatever its type."""
    return st.one_of(st.just(Parameter_NOT_SET), st.lists(st.booleans(), min_size=1, max_size=4),
                     st.lists(TEXT, min_size=1, max_size=3).filter(lambda v: any(v)))


def bad_number(lo: float, hi: float, integer: bool = False, lo_open: bool = False):
    """Values a number parameter in [lo, hi] must refuse."""
    out = [st.sampled_from([nan, inf, -inf]), TEXT, st.booleans(), _bad_common(),
           st.lists(st.floats(allow_nan=False), min_size=1, max_size=8)]
    if lo_open:
        out.append(st.floats(max_value=lo, allow_nan=False))
    elif lo > -inf:
        out.append(st.floats(max_value=lo, exclude_max=True, allow_nan=False).filter(lambda v: v < lo))
    if hi < inf:
        out.append(st.floats(min_value=hi, exclude_min=True, allow_nan=False).filter(lambda v: v > hi))
    if integer:
        out.append(st.floats(min_value=lo, max_value=hi, allow_nan=False))      # a double where an int belongs
        out.append(st.integers(max_value=int(math.ceil(lo)) - 1, min_value=-2**63))
        if hi < 2**62:
            out.append(st.integers(min_value=int(hi) + 1, max_value=2**63 - 1))
    return st.one_of(*out)


GAIT_SERVER_BAD = {
    "max_iterations_cap": bad_number(1, 10000, integer=True),
    "min_tolerance": bad_number(1e-16, 1e-3),
    "time_limit_s": bad_number(0.01, 86400.0),
}
SWEEP_MANAGER_BAD = {
    "servers": st.one_of(st.integers(-2**63, 2**63 - 1), st.floats(), st.booleans(), TEXT,
                         st.just(Parameter_NOT_SET),
                         st.lists(TEXT.filter(lambda s: s and not s.startswith("/")),
                                  min_size=1, max_size=3)),
    "request_timeout_s": bad_number(0.05, 86400.0),
    "bad_server_cooldown_s": bad_number(0.0, 86400.0),
    "tolerance": bad_number(0.0, 1e-3),
    "max_iterations": bad_number(0, 100000, integer=True),
    "warm_start": st.one_of(TEXT.filter(lambda s: s not in ("auto", "always", "never")),
                            st.integers(-2**63, 2**63 - 1), st.floats(), _bad_common()),
    "default_bag_path": st.one_of(st.just(""), st.integers(-2**63, 2**63 - 1), st.floats(), st.booleans(),
                                  _bad_common()),
}
SIM_BAD = {
    "ra": bad_number(0.0, 1.0), "rb": bad_number(0.0, 1.0), "hip_mass": bad_number(0.0, 1e5, lo_open=True),
    "foot_mass": bad_number(0.0, 1e4, lo_open=True), "foot_mass_offset": bad_number(0.0, 1.0),
    "stiffness": bad_number(0.0, 1e9, lo_open=True), "damping": bad_number(0.0, 1e7),
    "natural_leg_length": bad_number(0.363, 100.0), "gravity": bad_number(0.0, inf, lo_open=True),
    "slope_deg": bad_number(-30.0, 0.0, lo_open=True).filter(lambda v: not isinstance(v, float) or v >= 0 or v <= -30),
    "initial_state": st.one_of(TEXT, st.booleans(), st.integers(-2**63, 2**63 - 1), st.floats(),
                               st.just(Parameter_NOT_SET),
                               st.lists(st.floats(-1.0, 1.0), min_size=1, max_size=20).filter(lambda v: len(v) != 8),
                               st.lists(st.sampled_from([nan, inf, -inf]), min_size=8, max_size=8),
                               st.lists(st.booleans(), min_size=8, max_size=8),
                               st.lists(TEXT, min_size=8, max_size=8)),
    "perturb": st.one_of(st.sampled_from([nan, inf, -inf]), TEXT, st.booleans(), _bad_common()),
    "rate_hz": bad_number(1.0, 1e5), "real_time_factor": bad_number(0.0, 1e6),
    "steps": bad_number(0, inf, integer=True), "marker_rate_hz": bad_number(0.0, 1000.0),
    "clock_rate_hz": bad_number(0.0, 1e5, lo_open=True), "wait_for_subscribers": bad_number(0, 1000, integer=True),
    "ack_timeout_s": bad_number(0.0, 60.0),
}


def to_parameter(name, value):
    from rclpy.parameter import Parameter
    if value is Parameter_NOT_SET:
        return Parameter(name, Parameter.Type.NOT_SET)
    return Parameter(name, value=value)


def fuzz_parameters(ros, node_name, bad, n_examples):
    """Each bad value rejected with a reason; nothing changed; undeclared names refused too."""
    from rclpy.parameter_client import AsyncParameterClient
    pc = AsyncParameterClient(ros.node, node_name)
    ros.spin_until(pc.services_are_ready, 40, f"{node_name}'s parameter services")
    before = get_params(ros, pc, sorted(bad))
    count = {"n": 0}

    @settings(max_examples=n_examples, deadline=None, database=None, derandomize=True,
              phases=(Phase.explicit, Phase.generate, Phase.shrink),
              suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
    @given(st.sampled_from(sorted(bad)).flatmap(lambda n: st.tuples(st.just(n), bad[n])))
    def prop(name_value):
        name, value = name_value
        (r,) = set_params(ros, pc, [to_parameter(name, value)])
        count["n"] += 1
        assert not r.successful, f"{node_name}: {name} = {value!r} was accepted"
        assert r.reason.strip(), f"{node_name}: {name} = {value!r} rejected without a reason"

    prop()
    for name in ("no_such_parameter", "use_sim_time_typo"):
        (r,) = set_params(ros, pc, [to_parameter(name, 1.0)])
        assert not r.successful and r.reason.strip()
        count["n"] += 1
    assert get_params(ros, pc, sorted(bad)) == before, "a rejected value changed a parameter"
    return count["n"]


def test_invalid_parameters_are_rejected_with_a_reason(procs, ros):
    from rclpy.parameter import Parameter
    from rclpy.parameter_client import AsyncParameterClient
    gait = procs.module("gait", "rollover_ros.gait_server", "--index", "6")
    sweep = procs.module("sweep", "rollover_ros.sweep_manager")
    sim = procs.module("sim", "rollover_ros.sim_node", "--ros-args", "-p", "steps:=1", "-p", "real_time_factor:=0.0")
    counts = {
        "gait server": fuzz_parameters(ros, "/rollover/gait_6", GAIT_SERVER_BAD, 150),
        "sweep manager": fuzz_parameters(ros, "/rollover/rollover_sweep", SWEEP_MANAGER_BAD, 200),
        "simulator": fuzz_parameters(ros, "/rollover_sim", SIM_BAD, 250),
    }
    for p in (gait, sweep, sim):
        assert p.poll() is None, procs.dump()
    # and each node still takes a valid change
    for node, name, value in (("/rollover/gait_6", "time_limit_s", 5.0),
                              ("/rollover/rollover_sweep", "request_timeout_s", 7.0),
                              ("/rollover_sim", "marker_rate_hz", 10.0)):
        pc = AsyncParameterClient(ros.node, node)
        (r,) = set_params(ros, pc, [Parameter(name, value=value)])
        assert r.successful, (node, r.reason)
        assert get_params(ros, pc, [name]) == {name: value}
    log = procs.dump()
    assert "Traceback" not in log, log
    print(f"\ninvalid parameter values rejected: {counts}")
