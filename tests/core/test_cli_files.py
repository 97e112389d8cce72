"""The output files of ``python -m omnitrack``: written whole or not at all, whatever happens.

Each test makes one fault happen for real (a file size limit, a device, a read-only directory,
an exception, SIGKILL, SIGTERM, Ctrl-C) and compares the file that was there before byte for
byte. Before the outputs were written atomically (``omnitrack.cli.files``) every one of them failed:
``open(path, "w")`` truncated the previous file at once and filled it in place, so a fault
mid-write left it empty or half-written, ``/dev/full`` was written to (and failed) only after the
runs, SIGTERM killed the process without a word and Ctrl-C printed only "interrupted". The
docstrings say what each test proves and how it failed before.

The faults that need a process of their own run ``python -m omnitrack`` or, where the fault has
to come at a chosen moment, the small script :data:`RUNNER`, which holds the command at that
moment (a run or a write that sleeps) and says so on stderr; the test then sends the signal.
"""
from __future__ import annotations

import csv
import ctypes
import io
import os
import selectors
import shlex
import signal
import stat
import subprocess
import sys
import time

import numpy as np
import pytest

import omnitrack
import omnitrack.simulation
from omnitrack.cli import _batch
from omnitrack.cli import main

# Twelve starts of the bounded controller (4.5), integrated for 0.5 s: a batch of about a second in a
# fresh process, whose --out (about 1.6 kB) outgrows a file size limit of 1 kB.
STATES = [(101 - 8 * k, -98 + 5 * k, -2.21 + 0.3 * k, 25, -15, 20 - k) for k in range(12)]
BOUNDED = ["--controller", "bounded", "--gamma", "32,32,1.5", "--t-final", "0.5"]
SIMULATE = ["simulate", *BOUNDED, "--q-initial", "101,-98,-2.21", "--dq-initial", "25,-15,20"]
PREVIOUS = b"the previous file,\nwhich no fault may change\n" * 40   # 1.8 kB, more than a limit of 1 kB

# Runs omnitrack.cli.main with one fault put in, named by $OMNITRACK_FAULT:
#   hold-runs    the second chunk of runs says RUNNING on stderr and sleeps (a signal must end it)
#   no-runs      a run that starts says RUN STARTED and sleeps: the command must end before one does
#   hold-write   the output file's rows stop after the third, with WRITING on stderr
#   reproduce    reproduce of Figs. 2-3 and one animation of 2 frames on a coarse grid, no tables;
#                with $OMNITRACK_HOLD it says FIGURE 3 and sleeps before that figure
RUNNER = r'''
import os, sys, time

import omnitrack.cli as cli
import omnitrack.simulation as simulation
from omnitrack.cli import _batch, _simulate

fault = os.environ["OMNITRACK_FAULT"]


def say(text):
    print(text, file=sys.stderr, flush=True)


if fault == "hold-runs":
    real, calls = simulation.simulate, []

    def simulate(*args, **kwargs):
        calls.append(1)
        if len(calls) == 2:
            say("RUNNING")
            time.sleep(60)
        return real(*args, **kwargs)
    simulation.simulate = simulate
elif fault == "no-runs":
    def simulate(*args, **kwargs):
        say("RUN STARTED")
        time.sleep(60)
    simulation.simulate = simulate
elif fault == "hold-write":
    def held(rows):
        for k, row in enumerate(rows):
            if k == 3:
                say("WRITING")
                time.sleep(60)
            yield row
    batch_rows, series_rows = _batch._batch_rows, _simulate._series_rows
    _batch._batch_rows = lambda *args: held(batch_rows(*args))

    def _series_rows(result):
        header, rows = series_rows(result)
        return header, held(rows)
    _simulate._series_rows = _series_rows
elif fault == "reproduce":
    from omnitrack.book import export, figure_runs
    from omnitrack.book.plotting import animation, results

    real_runs = figure_runs.figure_simulations
    figure_runs.figure_simulations = lambda keys: real_runs(keys, time_step=0.05)
    export.FIGURE_NUMBERS, export.TABLE_FILES, export.ANIMATION_FRAMES = (2, 3), {}, 2
    animation.MOTION_RUNS = {"fig2-4": ("unbounded", 2.0)}
    real_figure = results.paper_figure

    def paper_figure(number, *args, **kwargs):
        if number == 3 and os.environ.get("OMNITRACK_HOLD"):
            say("FIGURE 3")
            time.sleep(60)
        return real_figure(number, *args, **kwargs)
    results.paper_figure = paper_figure
sys.exit(cli.main(sys.argv[1:]))
'''
# The files of that reproduce, in the order they are written.
SMALL_REPRODUCE = ["fig02.png", "fig02.svg", "fig03.png", "fig03.svg", "motion_fig2-4.html"]


