"""The paper's reproduction, end to end on a small --points setting, recomputed from closed forms."""

import csv
import io
import os

import numpy as np
import pytest

import hill_mj
from hill_mj import OutputError, reproduce
from hill_mj.physics import hill
from hill_mj.cli import main
from test_recording import read_scalars

FILES = {
    "fig2_force_velocity.png", "fig3_power_velocity.png", "fig4_isometric.png", "validation.md", "validation.csv",
    "runs.rrd", "soleus_force_velocity.csv", "edl_force_velocity.csv", "soleus_isometric.csv", "edl_isometric.csv",
    "holmes2006_isometric.csv", "shortening_runs.csv", "fig5_energetics.png", "energetics.csv",
}
POINTS = 5


def rows_of(out):
    with open(out / "validation.csv", newline="") as f:
        return {(r["quantity"], r["fiber"]): r for r in csv.DictReader(f)}


@pytest.fixture(scope="module")
def default_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("repro") / "results"
    stream = io.StringIO()
    result, files = reproduce.reproduce(out, points=POINTS, output=stream)
    return out, result, files, stream.getvalue()


def test_every_file_is_written_and_listed(default_run):
    out, _, files, printed = default_run
    assert {p.name for p in files} == FILES == set(reproduce.OUTPUT_FILES)
    assert set(os.listdir(out)) == FILES | {reproduce.MANIFEST}
    assert os.listdir(out.parent) == ["results"]  # no staging folder left behind
    assert set((out / reproduce.MANIFEST).read_text().splitlines()[1:]) == FILES
    for name in FILES:
        assert name in printed
    assert "soleus force–velocity (5 clamps)" in printed and "done in" in printed


def test_report_agrees_with_the_closed_forms(default_run):
    """Recompute the report's numbers from Hill's closed forms, independently of the simulation."""
    out, _, _, _ = default_run
    rows = rows_of(out)
    for fiber in ("soleus", "edl"):
        p = hill_mj.preset(fiber)
        val = lambda q: float(rows[(q, fiber)]["model_value"])  # noqa: E731
        assert val("Vmax (fitted hyperbola)") == pytest.approx(p.Vmax_L0_s, rel=1e-5)
        assert val("a/P0 (fitted hyperbola)") == pytest.approx(p.a_rel, rel=1e-5)
        assert val("b (fitted hyperbola)") == pytest.approx(p.b_L0_s, rel=1e-5)
        s = np.sqrt(1 + p.P0_mN_mm2 / p.a_mN_mm2)
        assert val("peak power") == pytest.approx(p.a_mN_mm2 * p.b_L0_s * (s - 1) ** 2 / 1.06, rel=1e-5)
        P95 = float(hill.steady_force(p, 0.95 * p.Vmax_L0_s))
        k = p.k_mW_g * 1.06
        expected_ratio = (k + p.b_L0_s * (p.P0_mN_mm2 - P95)) / k
        # The simulated isometric heat rate, read 2-3 s into the tetanus, still carries a·v_ce of the
        # last 0.1 % of the force rise (+1e-4 of k for soleus); hence 1e-3 rather than round-off.
        assert val("(heat rate + power) / isometric heat rate at 0.95 Vmax") == pytest.approx(expected_ratio, rel=1e-3)
        assert val("isometric heat rate") == pytest.approx(p.k_mW_g, rel=1e-3)
        assert val("time to 0.5 P0 (isometric)") == pytest.approx(
            float(hill.isometric_rise_time(p, 0.5 * p.P0_mN_mm2)), rel=1e-3)
    # The model and the data disagree on peak power and energy; the report says so.
    assert rows[("peak power", "soleus")]["verdict"] == "differs"
    assert rows[("(heat rate + power) / isometric heat rate at 0.95 Vmax", "edl")]["verdict"] == "differs"
    assert rows[("EDL/soleus ratio of isometric heat rate", "edl/soleus")]["verdict"] == "pass"


