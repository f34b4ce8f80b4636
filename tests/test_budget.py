"""hill_mj.protocols.budget: run sizes estimated before a run, checked against the steps the runs take."""

import math

import numpy as np
import pytest

from hill_mj.protocols import budget, rig as protocols
from hill_mj.physics.params import preset


@pytest.mark.parametrize("fiber", ["soleus", "edl", "holmes2006"])
def test_force_velocity_estimate_against_the_steps_it_takes(fiber):
    p = preset(fiber)
    velocities = protocols.velocities_for_points(p, 6)
    curve = protocols.force_velocity(p, velocities)
    estimate = budget.force_velocity_steps(p, velocities, protocols.DEFAULT_DT_S)
    kept = sum(len(t) for t in curve.traces)  # samples held at once: every clamp's Trace
    assert 0.5 * kept < estimate.samples < 2.0 * kept


def test_isovelocity_estimate_and_bound():
    p = preset("edl")
    trace = protocols.isovelocity(p, 2.0)
    estimate = budget.isovelocity_steps(p, 2.0, protocols.DEFAULT_DT_S)
    assert 0.5 * len(trace) < estimate.steps < 2.0 * len(trace)
    # Never more than the MTU's length allows: 0.7 L0 at 1e-3 L0/s is 700 s.
    assert budget.shortening_time_s(p, 1e-3, None) <= (1 - p.Lse0_L0) / 1e-3


def test_isometric_estimate_is_the_step_count():
    e = budget.isometric_steps(2.0, 1e-3)
    assert e.steps == pytest.approx(2000) and e.memory_bytes == pytest.approx(2000 * budget.BYTES_PER_STEP)


def test_limits_refuse_unless_confirmed():
    huge = budget.isometric_steps(1e6, 1e-3)
    with pytest.raises(budget.RunTooLargeError, match=r"up to 1e\+09 steps, about 152,588 MiB of memory"):
        budget.check(huge, "this run")
    assert budget.check(huge, "this run", yes=True) is huge
    assert budget.check(budget.isometric_steps(2.0, 1e-3), "this run").steps == pytest.approx(2000)
    # A time step or duration the protocol refuses is left to the protocol's own message.
    for dt in (0.0, -1.0, math.nan):
        budget.check(budget.isometric_steps(2.0, dt), "this run")
    assert np.isnan(budget.shortening_time_s(preset("edl"), -1.0, None))