# --------------------------------------------------------------------------- helpers
def write_states(path, rows=STATES):
    with open(path, "w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(["q1", "q2", "q3", "dq1", "dq2", "dq3"])
        writer.writerows(rows)
    return str(path)


@pytest.fixture
def files(tmp_path):
    """(initial states, --out holding PREVIOUS)."""
    out = tmp_path / "out.csv"
    out.write_bytes(PREVIOUS)
    return write_states(tmp_path / "states.csv"), str(out)


def batch(files, *extra):
    return ["batch", *BOUNDED, "--initial-states", files[0], "--out", files[1], *extra]


def temporaries(folder) -> list:
    """The temporary files of the atomic writes in ``folder`` (hidden, ``.NAME.XXXXXXXX.tmp``)."""
    return sorted(name for name in os.listdir(folder) if name.startswith(".") and name.endswith(".tmp"))


def run(capsys, args):
    code = main(args)
    out, err = capsys.readouterr()
    assert "Traceback" not in out + err
    return code, out, err


def command(*args, runner=None, tmp_path=None):
    """The argv of ``python -m omnitrack ARGS`` or, with ``runner``, of :data:`RUNNER` ARGS."""
    if runner is None:
        return [sys.executable, "-m", "omnitrack", *args]
    script = tmp_path / "runner.py"
    script.write_text(RUNNER)
    return [sys.executable, str(script), *args]


def start(argv, fault, **kwargs):
    env = dict(os.environ, OMNITRACK_FAULT=fault, **kwargs.pop("env", {}))
    return subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env, **kwargs)


def wait_for(proc, marker: bytes, timeout: float = 60.0) -> bytes:
    """Read ``proc``'s stderr until the line ``marker``; fail if it ends or takes longer first."""
    seen = b""
    deadline = time.monotonic() + timeout
    with selectors.DefaultSelector() as selector:
        selector.register(proc.stderr, selectors.EVENT_READ)
        while marker + b"\n" not in seen:
            left = deadline - time.monotonic()
            if left <= 0 or not selector.select(left):
                proc.kill()
                pytest.fail(f"no {marker!r} within {timeout} s; stderr so far: {seen!r}")
            chunk = os.read(proc.stderr.fileno(), 65536)
            if not chunk:
                proc.wait()
                pytest.fail(f"the process ended (status {proc.returncode}) before {marker!r}: {seen!r}")
            seen += chunk
    return seen.replace(marker + b"\n", b"")


def finish(proc, timeout: float = 30.0):
    """The status, stdout and stderr of ``proc`` once it ends (killed if it takes longer)."""
    try:
        out, err = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, err = proc.communicate()
        pytest.fail(f"still running after {timeout} s: {err!r}")
    return proc.returncode, out.decode(), err.decode()


def one_error_line(err: str) -> str:
    lines = err.splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("omnitrack: error: ") and "Traceback" not in err, err
    return lines[0]


