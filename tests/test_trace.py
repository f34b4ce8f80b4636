"""Traces and force–velocity tables: columns with units, CSVs written atomically."""

import csv
import os

import numpy as np
import pytest

import hill_mj
from hill_mj import OutputError
from hill_mj.physics import hill
from hill_mj.outputs.trace import FORCE_VELOCITY_COLUMNS, TRACE_COLUMNS


@pytest.fixture(scope="module")
def trace():
    return hill_mj.isovelocity(hill_mj.HillParams.soleus(), 0.5, duration_s=0.4)


def _read(path):
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    return rows[0], np.array(rows[1:], dtype=float)


def test_trace_csv_columns_and_values(trace, tmp_path):
    path = trace.to_csv(tmp_path / "t.csv")
    header, data = _read(path)
    assert tuple(header) == TRACE_COLUMNS
    assert data.shape == (len(trace), len(TRACE_COLUMNS))
    for j, name in enumerate(TRACE_COLUMNS):
        np.testing.assert_allclose(data[:, j], trace.column(name), rtol=1e-11, atol=1e-12, err_msg=name)
    # Consistency of the columns with each other and with the closed forms.
    L, lce, lse, P, v_ce = (data[:, TRACE_COLUMNS.index(c)] for c in TRACE_COLUMNS[1:6])
    np.testing.assert_allclose(lce + lse, L, rtol=1e-11)
    np.testing.assert_allclose(v_ce, hill.ce_velocity(trace.params, P), rtol=1e-9, atol=1e-9)


def test_power_is_force_times_shortening_velocity(trace):
    np.testing.assert_allclose(
        trace.power_mW_g, trace.force_mN_mm2 * trace.velocity_L0_s * 1000 / 1060, rtol=1e-14
    )
    # Work: -∫ P dL with P linear between samples (the trapezoid rule), in mJ/g.
    P, L = trace.force_mN_mm2, trace.length_L0
    steps = -0.5 * (P[1:] + P[:-1]) * np.diff(L)
    np.testing.assert_allclose(trace.work_mJ_g, np.concatenate([[0], np.cumsum(steps)]) * 1000 / 1060, rtol=1e-12,
                               atol=1e-15)
    assert trace.work_mJ_g[0] == 0 and trace.work_mJ_g[-1] > 0


@pytest.mark.parametrize("fiber", ["soleus", "edl"])
def test_work_over_closed_loops_matches_an_independent_solver(fiber):
    """Work at the MTU ends over 3 cycles of a 5 % sinusoid at 10 Hz (RK4, 1 ms) within 0.5 % of DOP853 on the
    same ODE (measured 0.1 %). The left Riemann sum of P·v, Trace.work_mJ_g before, is off by 14 % (EDL)
    and 68 % (soleus) of the last cycle: its bias ½ Σ ΔP ΔL does not cancel over a closed loop."""
    from test_workloop import reference

    p = hill_mj.preset(fiber)
    sim = hill_mj.Simulation(p, dt_s=1e-3, integrator="rk4")
    sim.run(hill_mj.Sinusoid(10.0, 0.05), 0.3)
    tr = sim.trace()
    net = reference(p, 10.0, 0.05, 3)[0]
    cycle_ends = [0, 100, 200, 300]
    work = np.diff(tr.work_mJ_g[cycle_ends]) * 1060 / 1000  # mN/mm²·L0
    np.testing.assert_allclose(work, net, rtol=5e-3)
    left = np.concatenate([[0], np.cumsum(tr.force_mN_mm2[:-1] * tr.velocity_L0_s[:-1] * np.diff(tr.time_s))])
    assert abs(np.diff(left[cycle_ends])[-1] / net[-1] - 1) > 0.1


def test_force_velocity_csv(tmp_path):
    p = hill_mj.HillParams.edl()
    curve = hill_mj.force_velocity(p, [0.5, 2.0])
    header, data = _read(curve.to_csv(tmp_path / "fv.csv"))
    assert tuple(header) == FORCE_VELOCITY_COLUMNS
    np.testing.assert_allclose(data[:, 0], [0.5, 2.0])
    np.testing.assert_allclose(data[:, 1], np.array([0.5, 2.0]) / p.Vmax_L0_s, rtol=1e-11)
    np.testing.assert_allclose(data[:, 2], hill.steady_force(p, [0.5, 2.0]), rtol=1e-6)
    np.testing.assert_allclose(data[:, 3], data[:, 2] / p.P0_mN_mm2, rtol=1e-11)
    np.testing.assert_allclose(data[:, 4], data[:, 2] * data[:, 0] * 1000 / 1060, rtol=1e-11)


def test_unknown_column(trace):
    with pytest.raises(KeyError, match="unknown trace column 'force'; columns are time_s"):
        trace.column("force")


def test_missing_directory_is_refused(trace, tmp_path):
    with pytest.raises(OutputError, match=r"directory '.*nope' does not exist"):
        trace.to_csv(tmp_path / "nope" / "t.csv")


def test_failed_write_leaves_nothing(trace, tmp_path, monkeypatch):
    target = tmp_path / "t.csv"
    target.write_text("previous contents\n")

    def broken_writerow(self, row):
        raise OSError("disk full")

    monkeypatch.setattr(csv, "writer", lambda f: type("W", (), {"writerow": broken_writerow})())
    with pytest.raises(OSError, match="disk full"):
        trace.to_csv(target)
    assert target.read_text() == "previous contents\n"
    assert os.listdir(tmp_path) == ["t.csv"]  # no temporary file left behind


def test_read_only_directory_is_refused(trace, tmp_path, monkeypatch):
    # Tests may run as root, who can write anywhere; stand in for a read-only directory.
    monkeypatch.setattr(os, "access", lambda path, mode: False)
    with pytest.raises(OutputError, match=r"directory '.*' is not writable"):
        trace.to_csv(tmp_path / "t.csv")
    assert os.listdir(tmp_path) == []


def test_a_directory_is_not_a_file(trace, tmp_path):
    with pytest.raises(OutputError, match="it is a directory"):
        trace.to_csv(tmp_path)
