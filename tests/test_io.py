"""hill_mj._io: outputs checked against each other and the inputs, written atomically, all or none."""

import errno
import os

import pytest

from hill_mj import _io
from hill_mj._io import OutputError, OutputPlan, atomic_open


def _dead_pid():
    pid = 999_999
    while _io.pid_alive(pid):
        pid -= 1
    return pid


@pytest.mark.parametrize("make_alias", [
    lambda d: d / "sub" / ".." / "in.csv",  # the same path, written differently
    lambda d: (d / "sym.csv").symlink_to(d / "in.csv") or d / "sym.csv",
    lambda d: os.link(d / "in.csv", d / "hard.csv") or d / "hard.csv",
])
def test_an_output_that_is_an_input_under_another_name_is_refused(make_alias, tmp_path):
    (tmp_path / "sub").mkdir()
    (tmp_path / "in.csv").write_text("data")
    alias = make_alias(tmp_path)
    plan = OutputPlan(inputs=[tmp_path / "in.csv"])
    with pytest.raises(OutputError, match="is the input file"):
        plan.add(alias, "CSV", suffixes=(".csv",))
    assert plan.add(alias, "CSV", allow_input=True) == alias  # an in-place rewrite, when asked for


def test_two_outputs_that_are_one_file_are_refused(tmp_path):
    (tmp_path / "x").mkdir()
    plan = OutputPlan()
    plan.add(tmp_path / "a.csv", "CSV")
    with pytest.raises(OutputError, match="the table and the CSV are the same file"):
        plan.add(tmp_path / "x" / ".." / "a.csv", "table")


def test_commit_writes_all_or_none(tmp_path):
    (tmp_path / "a.txt").write_text("old a")
    plan = OutputPlan()
    a, b = plan.add(tmp_path / "a.txt", "first"), plan.add(tmp_path / "b.txt", "second")
    with pytest.raises(OSError, match="disk full"):
        with plan.commit() as staged:
            staged(a).write_text("new a")
            raise OSError(errno.ENOSPC, "disk full")
    assert os.listdir(tmp_path) == ["a.txt"] and (tmp_path / "a.txt").read_text() == "old a"
    with plan.commit() as staged:
        staged(a).write_text("new a")
        staged(b).write_text("new b")
    assert sorted(os.listdir(tmp_path)) == ["a.txt", "b.txt"] and (tmp_path / "a.txt").read_text() == "new a"


def test_an_output_that_comes_out_empty_is_not_written(tmp_path):
    plan = OutputPlan()
    a = plan.add(tmp_path / "a.txt", "first")
    with pytest.raises(OutputError, match="came out empty"):
        with plan.commit() as staged:
            staged(a)
    assert os.listdir(tmp_path) == []


def test_an_interrupted_atomic_write_leaves_the_old_file(tmp_path):
    target = tmp_path / "t.csv"
    target.write_text("old")
    with pytest.raises(KeyboardInterrupt):
        with atomic_open(target) as f:
            f.write("half")
            raise KeyboardInterrupt
    assert os.listdir(tmp_path) == ["t.csv"] and target.read_text() == "old"


def test_temporary_files_of_killed_writers_are_removed(tmp_path):
    dead = tmp_path / f".t.csv.tmp{_dead_pid()}-abc.csv"
    alive = tmp_path / f".t.csv.tmp{os.getpid()}-def.csv"
    dead.write_text("left by a killed run")
    alive.write_text("being written")
    with atomic_open(tmp_path / "t.csv") as f:
        f.write("x")
    assert sorted(os.listdir(tmp_path)) == sorted([alive.name, "t.csv"])


@pytest.mark.parametrize("path, message", [
    ("", "the CSV path is empty"),
    ("{tmp}/missing/x.csv", "directory '{tmp}/missing' does not exist"),
    ("{tmp}/file/x.csv", "'{tmp}/file' is a file, not a directory"),
    ("{tmp}", "it is a directory"),
])
def test_unwritable_paths_are_named(path, message, tmp_path):
    (tmp_path / "file").write_text("")
    with pytest.raises(OutputError) as info:
        _io.check_writable(path.replace("{tmp}", str(tmp_path)), "CSV")
    assert message.replace("{tmp}", str(tmp_path)) in str(info.value)


def test_os_errors_read_as_one_line():
    assert _io.describe_os_error(OSError(errno.ENOSPC, "No space left", "/r/x.csv")) == \
        "no space left on the device (disk full): '/r/x.csv'"
    assert _io.describe_os_error(PermissionError(errno.EACCES, "Permission denied")) == "Permission denied"