def expected_batch_bytes(states=STATES, t_final=0.5) -> bytes:
    """The --out of the batch, built from the API as the command wrote it before (csv module, '\\n')."""
    states = np.array(states, dtype=float)
    result = omnitrack.simulate(omnitrack.BoundedController((32, 32, 1.5)), states[:, :3], states[:, 3:], t_final,
                                on_failure="record")
    text = io.StringIO()
    writer = csv.writer(text, lineterminator="\n")
    writer.writerow(_batch._BATCH_COLUMNS)
    for k in range(len(states)):
        row = [repr(float(v)) for v in states[k]]
        row += [repr(float(getattr(result, name)[k])) for name in _batch._INDEX_COLUMNS]
        row.append(repr(float(result.t_settle[k])) if np.isfinite(result.t_settle[k]) else "")
        row += [str(int(result.status[k])), result.messages[k]]
        writer.writerow(row)
    return text.getvalue().encode()


# --------------------------------------------------------------------------- a normal write
def test_a_normal_write_gives_the_same_bytes_and_replaces_the_file_whole(capsys, files, tmp_path):
    """The --out of a batch has the bytes the command wrote before, keeps the previous file's mode,
    and replaces the file instead of rewriting it: a reader that had the previous file open still
    reads all of it. Before, ``open(path, "w")`` truncated and refilled that same file, so the
    reader saw the new bytes (or none) and the test failed on its last assertion."""
    os.chmod(files[1], 0o640)
    with open(files[1], "rb") as reader:
        code, out, err = run(capsys, batch(files))
        assert code == 0 and err == ""
        assert out == f"omnitrack: wrote 12 run(s) to {files[1]} (12 ok, 0 failed)\n"
        with open(files[1], "rb") as handle:
            assert handle.read() == expected_batch_bytes()
        assert stat.S_IMODE(os.stat(files[1]).st_mode) == 0o640
        assert temporaries(tmp_path) == []
        assert reader.read() == PREVIOUS


def test_the_temporary_file_is_made_before_the_run_and_becomes_the_output(capsys, tmp_path, monkeypatch):
    """The prepare step: when the run starts, the hidden temporary file ``.run.csv.XXXXXXXX.tmp`` is
    there already (proving the directory takes a file), and it is that file (the same inode) that
    becomes run.csv, with the mode of ``open(path, "w")``, ``0o666 & ~umask`` (not the 0o600 of
    :func:`tempfile.mkstemp`), and the series the API gives. Failed before: there was no temporary
    file; the directory's writability was only predicted by os.access."""
    path = tmp_path / "run.csv"
    seen = {}
    real = omnitrack.simulation.simulate

    def simulate(*args, **kwargs):
        seen["names"] = temporaries(tmp_path)
        seen["inodes"] = [os.stat(tmp_path / name).st_ino for name in seen["names"]]
        return real(*args, **kwargs)

    monkeypatch.setattr(omnitrack.simulation, "simulate", simulate)
    old = os.umask(0o027)
    try:
        code, _, err = run(capsys, [*SIMULATE, "--csv", str(path), "--n-points", "5"])
    finally:
        os.umask(old)
    assert code == 0 and err == ""
    assert len(seen["names"]) == 1 and seen["names"][0].startswith(".run.csv.")
    assert seen["inodes"] == [os.stat(path).st_ino]
    assert stat.S_IMODE(os.stat(path).st_mode) == 0o640
    result = real(omnitrack.BoundedController((32, 32, 1.5)), (101, -98, -2.21), (25, -15, 20), 0.5, n_points=5)
    with open(path, newline="") as handle:
        rows = list(csv.reader(handle))
    assert [float(v) for v in rows[-1][1:4]] == result.q_final.tolist()
    assert temporaries(tmp_path) == []


# --------------------------------------------------------------------------- refused before any work
DEVICES = ["/dev/full", "fifo", "link-to-/dev/null"]