def test_holmes_table1(default_run):
    out, result, _, _ = default_run
    rows = rows_of(out)
    assert float(rows[("SE length at t = 5 s", "holmes2006")]["model_value"]) == pytest.approx(0.400, abs=5e-4)
    assert float(rows[("CE length at t = 5 s", "holmes2006")]["model_value"]) == pytest.approx(0.600, abs=5e-4)
    sd = 0.01 * hill_mj.HillParams.holmes2006().P0_mN_mm2
    for t, printed, noise_free in ((0.005, 8.93, 9.16), (5.0, 145.99, 144.90)):
        r = rows[(f"force at t = {t:g} s", "holmes2006")]
        model = float(r["model_value"])
        assert model == pytest.approx(noise_free, abs=0.005)
        assert abs(model - printed) <= 2 * sd and r["verdict"] == "pass"
    assert len(result.holmes) == 1001 and result.holmes.meta["integrator"] == "euler"


def test_recording_reads_back_to_the_csvs(default_run):
    out, _, _, _ = default_run
    series, names = read_scalars(out / "runs.rrd")
    for fiber in ("soleus", "edl"):
        with open(out / f"{fiber}_force_velocity.csv", newline="") as f:
            fv = np.array([[float(x) for x in r] for r in list(csv.reader(f))[1:]])
        np.testing.assert_allclose(series[f"/{fiber}/force_velocity/force"][1], fv[:, 2], rtol=1e-11)
        with open(out / f"{fiber}_isometric.csv", newline="") as f:
            iso = np.array([[float(x) for x in r] for r in list(csv.reader(f))[1:]])
        t, force = series[f"/{fiber}/isometric/force"]
        np.testing.assert_allclose(t, iso[:, 0], atol=1e-9)
        np.testing.assert_allclose(force, iso[:, 4], rtol=1e-11, atol=1e-12)
        np.testing.assert_allclose(series[f"/{fiber}/isometric/heat"][1], iso[:, 6], rtol=1e-11, atol=1e-12)
        assert len(series[f"/fig2/{fiber}/simulated"][1]) == POINTS
        assert f"/fig4/{fiber}/measured_heat_rate" in series
    assert "/holmes2006/isometric/force" in series


def test_a_changed_parameter_changes_the_report(default_run, tmp_path):
    out, result, _, _ = default_run
    changed, _ = reproduce.reproduce(tmp_path / "b", points=POINTS, overrides={"soleus": {"b": 0.5}}, quiet=True,
                                     record=False)
    rows = rows_of(tmp_path / "b")
    sol = changed.fibers["soleus"]
    assert sol.fit.b_L0_s == pytest.approx(0.5, rel=0.005)  # the fit recovers the input
    assert sol.fit.a_rel == pytest.approx(0.142, rel=0.005)
    vmax = rows[("Vmax (fitted hyperbola)", "soleus")]
    assert float(vmax["model_value"]) == pytest.approx(0.5 / 0.142, rel=0.005)
    assert vmax["verdict"] == "differs"  # Barclay's Vmax is still the reference
    assert float(rows[("peak power", "soleus")]["model_value"]) != pytest.approx(
        result.fibers["soleus"].peak_power_mW_g, rel=0.01)
    assert "b_L0_s changed from the preset" in (tmp_path / "b" / "validation.md").read_text()
    assert "runs.rrd" not in os.listdir(tmp_path / "b")
    # shortening_heat's coefficient is refitted to the changed soleus, which then keeps Barclay's ratio
    from hill_mj.physics import energetics

    c = energetics.barclay1993_shortening_heat("soleus", hill_mj.preset("soleus").replace(b=0.5)).coefficient_mN_mm2
    assert sol.energetics["shortening_heat"].heat_model == energetics.ShorteningHeat(c)
    assert float(sol.energetics["shortening_heat"].energy_rate_ratio[-1]) == pytest.approx(5.21, rel=1e-3)
    assert rows[("(heat rate + power) / isometric heat rate at 0.95 Vmax (shortening_heat)", "soleus")]["verdict"] == "pass"
    assert (f"(soleus {c:.3g} refitted to the changed parameters, EDL 13.8 mN/mm²)"
            in (tmp_path / "b" / "validation.md").read_text())


