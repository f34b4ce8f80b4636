"""The command line, run in-process: outputs against the closed forms, and every bad input refused."""

import csv
import io
import os
import subprocess
import sys

import numpy as np
import pytest

import hill_mj
from hill_mj.physics import hill
from hill_mj.cli import main
from test_recording import read_scalars


def run(*argv):
    out, err = io.StringIO(), io.StringIO()
    code = main(list(argv), output=out, errors=err)
    return code, out.getvalue(), err.getvalue()


def read_csv(path):
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    return rows[0], np.array(rows[1:], dtype=float)


def test_isometric_csv_against_the_closed_form(tmp_path):
    # A parameter set no other test uses.
    code, out, err = run("isometric", "--fiber", "edl", "--set", "b=1.3", "--set", "a=45",
                         "--duration", "1.0", "--csv", str(tmp_path / "iso.csv"))
    assert code == 0, err
    p = hill_mj.HillParams.edl().replace(b=1.3, a=45.0)
    header, data = read_csv(tmp_path / "iso.csv")
    assert header[:5] == ["time_s", "length_L0", "ce_length_L0", "se_length_L0", "force_mN_mm2"]
    t, P = data[:, 0], data[:, 4]
    assert np.max(np.abs(P - hill.isometric_force(p, t))) / p.P0_mN_mm2 < 1e-5
    np.testing.assert_allclose(data[:, 1], 1.0)
    assert "time to 0.5 P0" in out and f"wrote {tmp_path / 'iso.csv'}" in out


def test_isovelocity_steady_force(tmp_path):
    code, out, err = run("isovelocity", "--fiber", "holmes2006", "--velocity", "0.77",
                         "--csv", str(tmp_path / "iv.csv"), "--quiet")
    assert code == 0, err
    assert out == ""
    p = hill_mj.HillParams.holmes2006()
    header, data = read_csv(tmp_path / "iv.csv")
    assert data[-1, header.index("force_mN_mm2")] == pytest.approx(float(hill.steady_force(p, 0.77)), rel=1e-6)
    assert data[-1, header.index("ce_velocity_L0_s")] == pytest.approx(0.77, rel=1e-6)


def test_force_velocity_list(tmp_path):
    code, out, err = run("force-velocity", "--fiber", "soleus", "--set", "P0=250", "--velocities", "0.1,0.45,1.7",
                         "--csv", str(tmp_path / "fv.csv"), "--dt", "0.0005", "--integrator", "euler")
    assert code == 0, err
    p = hill_mj.HillParams.soleus().replace(P0=250.0)
    header, data = read_csv(tmp_path / "fv.csv")
    assert header == ["velocity_L0_s", "velocity_rel", "force_mN_mm2", "force_rel", "power_mW_g"]
    np.testing.assert_allclose(data[:, 2], hill.steady_force(p, data[:, 0]), rtol=1e-6)
    np.testing.assert_allclose(data[:, 4], data[:, 2] * data[:, 0] / 1.06, rtol=1e-10)
    assert "closed form" in out


def test_force_velocity_points_and_recording(tmp_path):
    rrd = tmp_path / "fv.rrd"
    code, _, err = run("force-velocity", "--fiber", "edl", "--points", "4", "--csv", str(tmp_path / "fv.csv"),
                       "--rrd", str(rrd))
    assert code == 0, err
    _, data = read_csv(tmp_path / "fv.csv")
    np.testing.assert_allclose(data[:, 1], [0, 0.95 / 3, 2 * 0.95 / 3, 0.95], rtol=1e-10)
    series, _ = read_scalars(rrd)
    np.testing.assert_allclose(series["/edl/force_velocity/force"][1], data[:, 2], rtol=1e-11)
    assert sum(1 for e in series if e.startswith("/edl/isovelocity/v") and e.endswith("/force")) == 4


def test_fixed_duration_and_hold(tmp_path):
    code, out, err = run("isovelocity", "--velocity", "0.3", "--hold", "0.2", "--duration", "0.1",
                         "--csv", str(tmp_path / "x.csv"))
    assert code == 0, err
    _, data = read_csv(tmp_path / "x.csv")
    assert data[-1, 0] == pytest.approx(0.3, abs=1e-9) and data[-1, 1] == pytest.approx(0.97, abs=1e-9)
    assert "NOT steady" in out  # 0.1 s is not long enough, and the summary says so