@pytest.mark.parametrize("where", DEVICES)
def test_a_device_or_fifo_is_refused_before_any_run(tmp_path, where):
    """``--out /dev/full`` (a FIFO, a symbolic link to /dev/null): refused in one line, with status 1,
    before any run starts (a run would say RUN STARTED and take a minute), within the seconds of a
    fresh interpreter's imports; the node stays what it was. Failed before: the check let them
    through and the runs started (here they never end: the test timed out); /dev/full was written
    to, and failed, only after the runs, and a FIFO would have blocked the command until something
    read it."""
    if where == "/dev/full":
        path, kind = "/dev/full", "a character device"
    elif where == "fifo":
        path, kind = str(tmp_path / "fifo"), "a FIFO (named pipe)"
        os.mkfifo(path)
    else:
        path, kind = str(tmp_path / "null"), "a character device (through a symbolic link)"
        os.symlink("/dev/null", path)
    states = write_states(tmp_path / "states.csv")
    device = os.stat(path)
    began = time.monotonic()
    proc = start(command("batch", *BOUNDED, "--initial-states", states, "--out", path, runner=True, tmp_path=tmp_path),
                 "no-runs")
    code, out, err = finish(proc, timeout=15)
    elapsed = time.monotonic() - began
    assert code == 1 and out == ""
    assert one_error_line(err) == f"omnitrack: error: cannot write --out {path!r}: it is {kind}, expected a regular file"
    assert elapsed < 10          # a fresh interpreter and its imports; no run (that would take 60 s)
    after = os.stat(path)
    assert (after.st_mode, after.st_ino, after.st_rdev) == (device.st_mode, device.st_ino, device.st_rdev)
    assert temporaries(tmp_path) == []


def test_dev_full_is_refused_at_once_in_process(capsys, tmp_path, monkeypatch):
    """The same refusal, timed without the interpreter's start: well under 0.5 s, no run, and the
    device node untouched (os.replace is watched: it must never be called onto it)."""
    monkeypatch.setattr(omnitrack.simulation, "simulate", lambda *a, **k: pytest.fail("the run started"))
    replace = os.replace

    def watched(source, target, *args, **kwargs):
        assert not os.path.exists(target) or stat.S_ISREG(os.stat(target).st_mode), f"os.replace onto {target}"
        return replace(source, target, *args, **kwargs)
    monkeypatch.setattr(os, "replace", watched)
    began = time.perf_counter()
    code, out, err = run(capsys, [*SIMULATE, "--csv", "/dev/full"])
    assert time.perf_counter() - began < 0.5
    assert code == 1 and out == ""
    assert one_error_line(err).endswith("cannot write --csv '/dev/full': it is a character device, expected a regular file")
    assert stat.S_ISCHR(os.stat("/dev/full").st_mode)


def _without_dac_override():
    """In the child before exec: drop CAP_DAC_OVERRIDE and CAP_DAC_READ_SEARCH from the bounding set,
    so that root (once exec'd) obeys the permission bits of files and directories."""
    if os.geteuid() == 0:
        libc = ctypes.CDLL(None, use_errno=True)
        for capability in (1, 2):   # CAP_DAC_OVERRIDE, CAP_DAC_READ_SEARCH
            if libc.prctl(24, capability, 0, 0, 0) != 0:   # PR_CAPBSET_DROP
                os._exit(97)


def test_a_read_only_directory_is_refused_before_any_run(tmp_path):
    """A directory that takes no new file (mode 0o555, and for root without the capability to
    override it): the temporary file cannot be created, so the batch is refused in one line with
    status 1 before any run, saying that the previous file is unchanged; the file is intact and
    nothing was added. Before, os.access predicted the same refusal (it is right here), but the
    message said only "permission denied", without what became of the file: the test failed on
    the message."""
    folder = tmp_path / "read-only"
    folder.mkdir()
    out = folder / "out.csv"
    out.write_bytes(PREVIOUS)
    states = write_states(folder / "states.csv")
    folder.chmod(0o555)
    try:
        probe = subprocess.run([sys.executable, "-c", f"open({str(folder / 'probe')!r}, 'w')"],
                               preexec_fn=_without_dac_override, capture_output=True)
        if probe.returncode == 0:
            pytest.skip("this process can write to a directory of mode 0o555")
        if probe.returncode == 97:
            pytest.skip("cannot drop CAP_DAC_OVERRIDE here")
        proc = start(command("batch", *BOUNDED, "--initial-states", states, "--out", str(out), runner=True,
                             tmp_path=tmp_path), "no-runs", preexec_fn=_without_dac_override)
        code, stdout, err = finish(proc, timeout=15)
        assert code == 1 and stdout == ""
        assert one_error_line(err) == (f"omnitrack: error: cannot write --out {str(out)!r}: no file can be created "
                                       f"in the directory {str(folder)!r} (Permission denied); the previous file "
                                       "is unchanged")
        assert out.read_bytes() == PREVIOUS
        assert sorted(os.listdir(folder)) == ["out.csv", "states.csv"]
    finally:
        folder.chmod(0o755)


