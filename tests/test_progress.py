"""hill_mj.progress: in place on a terminal, throttled plain lines in a log, with the time left."""

import io

from hill_mj.progress import LOG_EVERY_S, Progress, format_duration


class Clock:
    def __init__(self):
        self.t = 0.0

    def __call__(self):
        return self.t


class Terminal(io.StringIO):
    def isatty(self):
        return True


def test_on_a_terminal_one_line_is_rewritten_with_the_time_left():
    stream, clock = Terminal(), Clock()
    p = Progress(stream, False, clock=clock)
    started = p.start("clamps")
    for i in range(4):
        p.update("clamps", i, 4)
        clock.t += 2.0  # 2 s per item
    p.done("clamps", started)
    text = stream.getvalue()
    assert "\rclamps: 2/4, about 6 s left" in text  # 1 item in 2 s, 3 to go
    assert "\rclamps: 4/4, about 2 s left" in text
    assert text.endswith("\rclamps: done in 8.0 s\033[K\n") and text.count("\n") == 1


def test_in_a_log_lines_are_plain_and_throttled():
    stream, clock = io.StringIO(), Clock()
    p = Progress(stream, False, clock=clock)
    started = p.start("clamps")
    for i in range(100):
        p.update("clamps", i, 100)
        clock.t += 0.5
    p.done("clamps", started)
    lines = stream.getvalue().splitlines()
    assert "\r" not in stream.getvalue() and "\033" not in stream.getvalue()
    assert lines[0] == "clamps …" and lines[-1] == "  clamps: done in 50.0 s"
    progress_lines = lines[1:-1]
    assert len(progress_lines) == int(50.0 / LOG_EVERY_S) - 1  # one per 5 s of a 50 s task
    assert progress_lines[0] == "  clamps: 11/100, about 45 s left"  # 10 items in 5 s


def test_quiet_writes_nothing():
    stream = Terminal()
    p = Progress(stream, True)
    p.update("x", 1, 2)
    p.done("x", p.start("x"))
    assert stream.getvalue() == ""


def test_durations_read_in_their_unit():
    assert [format_duration(s) for s in (42, 210, 7200)] == ["42 s", "3.5 min", "2.0 h"]


def test_advance_reports_the_simulated_time_and_what_is_left():
    stream, clock = io.StringIO(), Clock()
    p = Progress(stream, False, clock=clock)
    p.start("isometric")
    for t in range(1, 31):
        clock.t = 0.5 * t  # 2 simulated seconds per wall second
        p.advance("isometric", float(t), 30.0)
    lines = stream.getvalue().splitlines()[1:]
    assert lines == ["  isometric: 10 of 30 s simulated, about 10 s left",
                     "  isometric: 20 of 30 s simulated, about 5 s left",
                     "  isometric: 30 of 30 s simulated, about 0 s left"]


def test_a_long_single_run_shows_its_progress_in_plain_lines(monkeypatch):
    from hill_mj.protocols import budget
    from hill_mj import progress
    from hill_mj.cli import main

    monkeypatch.setattr(budget, "SECONDS_PER_STEP", 1.0)  # estimated as long: progress on
    monkeypatch.setattr(progress, "LOG_EVERY_S", 0.0)
    out = io.StringIO()
    assert main(["isometric", "--duration", "0.2", "--yes"], output=out, errors=io.StringIO()) == 0
    text = out.getvalue()
    # 200 steps at the patched 1 s each: the estimate is said before the run
    assert text.startswith("isometric (estimated 200 steps, about 0 MiB of memory and 3.3 min) …\n  isometric: ")
    assert "of 0.2 s simulated, about" in text
    assert "\r" not in text and "  isometric: done in" in text
