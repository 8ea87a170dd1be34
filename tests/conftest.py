"""Shared fixtures: the nominal gait is solved once per test session."""
import pytest

from rollover.gait import find_gait
from rollover.params import NOMINAL


@pytest.fixture(scope="session")
def nominal_gait():
    g = find_gait(NOMINAL)
    assert g.found, g.message
    return g