# --------------------------------------------------------------------------- faults while writing
@pytest.mark.parametrize("what", ["batch", "simulate"])
def test_a_file_size_limit_leaves_the_previous_file(tmp_path, files, what):
    """``ulimit -f 1`` (1 kB; Python ignores SIGXFSZ, so the write fails with EFBIG): the output is
    larger, its write fails, the command says in one line, with status 1, what was not written and
    that the previous file is unchanged, and the previous file has all its bytes. Before, the file
    was truncated and refilled up to the limit: 1024 bytes of the new output were left."""
    if what == "batch":
        args = batch(files)
    else:
        args = [*SIMULATE, "--csv", files[1], "--n-points", "50"]
    line = shlex.join(command(*args))
    proc = subprocess.run(["bash", "-c", f"ulimit -f 1; exec {line}"], capture_output=True, text=True, timeout=120)
    assert open(files[1], "rb").read() == PREVIOUS
    assert temporaries(tmp_path) == []
    assert proc.returncode == 1 and proc.stdout == ""
    option = "--out" if what == "batch" else "--csv"
    assert one_error_line(proc.stderr) == (f"omnitrack: error: cannot write {option} {files[1]!r}: File too large; "
                                           "the previous file is unchanged")


@pytest.mark.parametrize("error", [RuntimeError("a bug in the writer"), OSError(5, "Input/output error")],
                         ids=["RuntimeError", "EIO"])
def test_an_exception_mid_write_leaves_the_previous_file(capsys, files, tmp_path, monkeypatch, error):
    """The rows of --out raise after three were written: the temporary file is removed and the
    previous file is intact. A bug (RuntimeError) goes on as itself; an OSError is one line with
    status 1 that says the previous file is unchanged. Before, three rows (or nothing, still
    buffered) replaced the previous file."""
    real = _batch._batch_rows

    def rows(*args):
        for k, row in enumerate(real(*args)):
            if k == 3:
                raise error
            yield row
    monkeypatch.setattr(_batch, "_batch_rows", rows)
    if isinstance(error, RuntimeError):
        with pytest.raises(RuntimeError, match="a bug in the writer"):
            main(batch(files))
    else:
        code, out, err = run(capsys, batch(files))
    assert open(files[1], "rb").read() == PREVIOUS
    assert temporaries(tmp_path) == []
    if isinstance(error, OSError):
        assert code == 1 and out == ""
        assert one_error_line(err) == (f"omnitrack: error: cannot write --out {files[1]!r}: Input/output error; "
                                       "the previous file is unchanged")


@pytest.mark.parametrize("what", ["batch", "simulate"])
def test_sigkill_mid_write_leaves_the_previous_file(tmp_path, files, what):
    """SIGKILL while the output is being written (the rows are held after the third): nothing can
    be cleaned up, yet the previous file is byte for byte as it was, with no partial output in its
    place; what is left is the hidden temporary file. Before, the file had been truncated by
    ``open(path, "w")`` when the process was killed: it was empty."""
    args = batch(files) if what == "batch" else [*SIMULATE, "--csv", files[1], "--n-points", "50"]
    proc = start(command(*args, runner=True, tmp_path=tmp_path), "hold-write")
    wait_for(proc, b"WRITING")
    proc.send_signal(signal.SIGKILL)
    code, _, _ = finish(proc)
    assert code == -signal.SIGKILL
    assert open(files[1], "rb").read() == PREVIOUS
    left = temporaries(tmp_path)
    assert len(left) == 1 and left[0].startswith(".out.csv.")
    assert sorted(set(os.listdir(tmp_path)) - set(left)) == ["out.csv", "runner.py", "states.csv"]