def test_quiet_prints_nothing(tmp_path):
    stream = io.StringIO()
    reproduce.reproduce(tmp_path / "q", points=3, output=stream, quiet=True, record=False)
    assert stream.getvalue() == ""


def test_missing_parent_directory(tmp_path):
    with pytest.raises(OutputError, match=r"directory '.*nope' does not exist"):
        reproduce.reproduce(tmp_path / "nope" / "out", points=3, quiet=True)
    assert os.listdir(tmp_path) == []


def test_read_only_directory(tmp_path, monkeypatch):
    out = tmp_path / "ro"
    out.mkdir()
    monkeypatch.setattr(os, "access", lambda path, mode: False)
    with pytest.raises(OutputError, match="is not writable"):
        reproduce.reproduce(out, points=3, quiet=True)
    assert os.listdir(out) == []


def test_a_failure_while_writing_leaves_the_directory_as_it_was(tmp_path, monkeypatch):
    from hill_mj.outputs import plots

    out = tmp_path / "out"
    out.mkdir()
    (out / "validation.md").write_text("an earlier report\n")

    def broken(*args, **kwargs):
        raise OSError("disk full")

    monkeypatch.setattr(plots, "figure3_power_velocity", broken)
    with pytest.raises(OSError, match="disk full"):
        reproduce.reproduce(out, points=3, quiet=True)
    assert os.listdir(out) == ["validation.md"]
    assert (out / "validation.md").read_text() == "an earlier report\n"
    assert os.listdir(tmp_path) == ["out"]  # the staging folder is gone


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--set", "soleus.zz=1"], "unknown Hill parameter 'zz'"),
        (["--set", "gastroc.b=1"], "unknown fibre(s) 'gastroc'"),
        (["--set", "b=1"], "is not FIBER.NAME=VALUE"),
        (["--points", "2"], "points = 2: must be an integer >= 3"),
        (["--dt", "-1"], "dt_s = -1.0 s"),
        (["--steady-rtol", "1"], "argument --steady-rtol: '1': must be a number in (0, 1)"),
    ],
)
def test_cli_bad_input(argv, message, tmp_path):
    err = io.StringIO()
    code = main(["reproduce", "--out", str(tmp_path / "x"), *argv], output=io.StringIO(), errors=err)
    assert code == 2 and message in err.getvalue()
    assert os.listdir(tmp_path) == []


def test_cli_reproduce(tmp_path):
    out = io.StringIO()
    code = main(["reproduce", "--out", str(tmp_path / "r"), "--points", "3", "--no-recording"], output=out,
                errors=io.StringIO())
    assert code == 0
    assert set(os.listdir(tmp_path / "r")) == FILES - {"runs.rrd"} | {reproduce.MANIFEST}
    assert "wrote 13 files" in out.getvalue()


def test_energetics_in_the_report(default_run):
    """Every heat model's peak efficiency and 0.95 Vmax energy ratio, recomputed from closed forms."""
    from hill_mj.physics import energetics

    out, result, _, _ = default_run
    rows = rows_of(out)
    for fiber in ("soleus", "edl"):
        p = hill_mj.preset(fiber)
        assert set(result.fibers[fiber].energetics) == set(reproduce.ENERGETICS_OPTIONS)
        for option in reproduce.ENERGETICS_OPTIONS:
            model = energetics.energetics_for(option, fiber)
            v = np.linspace(0, p.Vmax_L0_s, 200001)[1:-1]
            eff = energetics.mechanical_efficiency(model, p, v)
            row = rows[(f"peak mechanical efficiency ({option})", fiber)]
            assert float(row["model_value"]) == pytest.approx(eff.max(), rel=1e-3)
            assert float(row["reference_value"]) == {"soleus": 0.425, "edl": 0.333}[fiber]
            ratio = float(energetics.energy_rate_ratio(model, p, 0.95 * p.Vmax_L0_s))
            er = result.fibers[fiber].energetics[option]
            assert float(er.energy_rate_ratio[-1]) == pytest.approx(ratio, rel=1e-3)
    # The coefficient fitted to Barclay's ratios reproduces them; Hill's a·v does not.
    assert rows[("(heat rate + power) / isometric heat rate at 0.95 Vmax (shortening_heat)", "edl")]["verdict"] == "pass"
    assert rows[("(heat rate + power) / isometric heat rate at 0.95 Vmax", "edl")]["verdict"] == "differs"
    with open(out / "energetics.csv", newline="") as f:
        table = list(csv.DictReader(f))
    assert len(table) == 2 * 3 * POINTS and {r["energetics"] for r in table} == set(reproduce.ENERGETICS_OPTIONS)