BAD_INPUTS = [
    (["isometric", "--fiber", "gastroc"], "invalid choice: 'gastroc'"),
    (["isometric", "--set", "b=-1"], "b_L0_s = -1.0 L0/s is not allowed: it must be positive"),
    (["isometric", "--set", "zz=1"], "unknown Hill parameter 'zz'"),
    (["isometric", "--set", "b"], "'b' is not NAME=VALUE"),
    (["isometric", "--set", "b=fast"], "value 'fast' is not a number"),
    (["isometric", "--dt", "0"], "dt_s = 0.0 s: must be positive and finite"),
    (["isometric", "--dt", "nan"], "dt_s = nan s"),
    (["isometric", "--duration", "-2"], "duration_s = -2.0 s"),
    (["isometric", "--integrator", "verlet"], "invalid choice: 'verlet'"),
    (["isovelocity"], "the following arguments are required: --velocity"),
    (["isovelocity", "--velocity", "-0.5"], "velocity_L0_s = -0.5 L0/s: must be >= 0"),
    (["isovelocity", "--velocity", "1", "--duration", "5"], "would take the MTU to L = -4 L0"),
    (["force-velocity", "--points", "1"], "points = 1: must be an integer >= 2"),
    (["force-velocity", "--velocities", "a,b"], "is not a comma-separated list of numbers"),
    (["force-velocity", "--velocities", "1", "--points", "3"], "not allowed with argument"),
    (["isometric", "--csv", "/nonexistent-dir/x.csv"], "directory '/nonexistent-dir' does not exist"),
    (["isovelocity", "--velocity", "1", "--steady-rtol", "0"], "argument --steady-rtol: '0': must be a number in (0, 1)"),
    (["force-velocity", "--steady-rtol", "nan"], "argument --steady-rtol: 'nan': must be a number in (0, 1)"),
    (["force-velocity", "--steady-rtol", "tight"], "argument --steady-rtol: 'tight': must be a number in (0, 1)"),
    (["isovelocity", "--fiber", "edl", "--set", "alpha=344.4", "--velocity", "2.9", "--csv", "{tmp}/x.csv"],
     "the CE ran out of length: it shortened from 0.20"),
    (["isometric", "--fiber", "edl", "--set", "alpha=1e6", "--integrator", "euler", "--csv", "{tmp}/d.csv"],
     "diverged at t = "),
    ([], "the following arguments are required: command"),
]


@pytest.mark.parametrize("argv, message", BAD_INPUTS)
def test_bad_input_exit_code_2_and_nothing_written(argv, message, tmp_path):
    argv = [a.replace("{tmp}", str(tmp_path)) for a in argv]
    code, out, err = run(*argv, "--rrd", str(tmp_path / "r.rrd")) if argv else run()
    assert code == 2
    assert message in err
    assert os.listdir(tmp_path) == []


