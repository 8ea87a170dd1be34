"""Bad input never escapes as a traceback: property-based tests of Params and the CLI (issue 6.1)."""
import io
import math
from contextlib import redirect_stderr, redirect_stdout

import hypothesis.strategies as st
from hypothesis import HealthCheck, given, settings

from rollover import cli
from rollover.errors import ParameterError
from rollover.params import Params

WILD = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0.0, -0.0, 1e300, -1e300, 1e-300, 5e-324, float("nan"), float("inf"), -1.0, 2.0, 1e9]),
    st.integers(min_value=-10**6, max_value=10**6),
)
FIELDS = ("M", "m", "l", "k", "b", "Lnat", "ra", "rb", "slope", "g")


@settings(max_examples=2000, deadline=None)
@given(st.dictionaries(st.sampled_from(FIELDS), WILD, max_size=6))
def test_params_either_validate_or_raise_parameter_error(changes):
    try:
        p = Params(**changes)
    except ParameterError as e:
        assert str(e)                      # says what is wrong
        return
    for name in FIELDS:
        assert math.isfinite(getattr(p, name))
    assert p.slope < 0 and p.M > 0 and p.m > 0 and p.k > 0 and p.ra >= 0 and p.rb >= 0


TOKENS = st.one_of(
    st.sampled_from(["nan", "inf", "-inf", "-1", "0", "1e300", "-1e-300", "abc", "", "0x10", "1,2", "--", "-", "2"]),
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.text(max_size=8),
)
OPTIONS = ["--ra", "--rb", "--slope-deg", "--M", "--m", "--l", "--k", "--b", "--lnat", "--guess", "--leg-ref", "--json"]


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.tuples(st.sampled_from(OPTIONS), TOKENS), min_size=1, max_size=4))
def test_cli_bad_input_is_one_line_and_exit_2(pairs):
    argv = ["gait"]
    for opt, val in pairs:
        argv += [opt] if opt == "--json" else [opt, val]
    # valid combinations would run a gait search: keep the fuzz on the rejection path by
    # forcing one clearly invalid value, so every call must come back with exit 2
    argv += ["--ra", "-1"]
    out, err = io.StringIO(), io.StringIO()
    with redirect_stdout(out), redirect_stderr(err):
        try:
            code = cli.main(argv)
        except SystemExit as e:           # argparse --help etc.
            code = e.code
    assert code == 2, (argv, err.getvalue())
    lines = err.getvalue().strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("rollover: error:"), (argv, err.getvalue())
    assert "Traceback" not in err.getvalue()