# --- all or nothing: the output folder is swapped in whole (failure injection) ---------------------


def _snapshot(folder):
    return {name: (folder / name).read_bytes() for name in sorted(os.listdir(folder))}


def _dead_pid():
    pid = 999_999
    while hill_mj._io.pid_alive(pid):
        pid -= 1
    return pid


@pytest.fixture()
def earlier_run(default_run, tmp_path):
    """A copy of a complete earlier reproduction in tmp_path/results."""
    import shutil

    out = tmp_path / "results"
    shutil.copytree(default_run[0], out)
    return out


@pytest.mark.parametrize("failure", [KeyboardInterrupt, OSError(28, "No space left on device")])
def test_an_interrupted_run_leaves_the_earlier_results_intact(earlier_run, monkeypatch, failure):
    from hill_mj.outputs import report

    before = _snapshot(earlier_run)

    def fail(*args, **kwargs):  # the last table: everything else is written by then
        raise failure

    monkeypatch.setattr(report, "write_validation_md", fail)
    with pytest.raises(type(failure) if isinstance(failure, Exception) else failure):
        reproduce.reproduce(earlier_run, points=3, quiet=True, record=False)
    assert _snapshot(earlier_run) == before
    assert os.listdir(earlier_run.parent) == ["results"]


def test_a_failed_swap_puts_the_old_folder_back(earlier_run, monkeypatch):
    before = _snapshot(earlier_run)
    real_rename, calls = os.rename, []

    def rename(src, dst):  # the second rename of the swap (staging -> results) fails
        calls.append((src, dst))
        if len(calls) == 2:
            raise OSError(5, "Input/output error")
        real_rename(src, dst)

    monkeypatch.setattr(os, "rename", rename)
    with pytest.raises(OSError, match="Input/output"):
        reproduce.reproduce(earlier_run, points=3, quiet=True, record=False)
    assert _snapshot(earlier_run) == before
    assert os.listdir(earlier_run.parent) == ["results"]


def test_leftovers_of_killed_runs_are_recovered_and_removed(earlier_run):
    parent, dead = earlier_run.parent, _dead_pid()
    before = _snapshot(earlier_run)
    # Killed after setting the old folder aside, before the new one was in place; and a staging folder.
    os.rename(earlier_run, parent / f".results.old-{dead}-x1")
    (parent / f".results.staging-{dead}-y2").mkdir()
    (parent / f".results.staging-{dead}-y2" / "validation.md").write_text("half a report")
    reproduce._recover(earlier_run)
    assert os.listdir(parent) == ["results"] and _snapshot(earlier_run) == before
    # A staging folder of a process that still runs (ours) is left alone.
    alive = parent / f".results.staging-{os.getpid()}-z3"
    alive.mkdir()
    reproduce._recover(earlier_run)
    assert alive.exists()


