"""``python -m omnitrack batch``: one run per row of a CSV file, the same numbers as ``simulate``."""
from __future__ import annotations

import csv
import os

import numpy as np
import pytest

import omnitrack
import omnitrack.simulation
from omnitrack.cli import main

# Three starts of the bounded controller (4.5): (4.6), on the reference, and at rest off it.
STATES = [(101, -98, -2.21, 25, -15, 20), (21, 2, 0.785, 0, 30, 10), (50, 50, 0, 0, 0, 0)]
COLUMNS = ["q1", "q2", "q3", "dq1", "dq2", "dq3"]
OUT = ["q1_initial", "q2_initial", "q3_initial", "dq1_initial", "dq2_initial", "dq3_initial", "isi",
       "rmse_e", "rmse_de", "isi_feedforward", "isi_stabilizing", "t_settle", "status", "message"]
INDICES = ["isi", "rmse_e", "rmse_de", "isi_feedforward", "isi_stabilizing"]
BOUNDED = ["--controller", "bounded", "--gamma", "32,32,1.5", "--t-final", "5"]


def write_states(path, rows=STATES, header=COLUMNS):
    with open(path, "w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(header)
        writer.writerows(rows)
    return str(path)


def read_out(path):
    with open(path, newline="") as handle:
        rows = list(csv.reader(handle))
    return rows[0], [dict(zip(rows[0], row)) for row in rows[1:]]


@pytest.fixture
def files(tmp_path):
    return write_states(tmp_path / "states.csv"), str(tmp_path / "out.csv")


def run(capsys, args):
    code = main(args)
    out, err = capsys.readouterr()
    assert "Traceback" not in out + err
    return code, out, err


def batch_args(files, *extra, options=BOUNDED):
    states, out = files
    return ["batch", *options, "--initial-states", states, "--out", out, *extra]


def api_batch(states, t_final=5.0, controller=None, **keywords):
    states = np.array(states, dtype=float)
    controller = controller or omnitrack.BoundedController((32, 32, 1.5))
    return omnitrack.simulate(controller, states[:, :3], states[:, 3:], t_final, on_failure="record", **keywords)


def assert_rows_equal(rows, batch):
    assert len(rows) == len(batch)
    for k, row in enumerate(rows):
        assert [float(row[c]) for c in OUT[:6]] == batch.q_initial[k].tolist() + batch.dq_initial[k].tolist()
        assert int(row["status"]) == batch.status[k]
        if batch.ok[k]:
            assert row["message"] == "ok"
            for name in INDICES:
                assert float(row[name]) == getattr(batch, name)[k], (k, name)
            if np.isfinite(batch.t_settle[k]):
                assert float(row["t_settle"]) == batch.t_settle[k]
            else:
                assert row["t_settle"] == ""
        else:
            assert all(row[name] == "" for name in INDICES + ["t_settle"])
            assert row["message"] == batch.messages[k].replace("`max_steps`", "--max-steps")


# --------------------------------------------------------------------------- good runs
def test_rows_equal_simulate(capsys, files):
    code, out, err = run(capsys, batch_args(files))
    assert code == 0 and err == ""
    assert out.strip() == f"omnitrack: wrote 3 run(s) to {files[1]} (3 ok, 0 failed)"
    header, rows = read_out(files[1])
    assert header == OUT
    batch = api_batch(STATES)
    assert_rows_equal(rows, batch)
    # one settled run (the start on the reference) and two that are not settled at T = 5 s
    assert [row["t_settle"] == "" for row in rows] == [True, False, True]


def test_options_are_those_of_simulate(capsys, tmp_path):
    """Controller, gains, --param, --h, --reference, --input-limit and the tolerances reach the runs."""
    files = (write_states(tmp_path / "s.csv", STATES[:2]), str(tmp_path / "o.csv"))
    options = ["--controller", "unbounded", "--gamma", "25,25,20", "--mu", "35,35,20", "--t-final", "2",
               "--param", "d=0.08", "--h", "12", "--reference", "ellipse=0,0,10,5,0,2,0.5",
               "--input-limit", "400", "--rtol", "1e-9", "--atol", "1e-9"]
    code, out, err = run(capsys, batch_args(files, options=options))
    assert code == 0 and err == ""
    _, rows = read_out(files[1])
    batch = api_batch(STATES[:2], t_final=2.0, controller=omnitrack.UnboundedController((25, 25, 20), (35, 35, 20)),
                      params=omnitrack.RobotParameters.paper().replace(d=0.08, h=12.0),
                      reference=omnitrack.HarmonicReference.ellipse((0, 0), (10, 5), 0.0, 2.0, 0.5),
                      input_limit=400.0, rtol=1e-9, atol=1e-9)
    assert_rows_equal(rows, batch)
    plain = api_batch(STATES[:2], t_final=2.0, controller=omnitrack.UnboundedController((25, 25, 20), (35, 35, 20)))
    assert not np.any(batch.isi == plain.isi)  # the options changed every run


def test_columns_in_any_order_and_many_chunks(capsys, tmp_path):
    """45 rows are integrated in chunks (of 3); the rows keep the file's order and equal one batch call."""
    rng = np.random.default_rng(3)
    states = np.column_stack([rng.uniform(-50, 50, (45, 2)), rng.uniform(-3, 3, 45), rng.uniform(-5, 5, (45, 3))])
    order = [5, 0, 3, 1, 4, 2]
    path = write_states(tmp_path / "s.csv", states[:, order].tolist(), [COLUMNS[i] for i in order])
    out = str(tmp_path / "o.csv")
    code, _, err = run(capsys, ["batch", *BOUNDED[:4], "--t-final", "2", "--initial-states", path, "--out", out])
    assert code == 0 and err == ""
    _, rows = read_out(out)
    assert_rows_equal(rows, api_batch(states, t_final=2.0))


def test_failures_are_recorded(capsys, files):
    """--max-steps 100 stops the runs that need more steps; the run on the reference needs fewer."""
    code, out, err = run(capsys, batch_args(files, "--max-steps", "100"))
    assert code == 0 and err == ""
    assert out.strip().endswith("(1 ok, 2 failed)")
    _, rows = read_out(files[1])
    batch = api_batch(STATES, max_steps=100)
    assert batch.status.tolist() == [4, 0, 4]
    assert_rows_equal(rows, batch)
    assert rows[0]["message"].startswith("the step limit --max-steps was reached at t = ")


def test_failure_raises(capsys, files):
    code, out, err = run(capsys, batch_args(files, "--max-steps", "100", "--on-failure", "raise"))
    assert code == 1 and out == ""
    lines = err.splitlines()
    assert len(lines) == 1
    assert lines[0].startswith(f"omnitrack: error: simulation failed: --initial-states {files[0]} row 1 (line 2; "
                               "q_initial=[101.0, -98.0, -2.21], dq_initial=[25.0, -15.0, 20.0]): the step limit "
                               "--max-steps was reached at t = ")
    assert not os.path.exists(files[1])


def test_on_failure_raise_without_failure(capsys, files):
    code, _, err = run(capsys, batch_args(files, "--on-failure", "raise"))
    assert code == 0 and err == ""
    assert_rows_equal(read_out(files[1])[1], api_batch(STATES))


# --------------------------------------------------------------------------- progress
def test_progress_bar_when_asked(capsys, files):
    code, out, err = run(capsys, batch_args(files, "--progress"))
    assert code == 0
    frames = err.split("\r")[1:]
    assert frames[0] == "[" + "." * 30 + "] 0/3 runs"
    assert frames[-1] == "[" + "#" * 30 + "] 3/3 runs\n"
    assert [f.split("] ")[1].strip() for f in frames] == ["0/3 runs", "1/3 runs", "2/3 runs", "3/3 runs"]
    assert frames[1] == "[" + "#" * 10 + "." * 20 + "] 1/3 runs"
    assert err.count("\n") == 1
    assert_rows_equal(read_out(files[1])[1], api_batch(STATES))


def test_progress_bar_ends_its_line_before_an_error(capsys, files):
    code, _, err = run(capsys, batch_args(files, "--progress", "--max-steps", "100", "--on-failure", "raise"))
    assert code == 1
    bar, message = err.rsplit("\r", 1)[1].split("\n", 1)
    assert bar.endswith("0/3 runs")
    assert message.startswith("omnitrack: error: simulation failed") and message.count("\n") == 1


class _Terminal:
    """A stderr that says it is a terminal."""

    def __init__(self):
        self.text = ""

    def write(self, text):
        self.text += text

    def flush(self):
        pass

    def isatty(self):
        return True


def test_progress_bar_on_a_terminal_only(capsys, files, monkeypatch):
    terminal = _Terminal()
    monkeypatch.setattr("sys.stderr", terminal)
    assert main(batch_args(files)) == 0
    assert terminal.text.endswith("[" + "#" * 30 + "] 3/3 runs\n")
    terminal.text = ""
    assert main(batch_args(files, "--no-progress")) == 0
    assert terminal.text == ""
    monkeypatch.undo()
    code, _, err = run(capsys, batch_args(files))  # capsys's stderr is not a terminal
    assert code == 0 and err == ""


# --------------------------------------------------------------------------- bad input
def test_nothing_runs_before_every_input_is_checked(capsys, tmp_path, monkeypatch):
    monkeypatch.setattr(omnitrack.simulation, "simulate", lambda *a, **k: pytest.fail("the runs started"))
    bad_row = write_states(tmp_path / "s.csv", STATES + [(1, 2, 3, 4, 5, "x")])
    code, _, err = run(capsys, ["batch", *BOUNDED, "--initial-states", bad_row, "--out", str(tmp_path / "o.csv")])
    assert code == 2 and "row 4 (line 5), column dq3" in err
    good = write_states(tmp_path / "g.csv")
    code, _, err = run(capsys, ["batch", *BOUNDED, "--initial-states", good, "--out", str(tmp_path / "no" / "o.csv")])
    assert code == 1 and "does not exist" in err


@pytest.mark.parametrize("where, reason", [
    ("missing/out.csv", "the directory"),
    ("", "is a directory"),
])
def test_out_not_writable(capsys, tmp_path, where, reason):
    states = write_states(tmp_path / "s.csv")
    code, out, err = run(capsys, ["batch", *BOUNDED, "--initial-states", states, "--out", str(tmp_path / where)])
    assert code == 1 and out == ""
    assert len(err.splitlines()) == 1 and err.startswith("omnitrack: error: cannot write --out ") and reason in err


def test_out_to_a_device_is_refused(capsys, tmp_path, monkeypatch):
    """--out /dev/full: not a file to replace, refused before the runs (tests/core/test_cli_files.py has more)."""
    monkeypatch.setattr(omnitrack.simulation, "simulate", lambda *a, **k: pytest.fail("the runs started"))
    states = write_states(tmp_path / "s.csv", STATES[1:2])
    code, out, err = run(capsys, ["batch", *BOUNDED, "--initial-states", states, "--out", "/dev/full"])
    assert code == 1 and out == ""
    assert err.strip() == ("omnitrack: error: cannot write --out '/dev/full': it is a character device, "
                           "expected a regular file")


def _text_file(tmp_path, text, name="s.csv"):
    path = tmp_path / name
    path.write_text(text)
    return str(path)


HEADER = "q1,q2,q3,dq1,dq2,dq3\n"
ROW = "101,-98,-2.21,25,-15,20\n"
BAD_FILES = [
    # (file contents, what the message must say besides --initial-states)
    ("", "is empty"),
    ("\n", "lacks the column 'q1'"),
    ("q1,q2,q3,dq1,dq2\n1,2,3,4,5\n", "lacks the column 'dq3'"),
    ("q1,q2,q3,dq1,dq2,dq3,h\n1,2,3,4,5,6,7\n", "unknown column 'h'"),
    ("q1,q2,q3,dq1,dq2,dq3,q1\n1,2,3,4,5,6,7\n", "the column 'q1' twice"),
    ("x,y,psi,vx,vy,w\n1,2,3,4,5,6\n", "unknown column 'x'"),
    (HEADER, "no rows"),
    (HEADER + ROW + "1,2,3\n", "row 2 (line 3) has 3 fields; expected 6"),
    (HEADER + ROW + "1,2,3,4,5,6,7\n", "row 2 (line 3) has 7 fields"),
    (HEADER + "1,2,3,4,5,abc\n", "row 1 (line 2), column dq3: expected a number, got 'abc'"),
    (HEADER + ROW + ",2,3,4,5,6\n", "row 2 (line 3), column q1: expected a number, got ''"),
    (HEADER + ROW + "1,nan,3,4,5,6\n", "row 2 (line 3), column q2: expected a finite number, got 'nan'"),
    (HEADER + ROW + "1,2,-inf,4,5,6\n", "row 2 (line 3), column q3: expected a finite number"),
    (HEADER + ROW + "1,2,3,1e400,5,6\n", "column dq1: expected a finite number, got '1e400'"),
    (HEADER + ROW + "\n" + "1,2,3,4,2e12,6\n", "row 2 (line 4), column dq2: must lie within +-1e+12"),
    (HEADER + '1,2,3,4,5,"6\n', "is not a valid CSV file"),
]


@pytest.mark.parametrize("text, message", BAD_FILES, ids=[m for _, m in BAD_FILES])
def test_bad_initial_states(capsys, tmp_path, text, message):
    path = _text_file(tmp_path, text)
    code, out, err = run(capsys, ["batch", *BOUNDED, "--initial-states", path, "--out", str(tmp_path / "o.csv")])
    assert code == 2 and out == ""
    lines = err.splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith(f"omnitrack: error: --initial-states {path}")
    assert message in lines[0]


def test_initial_states_not_readable(capsys, tmp_path):
    for path, reason in ((tmp_path / "none.csv", "No such file"), (tmp_path, "Is a directory")):
        code, out, err = run(capsys, ["batch", *BOUNDED, "--initial-states", str(path), "--out", str(tmp_path / "o.csv")])
        assert code == 2 and out == ""
        assert len(err.splitlines()) == 1 and err.startswith(f"omnitrack: error: --initial-states {path} cannot be read")
        assert reason in err
    binary = tmp_path / "b.csv"
    binary.write_bytes(b"q1,q2\xff\xfe\n")
    code, _, err = run(capsys, ["batch", *BOUNDED, "--initial-states", str(binary), "--out", str(tmp_path / "o.csv")])
    assert code == 2 and "is not a text (UTF-8) CSV file" in err


def test_blank_lines_and_a_byte_order_mark_are_read(capsys, tmp_path):
    path = tmp_path / "s.csv"
    path.write_text("\ufeff" + HEADER + ROW + "\n" + " 21 , 2 ,0.785,0,30,10\n\n", encoding="utf-8")
    out = str(tmp_path / "o.csv")
    code, _, err = run(capsys, ["batch", *BOUNDED, "--initial-states", str(path), "--out", out])
    assert code == 0 and err == ""
    assert_rows_equal(read_out(out)[1], api_batch(STATES[:2]))


def test_out_must_not_overwrite_the_input(capsys, files):
    states, _ = files
    code, out, err = run(capsys, ["batch", *BOUNDED, "--initial-states", states, "--out", states])
    assert code == 2 and out == ""
    assert err.strip() == f"omnitrack: error: --out {states!r} is an input file of this command; write the output elsewhere"


@pytest.mark.parametrize("extra, option", [
    (["--on-failure", "ignore"], "--on-failure"),
    (["--on-failure"], "--on-failure"),
    (["--progress", "--no-progress"], "--no-progress"),
    (["--q-initial", "1,2,3"], "--q-initial"),
    (["--csv", "x.csv"], "--csv"),
    (["--json"], "--json"),
    (["--param", "m0=-1"], "--param m0"),
    (["--reference", "circle"], "--reference"),
    (["--input-limit", "0"], "--input-limit"),
    (["--max-steps", "0"], "--max-steps"),
    (["--rtol", "1e-16"], "--rtol"),
    (["--mu", "1,1,1"], "--mu"),
    (["--third", "sin"], "--third"),
])
def test_bad_options(capsys, files, monkeypatch, extra, option):
    monkeypatch.setattr(omnitrack.simulation, "simulate", lambda *a, **k: pytest.fail("the runs started"))
    code, out, err = run(capsys, batch_args(files, *extra))
    assert code == 2 and out == ""
    lines = err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("omnitrack: error: ") and option in lines[0], err


@pytest.mark.parametrize("missing", ["--initial-states", "--out", "--t-final", "--controller", "--gamma"])
def test_required_options(capsys, files, missing):
    args = batch_args(files)
    i = args.index(missing)
    del args[i:i + 2]
    code, _, err = run(capsys, args)
    assert code == 2 and len(err.splitlines()) == 1 and missing in err


def test_help(capsys):
    code, out, _ = run(capsys, ["batch", "--help"])
    assert code == 0
    for option in ("--initial-states", "--out", "--on-failure", "--progress", "--no-progress", "--param",
                   "--reference", "--input-limit", "--t-final", "--max-steps"):
        assert option in out


def test_out_without_permission(capsys, files, monkeypatch):
    """An existing --out the user may not write to (os.access says so; root may write anywhere, so it is
    faked) is refused before the runs, as ``open`` would refuse it, though its directory would take a
    new file. (A directory that takes no new file is proven so by creating the temporary file; see
    tests/core/test_cli_files.py.)"""
    with open(files[1], "w") as handle:
        handle.write("previous\n")
    real = os.access
    monkeypatch.setattr(os, "access", lambda path, mode, *a, **k: False if mode == os.W_OK else real(path, mode, *a, **k))
    monkeypatch.setattr(omnitrack.simulation, "simulate", lambda *a, **k: pytest.fail("the runs started"))
    code, out, err = run(capsys, batch_args(files))
    assert code == 1 and out == ""
    assert err.strip() == (f"omnitrack: error: cannot write --out {files[1]!r}: permission denied "
                           "(the file is not writable)")
    with open(files[1]) as handle:
        assert handle.read() == "previous\n"


def test_sampled_reference(capsys, tmp_path, files):
    """--reference csv=FILE in a batch: the rows equal simulate with SampledReference.from_samples."""
    t = np.linspace(0.0, 5.0, 251)
    q = np.column_stack([10 * np.cos(t), 10 * np.sin(t), 0.5 * t])
    path = tmp_path / "ref.csv"
    with open(path, "w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(["t", "q1", "q2", "q3"])
        writer.writerows(np.column_stack([t, q]).tolist())
    code, _, err = run(capsys, batch_args(files, "--reference", f"csv={path}"))
    assert code == 0 and err == ""
    batch = api_batch(STATES, reference=omnitrack.SampledReference.from_samples(t, q))
    assert_rows_equal(read_out(files[1])[1], batch)
    code, _, err = run(capsys, ["batch", *BOUNDED, "--initial-states", files[0], "--out", str(path),
                                "--reference", f"csv={path}"])
    assert code == 2 and "--out" in err and "input file" in err


def test_subprocess_progress_on_a_terminal_not_on_a_pipe(tmp_path):
    """The real ``python -m omnitrack batch``: a bar on a terminal's stderr (a pty), nothing on a pipe."""
    import pty
    import subprocess
    import sys

    states = write_states(tmp_path / "s.csv")
    out = tmp_path / "o.csv"
    args = [sys.executable, "-m", "omnitrack", "batch", *BOUNDED, "--initial-states", states, "--out", str(out)]
    piped = subprocess.run(args, capture_output=True, text=True, timeout=300)
    assert piped.returncode == 0 and piped.stderr == ""
    assert_rows_equal(read_out(out)[1], api_batch(STATES))
    out.unlink()
    leader, follower = pty.openpty()
    try:
        done = subprocess.run(args, stdout=subprocess.PIPE, stderr=follower, text=True, timeout=300)
        os.close(follower)
        follower = None
        seen = b""
        while True:
            try:
                chunk = os.read(leader, 4096)
            except OSError:  # the terminal is closed once everything is read
                break
            if not chunk:
                break
            seen += chunk
    finally:
        if follower is not None:
            os.close(follower)
        os.close(leader)
    assert done.returncode == 0
    assert seen.decode().replace("\r\n", "\n").endswith("[" + "#" * 30 + "] 3/3 runs\n")
    assert_rows_equal(read_out(out)[1], api_batch(STATES))