def test_console_entry_point(tmp_path):
    result = subprocess.run([sys.executable, "-m", "hill_mj", "isometric", "--duration", "0.05", "--quiet",
                             "--csv", str(tmp_path / "x.csv")], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    assert (tmp_path / "x.csv").exists()
    result = subprocess.run([sys.executable, "-m", "hill_mj", "isovelocity", "--velocity", "-1"],
                            capture_output=True, text=True)
    assert result.returncode == 2 and "must be >= 0" in result.stderr and result.stdout == ""


def _data_file(path, params, velocities, noise_sd, seed=5, with_sd=True):
    rng = np.random.default_rng(seed)
    P = hill.steady_force(params, velocities) + rng.normal(0, noise_sd, len(velocities))
    with open(path, "w") as f:
        f.write("velocity_L0_s,force_mN_mm2" + (",force_sd" if with_sd else "") + "\n")
        for v, p in zip(velocities, P):
            f.write(f"{v},{p}" + (f",{noise_sd}" if with_sd else "") + "\n")
    return path


def test_fit_command_and_its_parameter_file_everywhere(tmp_path):
    p = hill_mj.HillParams.edl().replace(b=1.5, a=50.0)
    data = _data_file(tmp_path / "data.csv", p, np.linspace(0, 0.9, 10) * p.Vmax_L0_s, 1.0)
    code, out, err = run("fit", str(data), "--like", "edl", "--params-out", str(tmp_path / "fit.json"),
                         "--plot", str(tmp_path / "fit.png"))
    assert code == 0, err
    assert "weighted by 1/force_sd²" in out and "95 % confidence interval" in out
    values = {line.split()[0]: [float(x) for x in line.replace("[", " ").replace("]", " ").replace(",", " ").split()[1:5]]
              for line in out.splitlines() if line.split() and line.split()[0] in ("P0", "a", "b", "Vmax")}
    for name, true in (("P0", p.P0_mN_mm2), ("a", p.a_mN_mm2), ("b", p.b_L0_s), ("Vmax", p.Vmax_L0_s)):
        value, se, lo, hi = values[name]
        assert lo <= true <= hi and se > 0
    assert (tmp_path / "fit.png").stat().st_size > 10000
    fitted = hill_mj.physics.params.load_params(tmp_path / "fit.json")
    # Every other command takes the file.
    code, out, err = run("isovelocity", "--params", str(tmp_path / "fit.json"), "--velocity", "1.0", "--quiet",
                         "--csv", str(tmp_path / "iv.csv"))
    assert code == 0, err
    _, iv = read_csv(tmp_path / "iv.csv")
    assert iv[-1, 4] == pytest.approx(float(hill.steady_force(fitted, 1.0)), rel=1e-6)
    assert run("isometric", "--params", str(tmp_path / "fit.json"), "--duration", "0.1", "--quiet")[0] == 0
    assert run("force-velocity", "--params", str(tmp_path / "fit.json"), "--velocities", "0.5,2", "--quiet")[0] == 0
    code, _, err = run("reproduce", "--out", str(tmp_path / "rep"), "--points", "3", "--no-recording", "--quiet",
                       "--params", f"edl={tmp_path / 'fit.json'}")
    assert code == 0, err
    assert "fit.json" not in (tmp_path / "rep" / "validation.md").read_text()  # but the parameters are:
    assert f"{fitted.P0_mN_mm2:.5g}" in (tmp_path / "rep" / "validation.md").read_text()


FIT_BAD = [
    ("velocity_L0_s,force_mN_mm2\n0,100\n0.5,-30\n1,20\n", "force_mN_mm2 = -30.0 at point 2 is negative beyond noise"),
    ("velocity_L0_s,force_mN_mm2\n0,100\n0.5,100\n1,100\n1.5,100\n", "do not change with velocity (flat: all equal)"),
    ("velocity_L0_s,force_mN_mm2\n0,100\n0.5,101\n1,99.5\n1.5,100.3\n2,99.2\n", "do not change with velocity (flat): neither"),
    ("velocity_L0_s,force_mN_mm2\n0,100\n0.5,110\n1,120\n1.5,130\n", "rise with velocity"),
    ("velocity_L0_s,force_mN_mm2,force_sd\n0,100,1\n0.5,85,1\n1,70,1\n1.5,55,1\n", "lie on a straight line"),
    ("velocity_L0_s,force_mN_mm2\n0,100\n0.5,97.2\n1,88.9\n1.5,75\n2,55.6\n2.5,30.6\n", "bend downward (concave)"),
    ("velocity_L0_s,force_mN_mm2\n0,100\n0.5,nan\n1,20\n", "force_mN_mm2 is not a finite number at point 2"),
    ("velocity_L0_s,force_mN_mm2\n0,100\n1,20\n", "need at least 3 distinct velocities"),
    ("velocity_L0_s,force_mN_mm2\n0.8,60\n0.9,50\n1,40\n", "no point near isometric"),
    ("speed,force\n0,100\n", "missing column(s) velocity_L0_s, force_mN_mm2"),
]


@pytest.mark.parametrize("text, message", FIT_BAD)
def test_fit_refuses_bad_data(text, message, tmp_path):
    data = tmp_path / "d.csv"
    data.write_text(text)
    code, _, err = run("fit", str(data), "--params-out", str(tmp_path / "p.json"))
    assert code == 2 and message in err
    assert os.listdir(tmp_path) == ["d.csv"]


def test_fit_intervals_zeros_negative_noise_and_a_byte_order_mark(tmp_path):
    import json

    p = hill_mj.HillParams.soleus()
    v = np.linspace(0, 1.0, 9) * p.Vmax_L0_s
    P = hill.steady_force(p, v) + np.random.default_rng(3).normal(0, 2.0, v.size)
    P[-1] = -1.5  # noise around the zero force at Vmax: fitted
    rows = [f"{x:.17g},{y:.17g},2.0" for x, y in zip(v, P)] + [f"{1.2 * p.Vmax_L0_s:.17g},0,2.0"]  # slack: left out
    data = tmp_path / "excel.csv"
    data.write_bytes(("velocity_L0_s,force_mN_mm2,force_sd\r\n" + "\r\n".join(rows) + "\r\n").encode("utf-8-sig"))
    code, out, err = run("fit", str(data), "--params-out", str(tmp_path / "fit.json"))
    assert code == 0, err
    assert "9 points (weighted by 1/force_sd²; 1 with force exactly 0 left out), 6 degrees of freedom" in out
    assert "95 % confidence intervals: value ± SE × normal quantile 1.96 (force_sd known)" in out
    assert "warning: left out 1 point(s) with a force of exactly 0 (at v = 2.87324 L0/s)" in err
    extra = json.loads((tmp_path / "fit.json").read_text())["extra"]
    assert extra["left_out_velocity_L0_s"] == [1.2 * p.Vmax_L0_s] and extra["points"] == 9
    lo, hi = extra["fit"]["P0"]["ci95"]
    assert (hi - lo) / 2 == pytest.approx(1.959964 * extra["fit"]["P0"]["se"], rel=1e-6)
    # Without SDs: Student's t with n - 3 degrees of freedom; 3 points: no interval, JSON null (not Infinity).
    data.write_text("velocity_L0_s,force_mN_mm2\n0,100\n0.5,50\n1,30\n")
    code, out, err = run("fit", str(data), "--params-out", str(tmp_path / "three.json"))
    assert code == 0 and err == "", err
    assert "value ± SE × none (3 points without force_sd" in out
    assert json.loads((tmp_path / "three.json").read_text())["extra"]["fit"]["b"]["ci95"] == [None, None]


def test_missing_parameter_file(tmp_path):
    code, _, err = run("isometric", "--params", str(tmp_path / "x.json"))
    assert code == 2 and "cannot read the parameter file" in err


def test_shortening_heat_is_refitted_to_parameters_changed_by_set(tmp_path):
    """--energetics shortening_heat fits its coefficient to Barclay's 0.95 Vmax energy ratio; after
    --set changes the fibre it is refitted to the changed constants (and says so), so the run still
    gives Barclay's ratio 5.21: measured here from the CSV's heat and power at 0.95 Vmax."""
    p = hill_mj.HillParams.soleus().replace(b=0.4)
    v = 0.95 * p.Vmax_L0_s
    code, out, err = run("isovelocity", "--fiber", "soleus", "--energetics", "shortening_heat", "--set", "b=0.4",
                         "--velocity", repr(v), "--csv", str(tmp_path / "iv.csv"))
    assert code == 0, err
    c = hill_mj.physics.energetics.barclay1993_shortening_heat("soleus", p).coefficient_mN_mm2
    assert f"note: shortening_heat: the coefficient is refitted to these soleus parameters" in out
    assert f"c = {c:.4g} mN/mm² (the soleus preset's: 51.1)" in out
    header, data = read_csv(tmp_path / "iv.csv")
    t, heat, power = data[:, 0], data[:, header.index("heat_mJ_g")], data[:, header.index("power_mW_g")]
    end = t > t[-1] - 0.05
    assert (np.polyfit(t[end], heat[end], 1)[0] + power[-1]) / p.k_mW_g == pytest.approx(5.21, rel=1e-5)
    # the preset's own coefficient would not: its ratio at this fibre's 0.95 Vmax is another
    preset_c = hill_mj.physics.energetics.barclay1993_shortening_heat("soleus")
    assert abs(float(hill_mj.physics.energetics.energy_rate_ratio(preset_c, p, v)) - 5.21) > 0.3
    code, out, err = run("isovelocity", "--fiber", "soleus", "--energetics", "shortening_heat", "--velocity", "0.5",
                         "--duration", "0.01")
    assert code == 0 and "refitted" not in out, err


def test_shortening_heat_that_cannot_be_fitted_is_refused():
    code, out, err = run("isovelocity", "--fiber", "edl", "--energetics", "shortening_heat", "--set", "k=10",
                         "--velocity", "1", "--duration", "0.01")
    assert code == 2 and out == ""
    assert "shortening_heat for edl: with these parameters" in err and "c would be -1.075 mN/mm²" in err
    assert "Traceback" not in err


def test_force_velocity_of_a_curved_fast_fibre(tmp_path):
    # a/P0 = 0.45 for EDL: the CE has less length than the force needs to settle from the plateau at
    # 0.42-0.63 Vmax; those clamps settle on a second attempt (the table says so).
    code, out, err = run("force-velocity", "--fiber", "edl", "--set", "a=77.5", "--points", "10",
                         "--csv", str(tmp_path / "fv.csv"))
    assert code == 0, err
    p = hill_mj.HillParams.edl().replace(a=77.5)
    header, data = read_csv(tmp_path / "fv.csv")
    assert header == ["velocity_L0_s", "velocity_rel", "force_mN_mm2", "force_rel", "power_mW_g"]
    np.testing.assert_allclose(data[:, 2], hill.steady_force(p, data[:, 0]), rtol=1e-7)
    assert " NO" not in out and "NOT steady" not in out


def test_a_fixed_duration_too_short_is_marked_not_steady_everywhere(tmp_path):
    csv_path, rrd = tmp_path / "x.csv", tmp_path / "x.rrd"
    code, out, err = run("force-velocity", "--velocities", "1", "--duration", "0.01", "--csv", str(csv_path),
                         "--rrd", str(rrd))
    assert code == 0, err
    header, data = read_csv(csv_path)
    assert header[-1] == "steady" and data[0, -1] == 0.0
    assert data[0, 2] > 5 * float(hill.steady_force(hill_mj.HillParams.soleus(), 1.0))  # 203 mN/mm², not 33.6
    row = next(line for line in out.splitlines() if line.split() and line.split()[0] == "1")
    assert row.split()[-1] == "NO" and "1 of 1 forces are NOT steady" in out
    assert "not steady after --duration 0.01 s" in err
    series, _ = read_scalars(rrd)
    assert series["/soleus/force_velocity/steady"][1] == [0.0]


def test_steady_rtol_option(tmp_path):
    # The soft-SE muscle refused above settles within a looser tolerance, and says which it used.
    code, out, err = run("isovelocity", "--fiber", "edl", "--set", "alpha=344.4", "--velocity", "2.9",
                         "--steady-rtol", "0.02", "--csv", str(tmp_path / "x.csv"))
    assert code == 0, err
    assert "force steady" in out and "steady_rtol 0.02" in out and "on a second attempt" in out
    header, data = read_csv(tmp_path / "x.csv")
    p = hill_mj.HillParams.edl().replace(alpha=344.4)
    assert data[-1, header.index("force_mN_mm2")] == pytest.approx(float(hill.steady_force(p, 2.9)), rel=0.02)


def test_reproduce_with_a_fitted_b_three_times_edls(tmp_path):
    # With 3 points the middle clamp, 0.485 Vmax = 4.28 L0/s, is the one that ran out of length.
    code, out, err = run("reproduce", "--out", str(tmp_path / "r"), "--points", "3", "--no-recording", "--quiet",
                         "--set", "edl.b=3")
    assert code == 0, err
    _, data = read_csv(tmp_path / "r" / "edl_force_velocity.csv")
    p = hill_mj.HillParams.edl().replace(b=3.0)
    np.testing.assert_allclose(data[:, 2], hill.steady_force(p, data[:, 0]), rtol=1e-7)


# --- never over an input or another output; all or none; clean failures ----------------------------


def _fit_data(tmp_path):
    p = hill_mj.HillParams.edl()
    return _data_file(tmp_path / "data.csv", p, np.linspace(0, 0.9, 8) * p.Vmax_L0_s, 1.0)


def _listing(folder):
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


OVERWRITES = [
    (["fit", "{tmp}/data.csv", "--params-out", "{tmp}/data.csv"],
     "the parameter file '{tmp}/data.csv' is the input file"),
    (["fit", "{tmp}/data.csv", "--params-out", "{tmp}/link.json"], "is the input file"),  # a symlink to data.csv
    (["fit", "{tmp}/data.csv", "--params-out", "{tmp}/hard.json"], "is the input file"),  # a hard link to it
    (["fit", "{tmp}/data.csv", "--plot", "{tmp}/p.xyz"], "must end in '.png' or '.pdf' or '.svg'"),
    (["fit", "{tmp}/data.csv", "--params-out", "{tmp}/fit.txt"], "must end in '.json' (the format written)"),
    (["fit", "{tmp}/data.csv", "--params-out", "{tmp}/out.json", "--plot", "{tmp}/out.json"],
     "the figure and the parameter file are the same file"),
    (["convert", "{tmp}/arm.xml", "{tmp}/arm.xml"], "is the input file"),
    (["convert", "{tmp}/arm.xml", "{tmp}/./arm.xml"], "is the input file"),
    (["convert", "{tmp}/arm.xml", "{tmp}/out.mjb"], "must end in '.xml'"),
    (["convert", "{tmp}/arm.xml"], "give the output file OUT.xml, or --in-place"),
    (["isometric", "--csv", "{tmp}/x.csv", "--rrd", "{tmp}/x.csv"], "the rerun recording and the CSV are the same file"),
    (["isometric", "--csv", "{tmp}/x.rrd"], "must end in '.csv'"),
    (["isometric", "--rrd", "{tmp}/x.csv"], "must end in '.rrd'"),
    (["isometric", "--csv", ""], "the CSV path is empty"),
    (["isometric", "--csv", "{tmp}/data.csv/x.csv"], "'{tmp}/data.csv' is a file, not a directory"),
    (["isometric", "--csv", "{tmp}"], "it is a directory"),
    (["isovelocity", "--velocity", "1", "--params", "{tmp}/p.json", "--csv", "{tmp}/p.json"], "is the input file"),
    (["isometric", "--params", "{tmp}/p.csv", "--csv", "{tmp}/p.csv"], "is the input file"),
    (["isometric", "--csv", "{tmp}/readonly.csv"], "the file is read-only"),
    (["convert", "{tmp}/model.xml", "{tmp}/parts.xml"], "is the input file '{tmp}/parts.xml'"),  # <include>d
    (["convert", "{tmp}/model.xml", "{tmp}/parts.xml", "--in-place"], "is the input file '{tmp}/parts.xml'"),
    (["convert", "{tmp}/model.xml", "{tmp}/assets/shape.xml"], "is the input file"),  # a mesh file, in meshdir
]


@pytest.mark.parametrize("argv, message", OVERWRITES)
def test_no_output_overwrites_an_input_or_another_output(argv, message, tmp_path):
    data = _fit_data(tmp_path)
    (tmp_path / "link.json").symlink_to(data)
    os.link(data, tmp_path / "hard.json")
    (tmp_path / "arm.xml").write_text("<mujoco/>")
    (tmp_path / "p.json").write_text("{}")
    (tmp_path / "p.csv").write_text("{}")
    (tmp_path / "readonly.csv").write_text("keep")
    os.chmod(tmp_path / "readonly.csv", 0o444)
    (tmp_path / "model.xml").write_text('<mujoco><compiler meshdir="assets"/><include file="parts.xml"/>'
                                        '<asset><mesh file="shape.xml"/></asset></mujoco>')
    (tmp_path / "parts.xml").write_text("<mujoco/>")
    (tmp_path / "assets").mkdir()
    (tmp_path / "assets" / "shape.xml").write_text("not really a mesh")
    before = _listing(tmp_path)
    code, out, err = run(*[a.replace("{tmp}", str(tmp_path)) for a in argv])
    assert code == 2, err
    assert message.replace("{tmp}", str(tmp_path)) in err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert _listing(tmp_path) == before


def test_convert_in_place(tmp_path):
    from test_convert import ARM

    source = tmp_path / "arm.xml"
    source.write_text(ARM.replace('<muscle name="on_joint" joint="elbow" force="50" lengthrange="-1 1"/>', ""))
    code, out, err = run("convert", str(source), "--in-place", "--only", "biceps,triceps", "--quiet")
    assert code == 0, err
    assert os.listdir(tmp_path) == ["arm.xml"]
    model = hill_mj.load(source, install=False)
    assert [mu.name for mu in hill_mj.muscles(model)] == ["biceps", "triceps"]


def test_a_symlinked_output_is_written_through_the_link(tmp_path):
    target = tmp_path / "real.csv"
    target.write_text("old")
    (tmp_path / "link.csv").symlink_to(target)
    assert run("isometric", "--duration", "0.05", "--quiet", "--csv", str(tmp_path / "link.csv"))[0] == 0
    assert (tmp_path / "link.csv").is_symlink() and target.read_text().startswith("time_s,")


@pytest.mark.parametrize("where", ["fsync", "replace"])
def test_a_full_disk_gives_one_line_and_leaves_nothing(where, tmp_path, monkeypatch):
    import errno

    def full(*args, **kwargs):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(os, where, full)
    code, out, err = run("isometric", "--duration", "0.05", "--quiet", "--csv", str(tmp_path / "x.csv"),
                         "--rrd", str(tmp_path / "x.rrd"))
    assert code == 2
    assert err == "hill-mj isometric: error: no space left on the device (disk full); no output was written or changed\n"
    assert os.listdir(tmp_path) == []  # no output, no temporary file


def test_outputs_appear_all_or_none(tmp_path, monkeypatch):
    from hill_mj.outputs import recording

    (tmp_path / "x.csv").write_text("an earlier result\n")

    def broken(*args, **kwargs):
        raise OSError(5, "Input/output error", str(tmp_path / "x.rrd"))

    monkeypatch.setattr(recording, "write_rrd", broken)
    code, out, err = run("isometric", "--duration", "0.05", "--quiet", "--csv", str(tmp_path / "x.csv"),
                         "--rrd", str(tmp_path / "x.rrd"))
    assert code == 2 and "Input/output error" in err and "x.rrd" in err
    assert os.listdir(tmp_path) == ["x.csv"] and (tmp_path / "x.csv").read_text() == "an earlier result\n"


@pytest.mark.parametrize("failure, code, message", [
    (KeyboardInterrupt(), 130, "hill-mj isometric: interrupted; no output was written or changed"),
    (MemoryError(), 2, "hill-mj isometric: error: out of memory"),
    (PermissionError(13, "Permission denied", "/somewhere/x.csv"), 2,
     "hill-mj isometric: error: Permission denied: '/somewhere/x.csv'"),
    (ZeroDivisionError("float division by zero"), 2,
     "hill-mj isometric: internal error: ZeroDivisionError: float division by zero (a bug in hill_mj"),
])
def test_every_failure_is_one_line_and_leaves_nothing(failure, code, message, tmp_path, monkeypatch):
    from hill_mj.protocols import rig as protocols

    def fail(*args, **kwargs):
        raise failure

    monkeypatch.setattr(protocols, "isometric", fail)
    got, out, err = run("isometric", "--csv", str(tmp_path / "x.csv"))
    assert got == code
    assert message in err and len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert os.listdir(tmp_path) == []


@pytest.mark.parametrize("sig, code", [("SIGINT", 130), ("SIGTERM", 143)])
def test_a_killed_run_exits_cleanly_and_leaves_nothing(sig, code, tmp_path):
    import signal
    import time

    # 300 simulated seconds (about 15 s of work): long enough to be running when the signal comes.
    proc = subprocess.Popen([sys.executable, "-m", "hill_mj", "isometric", "--duration", "300", "--quiet",
                             "--csv", str(tmp_path / "x.csv"), "--rrd", str(tmp_path / "x.rrd")],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            # as at a terminal: a shell's background job would start with SIGINT ignored
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    deadline = time.monotonic() + 60
    while "hill_mj.protocols.rig" not in _loaded_modules(proc) and time.monotonic() < deadline:
        time.sleep(0.2)  # until it simulates (imports done)
    time.sleep(0.5)
    proc.send_signal(getattr(signal, sig))
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == code, err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert "no output was written or changed" in err
    assert os.listdir(tmp_path) == []


def _loaded_modules(proc):
    """Whether the child has got as far as the simulation: its open files include the C kernel or MuJoCo."""
    try:
        maps = open(f"/proc/{proc.pid}/maps").read()
    except OSError:
        return ""
    return "hill_mj.protocols.rig" if "libmujoco" in maps else ""


HUGE = [
    (["isometric", "--duration", "1e6"], "this isometric run could take up to 1e+09 steps"),
    (["isometric", "--dt", "1e-7"], "this isometric run could take up to 2e+07 steps"),
    (["isovelocity", "--velocity", "1", "--dt", "1e-8"], "this isovelocity run could take up to"),
    (["force-velocity", "--points", "1000000"], "force-velocity at 1000000 velocities could take up to"),
    (["force-velocity", "--velocities", "1,2", "--duration", "0.3", "--dt", "1e-8"], "use fewer velocities"),
    (["reproduce", "--out", "{tmp}/r", "--points", "100000"], "this reproduction (100000 clamps per fibre)"),
]


@pytest.mark.parametrize("argv, message", HUGE)
def test_huge_runs_are_refused_before_they_start(argv, message, tmp_path):
    code, out, err = run(*[a.replace("{tmp}", str(tmp_path)) for a in argv], "--csv" if argv[0] != "reproduce"
                         else "--quiet", *([str(tmp_path / "x.csv")] if argv[0] != "reproduce" else []))
    assert code == 2 and message in err and "or pass --yes to run it anyway" in err
    assert os.listdir(tmp_path) == []


def test_progress_of_a_piped_run_has_no_carriage_returns():
    code, out, err = run("force-velocity", "--velocities", "0.5,1,1.5")
    assert code == 0, err
    assert "\r" not in out and "\033" not in out
    assert "force-velocity (3 clamps) …\n" in out and "force-velocity (3 clamps): done in" in out


def test_import_of_the_cli_loads_no_heavy_library():
    code = ("import sys, hill_mj.cli; heavy = [m for m in ('mujoco', 'scipy', 'matplotlib', 'rerun') "
            "if m in sys.modules]; print(heavy)")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert result.stdout.strip() == "[]"
    result = subprocess.run([sys.executable, "-m", "hill_mj", "--help"], capture_output=True, text=True)
    assert result.returncode == 0 and "reproduce" in result.stdout


def test_the_plugin_is_registered_when_mujoco_is_imported_after_hill_mj(tmp_path):
    # A Hill model carries hill_mj's plugin marker: plain MuJoCo loads it once hill_mj is imported,
    # whether before or after mujoco.
    spec = conftest_slider_with_muscle()
    hill_mj.save(spec, tmp_path / "m.xml")
    for order in ("import hill_mj, mujoco", "import mujoco, hill_mj"):
        code = f"{order}; m = mujoco.MjModel.from_xml_path({str(tmp_path / 'm.xml')!r}); print(m.nplugin)"
        result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
        assert result.returncode == 0 and result.stdout.strip() == "1", result.stderr


def conftest_slider_with_muscle():
    from conftest import slider_spec

    spec = slider_spec(1)
    hill_mj.add_muscle(spec, hill_mj.HillParams.soleus(), name="m", tendon="mtu0")
    return spec


def test_a_named_pipe_or_dev_stdout_is_written_directly(tmp_path):
    import threading

    fifo = tmp_path / "pipe.csv"
    os.mkfifo(fifo)
    received = []
    reader = threading.Thread(target=lambda: received.append(open(fifo).read()))
    reader.start()
    assert run("isometric", "--duration", "0.003", "--quiet", "--csv", str(fifo))[0] == 0
    reader.join(timeout=30)
    assert received[0].startswith("time_s,length_L0,") and len(received[0].splitlines()) == 5
    assert sorted(os.listdir(tmp_path)) == ["pipe.csv"]  # no temporary file beside it
    result = subprocess.run([sys.executable, "-m", "hill_mj", "isometric", "--duration", "0.003", "--quiet",
                             "--csv", "/dev/stdout"], capture_output=True, text=True)
    assert result.returncode == 0 and result.stdout.startswith("time_s,"), result.stderr


def test_a_closed_output_stream_is_one_line():
    result = subprocess.run(f"{sys.executable} -m hill_mj force-velocity --velocities 0.5,1 | head -c 1",
                            shell=True, capture_output=True, text=True)
    assert "the output stream was closed (broken pipe)" in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1 and "Traceback" not in result.stderr