def test_a_new_run_leaves_no_file_of_the_old_one(earlier_run):
    (earlier_run / "validation.md").write_text("an old report")
    reproduce.reproduce(earlier_run, points=3, quiet=True, record=False)
    assert "runs.rrd" not in os.listdir(earlier_run)  # the earlier recording is not mixed with the new files
    assert set(os.listdir(earlier_run)) == FILES - {"runs.rrd"} | {reproduce.MANIFEST}
    assert "an old report" not in (earlier_run / "validation.md").read_text()


def test_a_symlinked_output_folder_stays_a_link(earlier_run, tmp_path):
    link = tmp_path / "link"
    link.symlink_to(earlier_run)
    reproduce.reproduce(link, points=3, quiet=True, record=False)
    assert link.is_symlink() and link.resolve() == earlier_run.resolve()
    assert "runs.rrd" not in os.listdir(earlier_run)


@pytest.mark.parametrize(
    "out, message",
    [
        ("", "the output folder is empty"),
        (".", "it is the current folder"),
        ("..", "one of its parents"),
        ("{tmp}/file.txt", "it is a file, not a directory"),
        ("{tmp}/mine", "it holds files hill-mj reproduce did not write (notes.txt)"),
    ],
)
def test_output_folders_that_would_lose_a_users_files_are_refused(out, message, tmp_path, monkeypatch):
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    (tmp_path / "file.txt").write_text("mine")
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "notes.txt").write_text("mine")
    (tmp_path / "mine" / "validation.md").write_text("mine")
    before = sorted(os.listdir(tmp_path))
    with pytest.raises(OutputError) as info:
        reproduce.reproduce(out.replace("{tmp}", str(tmp_path)), points=3, quiet=True)
    assert message in str(info.value)
    assert sorted(os.listdir(tmp_path)) == before and (tmp_path / "mine" / "notes.txt").read_text() == "mine"
    assert os.listdir(work) == []


def test_an_input_inside_the_output_folder_is_refused(earlier_run):
    with pytest.raises(OutputError, match="is inside the output folder"):
        reproduce.reproduce(earlier_run, points=3, quiet=True, inputs=[earlier_run / "validation.csv"])


def test_cli_refuses_an_empty_out(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    err = io.StringIO()
    assert main(["reproduce", "--out", ""], output=io.StringIO(), errors=err) == 2
    assert "the output folder is empty" in err.getvalue() and os.listdir(tmp_path) == []


@pytest.mark.parametrize("kwargs, message", [
    ({"points": 100_000}, "this reproduction (100000 clamps per fibre) could take up to"),
    ({"dt_s": 1e-6}, "use fewer --points or a longer --dt; or pass --yes"),
])
def test_huge_reproductions_are_refused_before_they_start(kwargs, message, tmp_path):
    with pytest.raises(hill_mj.protocols.budget.RunTooLargeError) as info:
        reproduce.reproduce(tmp_path / "big", quiet=True, **{"points": 15, **kwargs})
    assert message in str(info.value)
    assert os.listdir(tmp_path) == []


def test_the_default_reproduction_is_within_the_limits():
    e = reproduce.estimate(reproduce.paper_params(), points=reproduce.DEFAULT_POINTS, dt_s=1e-3)
    assert e.memory_bytes < hill_mj.protocols.budget.MAX_MEMORY_BYTES and e.time_s < hill_mj.protocols.budget.MAX_TIME_S


def test_validation_md_is_the_same_on_another_day(default_run, tmp_path, monkeypatch):
    import datetime

    from hill_mj.outputs import report

    out, result, _, _ = default_run
    rows = report.validation_rows(result.fibers, result.holmes)

    class Tomorrow(datetime.date):
        @classmethod
        def today(cls):
            return cls(2031, 1, 2)

    monkeypatch.setattr(datetime, "date", Tomorrow)
    report.write_validation_md(result, rows, tmp_path / "tomorrow.md")
    assert (tmp_path / "tomorrow.md").read_bytes() == (out / "validation.md").read_bytes()
    report.write_validation_md(result, rows, tmp_path / "dated.md", date=Tomorrow.today())
    assert "on 2031-01-02 with hill_mj" in (tmp_path / "dated.md").read_text()
