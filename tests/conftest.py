"""Shared fixtures of the omnitrack test suite: the paper's parameters (4.1) and reference (4.2).

The hypothesis profile drops the per-example deadline (the first simulation of a session loads
the compiled integrator), keeps the number of examples modest so the suite stays fast, and
writes no example database into the working tree. ``OMNITRACK_HYPOTHESIS_PROFILE=thorough``
runs 1000 examples per property instead.
"""
import os

import numpy as np
import pytest
from hypothesis import HealthCheck, settings

from omnitrack import HarmonicReference, RobotParameters

settings.register_profile("omnitrack", deadline=None, max_examples=30, database=None,
                          suppress_health_check=[HealthCheck.too_slow])
settings.register_profile("thorough", parent=settings.get_profile("omnitrack"), max_examples=1000)
settings.load_profile(os.environ.get("OMNITRACK_HYPOTHESIS_PROFILE", "omnitrack"))


@pytest.fixture(scope="session")
def params() -> RobotParameters:
    """The parameter set (4.1) of the paper (h = 9 N·s/m)."""
    return RobotParameters.paper()


@pytest.fixture(scope="session")
def reference() -> HarmonicReference:
    """The ellipse (4.2) of the paper."""
    return HarmonicReference.paper()


@pytest.fixture()
def rng() -> np.random.Generator:
    """A seeded generator, for the tests that sample outside hypothesis."""
    return np.random.default_rng(20200110)