# --------------------------------------------------------------------------- signals
@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT], ids=["SIGTERM", "SIGINT"])
@pytest.mark.parametrize("moment", ["runs", "write"])
def test_a_signal_mid_batch(tmp_path, files, signum, moment):
    """SIGTERM or Ctrl-C (SIGINT) during the runs (the second of 12 held) or while --out is written
    (its rows held after the third): one line saying how far the batch got and that --out was not
    written (the previous file is unchanged), no traceback, no temporary file left, the previous
    file intact, and the status 143 (SIGTERM) or 130 (SIGINT). Before, SIGTERM killed the process
    with no word (status -15, and mid-write an empty file), and Ctrl-C printed only "interrupted"
    (and mid-write left the truncated file)."""
    fault = "hold-runs" if moment == "runs" else "hold-write"
    proc = start(command(*batch(files), runner=True, tmp_path=tmp_path), fault)
    wait_for(proc, b"RUNNING" if moment == "runs" else b"WRITING")
    proc.send_signal(signum)
    code, out, err = finish(proc)
    name = "SIGTERM" if signum == signal.SIGTERM else "SIGINT (Ctrl-C)"
    when = "after 1 of 12 runs" if moment == "runs" else "while writing --out, after all 12 runs"
    assert (code, out) == (128 + signum, "")
    assert one_error_line(err) == (f"omnitrack: error: interrupted by {name} {when}; --out {files[1]!r} not written "
                                   "(the previous file is unchanged)")
    assert open(files[1], "rb").read() == PREVIOUS
    assert temporaries(tmp_path) == []


def test_sigterm_mid_simulate_without_a_previous_file(tmp_path):
    """SIGTERM while simulate writes a new --csv: one line, status 143, and no file at all (neither
    the output nor its temporary file). Before: status -15, no word, and a truncated run.csv."""
    path = tmp_path / "run.csv"
    proc = start(command(*SIMULATE, "--csv", str(path), "--n-points", "50", runner=True, tmp_path=tmp_path),
                 "hold-write")
    wait_for(proc, b"WRITING")
    proc.send_signal(signal.SIGTERM)
    code, out, err = finish(proc)
    assert (code, out) == (143, "")
    assert one_error_line(err) == (f"omnitrack: error: interrupted by SIGTERM during the run; --csv {str(path)!r} "
                                   "not written (no file was created)")
    assert sorted(os.listdir(tmp_path)) == ["runner.py"]


def test_sigterm_mid_reproduce(tmp_path):
    """SIGTERM during a (small) reproduce, after Fig. 2 was written and before Fig. 3: one line
    naming the files written and saying that the others were not (their previous versions
    unchanged), status 143, no temporary file; fig02.* are new, the previous fig03.png is intact.
    Before, the process died with no word (status -15)."""
    out = tmp_path / "out"
    out.mkdir()
    (out / "fig02.png").write_bytes(PREVIOUS)
    (out / "fig03.png").write_bytes(PREVIOUS)
    proc = start(command("reproduce", "--out", str(out), "--quiet", runner=True, tmp_path=tmp_path), "reproduce",
                 env={"OMNITRACK_HOLD": "1"})
    wait_for(proc, b"FIGURE 3", timeout=120)
    proc.send_signal(signal.SIGTERM)
    code, stdout, err = finish(proc)
    assert (code, stdout) == (143, "")
    assert one_error_line(err) == (f"omnitrack: error: interrupted by SIGTERM; wrote 2 of 5 files to {str(out)!r} "
                                   "(fig02.png to fig02.svg); the other 3 were not written (any previous versions "
                                   "are unchanged)")
    assert (out / "fig02.png").read_bytes().startswith(b"\x89PNG") and (out / "fig02.svg").stat().st_size > 1000
    assert (out / "fig03.png").read_bytes() == PREVIOUS
    assert sorted(os.listdir(out)) == ["fig02.png", "fig02.svg", "fig03.png"]


