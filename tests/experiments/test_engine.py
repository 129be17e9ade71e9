"""The progress line of the engine's jobs (``compare``, ``sweep``, ``reproduce``), written
on a stream that is not a terminal: a line of its own per drawing."""

import io

from redres.experiments.progress import ClimbProgress, JobProgress, TraceProgress


def test_no_eta_before_the_first_run_is_done_then_one():
    stream = io.StringIO()
    progress = JobProgress("compare", stream, interval=0.0)
    progress(0, 3)
    progress(1, 3)
    progress(3, 3)
    progress(3, 3)  # after the end: nothing more
    first, second, last = stream.getvalue().splitlines()
    assert first.startswith("compare [") and "0/3 runs" in first
    assert "nan" not in first and "<?," in first  # no estimate yet
    assert "1/3 runs" in second
    minutes, seconds = second.split("<")[1].split(",")[0].split(":")
    assert int(minutes) >= 0 and 0 <= int(seconds) < 60  # an estimate, mm:ss
    assert "3/3 runs" in last and "<00:00," in last


def test_a_line_at_most_every_interval_on_a_pipe_and_the_last_when_closed():
    stream = io.StringIO()
    with TraceProgress("trace", stream, interval=3600.0) as progress:
        for t in (0.25, 0.5, 0.75):
            progress(t, 10.0)  # within the interval of the first line: not drawn
    lines = stream.getvalue().splitlines()
    assert len(lines) == 2, lines
    assert "\r" not in stream.getvalue()
    assert lines[0].startswith("trace [") and "t =     0.2 / 10.0 s" in lines[0]
    assert "t =     0.8 / 10.0 s" in lines[1]  # the last state, drawn when closed


def test_the_climb_counts_its_steps_and_shows_the_value():
    stream = io.StringIO()
    with ClimbProgress("eta0", stream, interval=0.0) as progress:
        progress(0, 0.02)
        progress(12, 0.0312345)
    lines = stream.getvalue().splitlines()
    assert lines[0].startswith("optimize eta0: 0 steps, eta0 = 0.02")
    assert lines[-1].startswith("optimize eta0: 12 steps, eta0 = 0.0312345")
