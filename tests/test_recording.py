"""rerun recordings: they verify, and read back to the numbers the Traces (and CSVs) hold."""

import os
import subprocess
import sys

import numpy as np
import pyarrow as pa
import pytest
from rerun.chunk import RrdReader

import hill_mj
from hill_mj.outputs.recording import FORCE_VELOCITY_SERIES, TRACE_SERIES, write_rrd


def read_scalars(path):
    """{entity path: (time or sequence index, values)} and {entity path: series name} from an .rrd."""
    series, names = {}, {}
    for chunk in RrdReader(str(path)).stream():
        batch = chunk.to_record_batch()
        columns = batch.schema.names
        if "Scalars:scalars" in columns:
            index_name = next(c for c in columns if c not in ("rerun.controls.RowId", "Scalars:scalars"))
            index = batch.column(index_name).cast(pa.int64()).to_pylist()
            if index_name == "time":
                index = [ns * 1e-9 for ns in index]
            values = [v[0] if len(v) == 1 else v for v in batch.column("Scalars:scalars").to_pylist()]
            old = series.get(chunk.entity_path, ([], []))
            series[chunk.entity_path] = (old[0] + index, old[1] + values)
        if "SeriesLines:names" in columns:
            names[chunk.entity_path] = tuple(batch.column("SeriesLines:names").to_pylist()[0])
    return {k: (np.array(t), np.array(v)) for k, (t, v) in series.items()}, names


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    p = hill_mj.HillParams.soleus()
    trace = hill_mj.isometric(p, duration_s=0.3, meta={"fiber": "soleus"})
    curve = hill_mj.force_velocity(p, [0.3, 1.2], meta={"fiber": "soleus"})
    path = write_rrd(tmp_path_factory.mktemp("rrd") / "runs.rrd", [trace, curve])
    return path, trace, curve


def test_recording_reads_back_to_the_trace(recorded):
    path, trace, _ = recorded
    series, names = read_scalars(path)
    for leaf, attributes, series_names, _ in TRACE_SERIES:
        entity = f"/soleus/isometric/{leaf}"
        t, values = series[entity]
        np.testing.assert_allclose(t, trace.time_s, atol=1e-9)  # rerun stores durations in ns
        expected = np.column_stack([getattr(trace, a) for a in attributes])
        np.testing.assert_array_equal(values.reshape(len(t), -1), expected)
        assert names[entity] == series_names and all("[" in n for n in series_names)  # units in every name


def test_force_velocity_table_and_runs_are_recorded(recorded):
    path, _, curve = recorded
    series, _ = read_scalars(path)
    for leaf, (attribute,), _, _ in FORCE_VELOCITY_SERIES:
        np.testing.assert_array_equal(series[f"/soleus/force_velocity/{leaf}"][1], getattr(curve, attribute))
    # The shared isometric hold is recorded once, each run from the moment it starts to shorten.
    first = curve.traces[0]
    t_hold, hold = series["/soleus/isovelocity/hold/force"]
    assert t_hold[-1] == pytest.approx(first.meta["hold_s"], abs=1e-9)
    np.testing.assert_array_equal(hold, first.force_mN_mm2[: len(hold)])
    for trace in curve.traces:
        v = trace.meta["velocity_L0_s"]
        t, force = series[f"/soleus/isovelocity/v{v:.4g}/force"]
        assert t[0] == pytest.approx(trace.meta["hold_s"], abs=1e-9) and t[-1] == pytest.approx(trace.time_s[-1])
        np.testing.assert_array_equal(force, trace.force_mN_mm2[-len(force):])
        np.testing.assert_array_equal(hold[-1], force[0])  # the run continues the hold


def test_rerun_verifies_the_file(recorded):
    result = subprocess.run([sys.executable, "-m", "rerun", "rrd", "verify", str(recorded[0])],
                            capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    assert "verified without error" in result.stdout + result.stderr


def test_failed_recording_leaves_nothing(tmp_path):
    trace = hill_mj.isometric(hill_mj.HillParams.soleus(), duration_s=0.01)
    broken = hill_mj.Trace(trace.params, trace.time_s[:-1], trace.length_L0, trace.ce_length_L0,
                           trace.force_mN_mm2, trace.velocity_L0_s, trace.heat_density)
    with pytest.raises(ValueError, match="same length"):
        write_rrd(tmp_path / "x.rrd", [broken])
    assert os.listdir(tmp_path) == []