def test_a_file_size_limit_mid_reproduce(tmp_path):
    """``ulimit -f 40`` (40 kB): the first figure (fig02.png, about 64 kB) outgrows it; reproduce
    says in one line which file was not written and that none was, status 1, and the previous
    fig02.png is intact. Before, fig02.png was cut at 40 kB (and the error was the bare errno)."""
    out = tmp_path / "out"
    out.mkdir()
    (out / "fig02.png").write_bytes(PREVIOUS)
    line = shlex.join(command("reproduce", "--out", str(out), "--quiet", runner=True, tmp_path=tmp_path))
    proc = subprocess.run(["bash", "-c", f"ulimit -f 40; exec {line}"], capture_output=True, text=True, timeout=120,
                          env=dict(os.environ, OMNITRACK_FAULT="reproduce"))
    assert (out / "fig02.png").read_bytes() == PREVIOUS
    assert sorted(os.listdir(out)) == ["fig02.png"]
    assert proc.returncode == 1 and proc.stdout == ""
    assert one_error_line(proc.stderr) == (f"omnitrack: error: cannot write fig02.png in --out {str(out)!r}: File too "
                                           f"large; none of its 5 files was written to {str(out)!r} (any previous "
                                           "versions are unchanged)")


# --------------------------------------------------------------------------- the atomic writer
def test_atomic_file_discards_on_keyboard_interrupt_and_system_exit(tmp_path):
    """KeyboardInterrupt and SystemExit in the ``with`` block remove the temporary file and go on;
    the previous file is intact. (Before: no such module.)"""
    from omnitrack.cli import files as _files

    path = tmp_path / "f.txt"
    path.write_bytes(PREVIOUS)
    for exc in (KeyboardInterrupt, SystemExit):
        with pytest.raises(exc):
            with _files.AtomicFile(path, "wb") as handle:
                handle.write(b"half")
                raise exc
        assert path.read_bytes() == PREVIOUS and temporaries(tmp_path) == []


def test_atomic_file_follows_a_link_to_a_file_and_refuses_a_directory(tmp_path):
    """A symbolic link to a file: the file is replaced, the link stays; a directory (or a link to
    one) is refused with TargetError before anything is created. (Before: no such module.)"""
    from omnitrack.cli import files as _files

    real = tmp_path / "real.csv"
    real.write_bytes(PREVIOUS)
    link = tmp_path / "link.csv"
    link.symlink_to(real)
    with _files.AtomicFile(link, "w") as handle:
        handle.write("new\n")
    assert link.is_symlink() and real.read_text() == "new\n"
    (tmp_path / "folder").mkdir()
    (tmp_path / "to-folder").symlink_to(tmp_path / "folder")
    for name in ("folder", "to-folder"):
        with pytest.raises(_files.TargetError, match="it is a directory"):
            _files.AtomicFile(tmp_path / name, "w", label="--out").prepare()
    assert temporaries(tmp_path) == []


def test_atomic_file_never_replaces_a_node_that_appears_meanwhile(tmp_path):
    """A target that becomes a FIFO between prepare and commit is refused at the commit too (a rename
    would replace the node); the temporary file is removed. (Before: no such module.)"""
    from omnitrack.cli import files as _files

    path = tmp_path / "out.csv"
    writer = _files.AtomicFile(path, "w").prepare()
    os.mkfifo(path)
    with pytest.raises(_files.TargetError, match="FIFO"):
        with writer as handle:
            handle.write("new\n")
    assert stat.S_ISFIFO(os.lstat(path).st_mode) and temporaries(tmp_path) == []


# --------------------------------------------------------------------------- --memory-share
def _has_memory_share():
    import inspect

    return "memory_share" in inspect.signature(omnitrack.simulation.simulate).parameters


def test_a_grid_beyond_the_memory_share_is_refused_at_once(capsys, tmp_path):
    """``--n-points 100000000`` (some 15 GB of output): simulate refuses the grid from its estimate
    before allocating it; the CLI says so in one line (naming --n-points and the memory), status 2,
    at once, and neither out.csv nor its temporary file is left. It failed while simulate had no
    ``memory_share`` (and is not run then: the grid would be allocated). The refusal is simulate's:
    with it, the CLI of before passes too (it created no temporary file to remove)."""
    if not _has_memory_share():
        pytest.fail("omnitrack.simulate has no `memory_share` keyword yet")
    began = time.perf_counter()
    code, out, err = run(capsys, [*SIMULATE, "--n-points", "100000000", "--csv", str(tmp_path / "out.csv")])
    assert time.perf_counter() - began < 5
    assert code == 2 and out == ""
    line = one_error_line(err)
    assert "--n-points" in line and "memory" in line.lower()
    assert os.listdir(tmp_path) == []


def test_memory_share_refuses_a_modest_grid(capsys, tmp_path):
    """``--memory-share 1e-6``: a share of a few kB refuses the default grid of 2001 times (about
    300 kB), in one line with status 2, and nothing is written. Fails until simulate takes
    ``memory_share``."""
    code, out, err = run(capsys, [*SIMULATE, "--memory-share", "1e-6", "--csv", str(tmp_path / "out.csv")])
    assert code == 2 and out == ""
    line = one_error_line(err)
    assert "--n-points" in line and "memory" in line.lower()
    assert os.listdir(tmp_path) == []


class _Stop(Exception):
    """Raised by a patched simulate once it has seen its arguments."""


@pytest.mark.parametrize("what", ["simulate", "batch"])
def test_memory_share_reaches_simulate(capsys, tmp_path, monkeypatch, what):
    """--memory-share F is passed on as ``simulate(..., memory_share=F)`` (by batch, with its chunks);
    without it, simulate's own default applies (nothing is passed). Failed before: no such option."""
    calls = []

    def simulate(*args, **kwargs):
        calls.append(kwargs.get("memory_share", "default"))
        raise _Stop
    monkeypatch.setattr(omnitrack.simulation, "simulate", simulate)
    if what == "simulate":
        args = [*SIMULATE, "--csv", str(tmp_path / "o.csv")]
    else:
        args = ["batch", *BOUNDED, "--initial-states", write_states(tmp_path / "s.csv"), "--out", str(tmp_path / "o.csv")]
    for extra, expected in (([], "default"), (["--memory-share", "0.25"], 0.25), (["--memory-share=1"], 1.0)):
        calls.clear()
        with pytest.raises(_Stop):
            main(args + extra)
        assert calls == [expected]
        assert temporaries(tmp_path) == []     # the prepared output went with the error


@pytest.mark.parametrize("value", ["0", "-0.5", "1.5", "nan", "inf", "half", ""])
@pytest.mark.parametrize("what", ["simulate", "batch"])
def test_bad_memory_share(capsys, tmp_path, monkeypatch, value, what):
    """A share that is not a number in (0, 1] is refused in one line with status 2 that names
    --memory-share, before any run. Failed before: no such option (argparse's own message)."""
    monkeypatch.setattr(omnitrack.simulation, "simulate", lambda *a, **k: pytest.fail("the run started"))
    args = SIMULATE if what == "simulate" else ["batch", *BOUNDED, "--initial-states", write_states(tmp_path / "s.csv"),
                                                "--out", str(tmp_path / "o.csv")]
    code, out, err = run(capsys, args + ["--memory-share", value])
    assert code == 2 and out == ""
    line = one_error_line(err)
    assert line.startswith("omnitrack: error: --memory-share must be ") and repr(value) in line
