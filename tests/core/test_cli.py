"""The command line ``python -m omnitrack``: output, agreement with the API, and bad input."""
from __future__ import annotations

import json
import subprocess
import sys
import types

import numpy as np
import pytest

import omnitrack
from omnitrack.cli import main
from omnitrack.controllers import CylindricalController

# A short run of the bounded controller (4.5) from (4.6); every test keeps T within 2-5 s.
BASE = {"--controller": "bounded", "--gamma": "32,32,1.5", "--q-initial": "101,-98,-2.21",
        "--dq-initial": "25,-15,20", "--t-final": "3"}
UNBOUNDED = {"--controller": "unbounded", "--gamma": "25,25,20", "--mu": "35,35,20",
             "--q-initial": "51,-68,-2.21", "--dq-initial": "25,-15,20", "--t-final": "2"}
VECTOR_KEYS = ("q_final", "dq_final", "e_final", "de_final")
SCALAR_KEYS = ("isi", "rmse_e", "rmse_de")


def argv(options=BASE, *extra, drop=(), **changes):
    """``simulate`` arguments from ``options``, with ``changes`` (``t_final`` -> ``--t-final``)."""
    opts = dict(options)
    for key, value in changes.items():
        opts["--" + key.replace("_", "-")] = value
    for key in drop:
        opts.pop(key, None)
    out = ["simulate"]
    for key, value in opts.items():
        out += [key, value]
    return out + list(extra)


def run(capsys, args):
    code = main(args)
    out, err = capsys.readouterr()
    assert "Traceback" not in out + err
    return code, out, err


def _refuse_constant(name):
    raise ValueError(f"non-standard JSON constant {name}")


def run_json(capsys, args):
    code, out, err = run(capsys, args + ["--json"])
    assert code == 0, err
    assert err == ""
    assert len(out.strip().splitlines()) == 1
    return json.loads(out, parse_constant=_refuse_constant)


def triple(text):
    return tuple(float(v) for v in text.split(","))


# --------------------------------------------------------------------------- good runs
def test_json_keys_and_types(capsys):
    record = run_json(capsys, argv())
    for key in VECTOR_KEYS:
        assert isinstance(record[key], list) and len(record[key]) == 3, key
        assert all(isinstance(v, float) for v in record[key]), key
    for key in SCALAR_KEYS:
        assert isinstance(record[key], float), key
    assert record["controller"]["controller"] == "bounded"
    assert record["t_final"] == 3.0
    assert record["t_settle"] is None or isinstance(record["t_settle"], float)


@pytest.mark.parametrize("options, extra", [
    (BASE, {}),
    (UNBOUNDED, {}),
    (BASE, {"controller": "pdplus", "gamma": "1,1,0.4"}),
    (BASE, {"controller": "cylindrical", "third": "sin_half"}),
    (BASE, {"dq_initial": "-25,15,-20", "h": "30", "rtol": "1e-9", "atol": "1e-9"}),
], ids=["bounded", "unbounded", "pdplus", "cylindrical", "options"])
def test_json_equals_simulate(capsys, options, extra):
    args = argv(options, **extra)
    record = run_json(capsys, args)
    opts = dict(zip(args[1::2], args[2::2]))
    mu = triple(opts["--mu"]) if "--mu" in opts else None
    more = {"third": opts["--third"]} if "--third" in opts else {}
    controller = omnitrack.make_controller(opts["--controller"], triple(opts["--gamma"]), mu, **more)
    params = omnitrack.RobotParameters.paper()
    if "--h" in opts:
        params = params.with_damping(float(opts["--h"]))
    solver = {k: float(opts["--" + k]) for k in ("rtol", "atol") if "--" + k in opts}
    result = omnitrack.simulate(controller, triple(opts["--q-initial"]), triple(opts["--dq-initial"]),
                                float(opts["--t-final"]), params=params,
                                reference=omnitrack.HarmonicReference.paper(), **solver)
    for key in VECTOR_KEYS:
        assert record[key] == getattr(result, key).tolist(), key
    for key in SCALAR_KEYS:
        assert record[key] == getattr(result, key), key
    assert record["h"] == params.h
    assert record["solver"]["nsteps"] == result.stats.nsteps


def test_damping_changes_the_result(capsys):
    default = run_json(capsys, argv())
    paper_h = run_json(capsys, argv(h="9"))
    damped = run_json(capsys, argv(h="30"))
    assert paper_h["isi"] == pytest.approx(default["isi"], rel=1e-9)
    assert damped["h"] == pytest.approx(30.0)
    assert damped["isi"] != pytest.approx(default["isi"], rel=1e-3)
    assert damped["q_final"] != default["q_final"]


def test_readable_summary(capsys):
    code, out, err = run(capsys, argv(UNBOUNDED))
    assert code == 0 and err == ""
    lines = out.strip().splitlines()
    assert 5 <= len(lines) <= 12
    text = out.lower()
    for word in ("unbounded", "gamma", "mu", "t = 2 s", "isi", "rmse(e)", "rmse(e')",
                 "settling time", "steps"):
        assert word in text, word
    # Values start in one column.
    starts = {len(line) - len(line.split("  ", 1)[1].lstrip()) for line in lines}
    assert len(starts) == 1


def test_help(capsys):
    code, out, _ = run(capsys, ["--help"])
    assert code == 0 and "simulate" in out and "batch" in out and "reproduce" in out
    code, out, _ = run(capsys, ["simulate", "--help"])
    assert code == 0
    for option in ("--controller", "--gamma", "--mu", "--q-initial", "--dq-initial", "--t-final", "--h", "--json",
                   "--param", "--reference", "--input-limit", "--csv", "--n-points"):
        assert option in out
    # the help's default for --third is the one CylindricalController uses (it once said "sin")
    assert f"(default: {CylindricalController.third})" in " ".join(out.split())
    assert CylindricalController.third == "sin_half"


def test_simulation_error_gives_status_1(capsys):
    code, out, err = run(capsys, argv(max_steps="5"))
    assert code == 1 and out == ""
    assert len(err.strip().splitlines()) == 1
    assert err.startswith("omnitrack: error: simulation failed")
    assert "--max-steps" in err


def test_reproduce_not_available(capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "omnitrack.book.export", None)  # import of it fails
    code, out, err = run(capsys, ["reproduce", "--out", "somewhere"])
    assert code == 1
    assert err.strip() == "omnitrack: error: reproduce is not available in this installation"


def test_reproduce_without_the_book_extra(capsys, monkeypatch):
    """Without pandas/matplotlib, reproduce says what to install before doing any work."""
    import importlib.util
    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "matplotlib" else real(name, *a))
    code, out, err = run(capsys, ["reproduce", "--out", "somewhere"])
    assert code == 1 and out == ""
    assert err.strip() == "omnitrack: error: reproduce needs the missing module 'matplotlib' (install omnitrack[book])"


@pytest.mark.parametrize("quiet", [False, True])
def test_reproduce_calls_run(capsys, monkeypatch, tmp_path, quiet):
    calls = []
    fake = types.ModuleType("omnitrack.book.export")

    def fake_run(out_dir, progress=True, *, written):
        calls.append((out_dir, progress))
        written.append(f"{out_dir}/a.csv")  # the CLI learns of each file as it is put in place
        return list(written)
    fake.run = fake_run
    fake.file_names = lambda: ["a.csv"]
    monkeypatch.setitem(sys.modules, "omnitrack.book.export", fake)
    code, out, err = run(capsys, ["reproduce", "--out", str(tmp_path)] + (["--quiet"] if quiet else []))
    assert code == 0 and err == ""
    assert calls == [(str(tmp_path), not quiet)]
    assert out == ("" if quiet else f"omnitrack: wrote 1 file(s) to {tmp_path}\n")


def test_subprocess_json():
    args = [sys.executable, "-m", "omnitrack"] + argv(dq_initial="-25,15,20") + ["--json"]
    proc = subprocess.run(args, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert "Traceback" not in proc.stderr
    record = json.loads(proc.stdout, parse_constant=_refuse_constant)
    result = omnitrack.simulate(omnitrack.BoundedController((32, 32, 1.5)), (101, -98, -2.21),
                                (-25, 15, 20), 3.0)
    assert record["isi"] == result.isi
    assert record["e_final"] == result.e_final.tolist()


# --------------------------------------------------------------------------- parameters, reference, input limit
def api_result(args, **keywords):
    """``omnitrack.simulate`` on the controller, state and horizon of the ``simulate`` ``args``."""
    opts = dict(zip(args[1::2], args[2::2]))
    mu = triple(opts["--mu"]) if "--mu" in opts else None
    controller = omnitrack.make_controller(opts["--controller"], triple(opts["--gamma"]), mu)
    return omnitrack.simulate(controller, triple(opts["--q-initial"]), triple(opts["--dq-initial"]),
                              float(opts["--t-final"]), **keywords)


def assert_same(record, result):
    for key in VECTOR_KEYS:
        assert record[key] == getattr(result, key).tolist(), key
    for key in SCALAR_KEYS + ("isi_feedforward", "isi_stabilizing"):
        assert record[key] == getattr(result, key), key
    assert record["solver"]["nsteps"] == result.stats.nsteps


def test_param_equals_replace(capsys):
    args = argv(UNBOUNDED, "--param", "d=0", "--param", "m0=30", "--param", "rho3=0.08")
    record = run_json(capsys, args)
    params = omnitrack.RobotParameters.paper().replace(d=0.0, m0=30.0, rho3=0.08)
    assert_same(record, api_result(args, params=params))
    assert record["param_changes"] == {"d": 0.0, "m0": 30.0, "rho3": 0.08}
    assert record["params"] == params.as_dict()
    # and the change is real: the paper's parameters give other numbers
    assert record["isi"] != run_json(capsys, argv(UNBOUNDED))["isi"]


def test_param_radius_keeps_cv_unless_h_is_given(capsys):
    """As in ``RobotParameters.replace``: h = 3 cv / (2 r^2) follows a changed r unless h is given."""
    moved = run_json(capsys, argv(BASE, "--param", "r=0.12"))
    assert moved["h"] == omnitrack.RobotParameters.paper().replace(r=0.12).h != 9.0
    kept = run_json(capsys, argv(BASE, "--param", "r=0.12", "--param", "h=9"))
    assert kept["h"] == 9.0
    assert_same(kept, api_result(argv(), params=omnitrack.RobotParameters.paper().replace(r=0.12, h=9.0)))


def test_param_h_is_the_same_as_h(capsys):
    by_param = run_json(capsys, argv(BASE, "--param", "h=30"))
    by_h = run_json(capsys, argv(h="30"))
    assert by_param == by_h
    assert by_param["param_changes"] == {"h": 30.0} and by_param["h"] == 30.0


def test_param_cu_changes_the_record_only(capsys):
    """cu scales the voltages only: the motion is the paper's, the record says cu = 2."""
    record = run_json(capsys, argv(BASE, "--param", "cu=2"))
    default = run_json(capsys, argv())
    assert record["params"]["cu"] == 2.0 and default["params"]["cu"] == 1.0
    assert record["isi"] == default["isi"] and record["q_final"] == default["q_final"]


def test_reference_paper_and_its_ellipse(capsys):
    default = run_json(capsys, argv())
    paper = run_json(capsys, argv(BASE, "--reference", "paper"))
    spelled = run_json(capsys, argv(BASE, "--reference", "ellipse=1,2,20,30,0.7853981633974483,10"))
    with_freq = run_json(capsys, argv(BASE, "--reference", "ellipse=1,2,20,30,0.7853981633974483,10,1"))
    for record in (paper, spelled, with_freq):
        assert {k: v for k, v in record.items() if k != "reference"} == \
               {k: v for k, v in default.items() if k != "reference"}
    assert default["reference"]["spec"] == "paper"
    expected = omnitrack.HarmonicReference.paper()
    for record in (default, spelled):
        assert record["reference"]["offset"] == list(expected.offset)
        assert record["reference"]["frequency"] == list(expected.frequency)
    assert spelled["reference"]["spec"] == "ellipse=1,2,20,30,0.7853981633974483,10"


def test_reference_ellipse_equals_api(capsys):
    args = argv(BASE, "--reference", "ellipse=-3,4,10,5,0.5,-1,0.5")
    record = run_json(capsys, args)
    reference = omnitrack.HarmonicReference.ellipse(center=(-3, 4), semi_axes=(10, 5), angle0=0.5,
                                                    angular_rate=-1.0, frequency=0.5)
    assert_same(record, api_result(args, reference=reference))
    assert record["reference"]["rate"] == [0.0, 0.0, -1.0]
    assert record["reference"]["amplitude"][:2] == [10.0, 5.0]


def test_input_limit_equals_api(capsys):
    args = argv(BASE, "--input-limit", "300")
    record = run_json(capsys, args)
    result = api_result(args, input_limit=300.0)
    assert_same(record, result)
    assert record["input_limit"] == 300.0
    assert run_json(capsys, argv())["input_limit"] is None
    assert record["isi"] != run_json(capsys, argv())["isi"]  # the limit is active on this run


def test_readable_summary_names_the_new_inputs(capsys):
    code, out, err = run(capsys, argv(BASE, "--param", "d=0", "--reference", "ellipse=0,0,10,10,0,1",
                                      "--input-limit", "250"))
    assert code == 0 and err == ""
    text = " ".join(out.split())
    assert "parameters (4.1) with d = 0" in text
    assert "reference ellipse 0,0,10,10,0,1" in text
    assert "input limit |U_j| <= 250 N" in text
    code, out, _ = run(capsys, argv())
    assert "reference the ellipse (4.2)" in " ".join(out.split())
    assert "parameters" not in out and "input limit" not in out


# --------------------------------------------------------------------------- --csv
def read_series(path):
    import csv
    with open(path, newline="") as handle:
        rows = list(csv.reader(handle))
    return rows[0], [[float(v) for v in row] for row in rows[1:]]


def series_of(result):
    blocks = [result.t[:, None], result.q, result.dq, result.e, result.de, result.U]
    if np.isfinite(result.input_limit):
        blocks.append(result.U_applied)
    return np.concatenate(blocks, axis=1).tolist()


SERIES = ["t", "q1", "q2", "q3", "dq1", "dq2", "dq3", "e1", "e2", "e3", "de1", "de2", "de3", "U1", "U2", "U3"]


def test_csv_equals_api(capsys, tmp_path):
    path = tmp_path / "run.csv"
    args = argv(UNBOUNDED, "--csv", str(path), "--n-points", "7")
    record = run_json(capsys, args)
    result = api_result(args, n_points=7)
    assert_same(record, result)
    header, rows = read_series(path)
    assert header == SERIES
    assert rows == series_of(result)  # every value read back as the same float
    assert [row[0] for row in rows] == np.linspace(0.0, 2.0, 7).tolist()
    assert record["csv"] == str(path) and record["n_points"] == 7


def test_csv_under_input_limit_has_the_applied_inputs(capsys, tmp_path):
    path = tmp_path / "run.csv"
    args = argv(BASE, "--csv", str(path), "--n-points", "4", "--input-limit", "300")
    code, out, err = run(capsys, args)
    assert code == 0 and err == ""
    assert f"4 times written to {path}" in out
    header, rows = read_series(path)
    assert header == SERIES + ["U1_applied", "U2_applied", "U3_applied"]
    result = api_result(args, n_points=4, input_limit=300.0)
    assert rows == series_of(result)
    applied = [row[16:] for row in rows]
    assert max(abs(v) for row in applied for v in row) == 300.0  # the limit is reached, and held
    assert rows[0][13] > 300.0  # U1 commanded at t = 0 is past it


def test_csv_default_grid(capsys, tmp_path):
    path = tmp_path / "run.csv"
    record = run_json(capsys, argv(BASE, "--csv", str(path)))
    header, rows = read_series(path)
    assert len(rows) == 2001 == record["n_points"]
    assert rows[0][0] == 0.0 and rows[-1][0] == 3.0
    assert rows[-1][1:4] == record["q_final"]


def test_csv_not_writable_is_refused_before_the_run(capsys, monkeypatch, tmp_path):
    import omnitrack.simulation
    monkeypatch.setattr(omnitrack.simulation, "simulate", lambda *a, **k: pytest.fail("the run started"))
    for path, reason in ((tmp_path / "missing" / "run.csv", "does not exist"), (tmp_path, "is a directory")):
        code, out, err = run(capsys, argv(BASE, "--csv", str(path)))
        assert code == 1 and out == ""
        assert len(err.splitlines()) == 1 and err.startswith("omnitrack: error: cannot write --csv")
        assert reason in err


def test_csv_to_a_device_is_refused_before_the_run(capsys, monkeypatch):
    """/dev/full is no file to replace: refused before the run (it was written to, and failed, after it)."""
    import omnitrack.simulation
    monkeypatch.setattr(omnitrack.simulation, "simulate", lambda *a, **k: pytest.fail("the run started"))
    code, out, err = run(capsys, argv(BASE, "--csv", "/dev/full", "--n-points", "3"))
    assert code == 1 and out == ""
    assert err.strip() == ("omnitrack: error: cannot write --csv '/dev/full': it is a character device, "
                           "expected a regular file")


def test_out_of_memory_gives_status_1(capsys, monkeypatch, tmp_path):
    import omnitrack.simulation

    def no_memory(*args, **kwargs):
        raise MemoryError
    monkeypatch.setattr(omnitrack.simulation, "simulate", no_memory)
    code, out, err = run(capsys, argv(BASE, "--csv", str(tmp_path / "run.csv"), "--n-points", "100000000000"))
    assert code == 1 and out == ""
    assert len(err.splitlines()) == 1 and "not enough memory" in err and "--n-points" in err
    assert list(tmp_path.iterdir()) == []  # neither the file nor its temporary file


# --------------------------------------------------------------------------- bad input
BAD = [
    # (arguments, option the message must name)
    (argv(controller="foo"), "--controller"),
    (argv(controller=""), "--controller"),
    (argv(gamma="1,2"), "--gamma"),
    (argv(gamma="1,2,3,4"), "--gamma"),
    (argv(gamma="1,,3"), "--gamma"),
    (argv(gamma="a,b,c"), "--gamma"),
    (argv(gamma="nan,1,1"), "--gamma"),
    (argv(gamma="1,inf,1"), "--gamma"),
    (argv(gamma="-1,1,1"), "--gamma"),
    (argv(gamma="0,1,1"), "--gamma"),
    (argv(UNBOUNDED, mu="1,2"), "--mu"),
    (argv(UNBOUNDED, mu="1,x,2"), "--mu"),
    (argv(UNBOUNDED, mu="1,-2,3"), "--mu"),
    (argv(UNBOUNDED, mu="1,nan,3"), "--mu"),
    (argv(UNBOUNDED, drop=["--mu"]), "--mu"),
    (argv(mu="1,1,1"), "--mu"),
    (argv(controller="cylindrical", mu="1,1,1"), "--mu"),
    (argv(q_initial="1,2"), "--q-initial"),
    (argv(q_initial="x,y,z"), "--q-initial"),
    (argv(q_initial="1,nan,3"), "--q-initial"),
    (argv(dq_initial="1,2,3,4"), "--dq-initial"),
    (argv(dq_initial="-inf,2,3"), "--dq-initial"),
    (argv(q_initial="1e300,0,0"), "--q-initial"),
    (argv(dq_initial="0,-2e12,0"), "--dq-initial"),
    (argv(t_final="0"), "--t-final"),
    (argv(t_final="-1"), "--t-final"),
    (argv(t_final="abc"), "--t-final"),
    (argv(t_final="nan"), "--t-final"),
    (argv(t_final="inf"), "--t-final"),
    (argv(h="-1"), "--h"),
    (argv(h="nan"), "--h"),
    (argv(h="soft"), "--h"),
    (argv(rtol="0"), "--rtol"),
    (argv(rtol="-1e-8"), "--rtol"),
    (argv(rtol="1e-16"), "--rtol"),
    (argv(atol="nan"), "--atol"),
    (argv(atol="tight"), "--atol"),
    (argv(third="cos"), "--third"),
    (argv(third="sin"), "--third"),
    (argv(controller="cylindrical", third="cos"), "--third"),
    (argv(max_steps="0"), "--max-steps"),
    (argv(max_steps="1.5"), "--max-steps"),
    (argv(drop=["--controller"]), "--controller"),
    (argv(drop=["--gamma"]), "--gamma"),
    (argv(drop=["--q-initial"]), "--q-initial"),
    (argv(drop=["--dq-initial"]), "--dq-initial"),
    (argv(drop=["--t-final"]), "--t-final"),
    (argv()[:-1], "--t-final"),
    (argv(BASE, "--frobnicate"), "--frobnicate"),
    (["reproduce"], "--out"),
    ([], "COMMAND"),
    (["bogus"], "bogus"),
    # --param
    (argv(BASE, "--param", "mass=3"), "--param"),
    (argv(BASE, "--param", "=3"), "--param"),
    (argv(BASE, "--param", "H=3"), "--param"),
    (argv(BASE, "--param", "m0"), "--param"),
    (argv(BASE, "--param", "m0:30"), "--param"),
    (argv(BASE, "--param", "m0="), "--param m0"),
    (argv(BASE, "--param", "m0=heavy"), "--param m0"),
    (argv(BASE, "--param", "m0=1,2"), "--param m0"),
    (argv(BASE, "--param", "m0=nan"), "--param m0"),
    (argv(BASE, "--param", "alpha=inf"), "--param alpha"),
    (argv(BASE, "--param", "m0=-1"), "--param m0"),
    (argv(BASE, "--param", "r=0"), "--param r"),
    (argv(BASE, "--param", "d=-0.1"), "--param d"),
    (argv(BASE, "--param", "cv=-1"), "--param cv"),
    (argv(BASE, "--param", "h=-1"), "--param h"),
    (argv(BASE, "--param", "h=1e400"), "--param h"),
    (argv(BASE, "--param", "m0=30", "--param", "m0=31"), "--param m0"),
    (argv(BASE, "--param", "h=30", h="30"), "--param h"),
    (argv(BASE, "--param", "cv=0.1", "--param", "h=3"), "--param cv"),
    (argv(BASE, "--param", "cv=0.1", h="3"), "--h"),
    (argv(BASE, "--param"), "--param"),
    # --reference
    (argv(BASE, "--reference", "circle"), "--reference"),
    (argv(BASE, "--reference", ""), "--reference"),
    (argv(BASE, "--reference", "ellipse"), "--reference"),
    (argv(BASE, "--reference", "paper=1"), "--reference"),
    (argv(BASE, "--reference", "ellipse=1,2,3"), "--reference"),
    (argv(BASE, "--reference", "ellipse=1,2,20,30,0,10,1,5"), "--reference"),
    (argv(BASE, "--reference", "ellipse=1,2,20,30,x,10"), "--reference"),
    (argv(BASE, "--reference", "ellipse=1,2,20,nan,0,10"), "--reference"),
    (argv(BASE, "--reference", "ellipse=1,2,20,30,0,inf"), "--reference"),
    (argv(BASE, "--reference", "ellipse=1,2,20,30,0,10,0"), "--reference"),
    (argv(BASE, "--reference", "ellipse=1,2,20,30,0,10,-1"), "--reference"),
    (argv(BASE, "--reference"), "--reference"),
    # --input-limit
    (argv(BASE, "--input-limit", "0"), "--input-limit"),
    (argv(BASE, "--input-limit", "-5"), "--input-limit"),
    (argv(BASE, "--input-limit", "nan"), "--input-limit"),
    (argv(BASE, "--input-limit", "inf"), "--input-limit"),
    (argv(BASE, "--input-limit", "lots"), "--input-limit"),
    # --csv, --n-points
    (argv(BASE, "--n-points", "10"), "--n-points"),
    (argv(BASE, "--csv", "/dev/null", "--n-points", "1"), "--n-points"),
    (argv(BASE, "--csv", "/dev/null", "--n-points", "0"), "--n-points"),
    (argv(BASE, "--csv", "/dev/null", "--n-points", "-3"), "--n-points"),
    (argv(BASE, "--csv", "/dev/null", "--n-points", "2.5"), "--n-points"),
    (argv(BASE, "--csv"), "--csv"),
]


@pytest.mark.parametrize("args, option", BAD, ids=[" ".join(a[1:]) [-60:] or "empty" for a, _ in BAD])
def test_bad_input(capsys, args, option):
    code, out, err = run(capsys, args)
    assert code == 2
    assert out == ""
    lines = err.splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("omnitrack: error: ")
    assert option in lines[0]


# --------------------------------------------------------------------------- --reference csv=FILE
def write_reference(path, t, q=None, header=("t", "q1", "q2", "q3")):
    """Samples of the ellipse (4.2) (or ``q``) at the times ``t``, as ``--reference csv=`` reads them."""
    import csv
    t = np.asarray(t, dtype=float)
    if q is None:
        q = omnitrack.HarmonicReference.paper().evaluate(t)[0]
    with open(path, "w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(header)
        writer.writerows(np.column_stack([t, q]).tolist())
    return str(path)


def test_reference_csv_equals_from_samples(capsys, tmp_path):
    t = np.linspace(0.0, 4.0, 401)
    path = write_reference(tmp_path / "ref.csv", t)
    args = argv(BASE, "--reference", f"csv={path}")
    record = run_json(capsys, args)
    q = omnitrack.HarmonicReference.paper().evaluate(t)[0]
    reference = omnitrack.SampledReference.from_samples(t, q)
    assert_same(record, api_result(args, reference=reference))
    assert record["reference"] == {"spec": f"csv={path}", "file": path, "samples": 401,
                                   "step": reference.step, "span": list(reference.span)}
    # the spline through samples of (4.2) every 10 ms follows (4.2) closely
    paper = run_json(capsys, argv())
    assert record["isi"] == pytest.approx(paper["isi"], rel=1e-6)
    assert record["e_final"] == pytest.approx(paper["e_final"], rel=1e-6)
    code, out, _ = run(capsys, args[:-2] + ["--reference", f"csv={path}"])
    assert code == 0 and f"sampled from {path} (401 samples every 0.01 s, quintic spline)" in " ".join(out.split())


def test_reference_csv_horizon_up_to_the_last_sample(capsys, tmp_path):
    path = write_reference(tmp_path / "ref.csv", np.linspace(0.0, 3.0, 301))
    assert run_json(capsys, argv(BASE, "--reference", f"csv={path}"))["t_final"] == 3.0


def test_reference_csv_horizon_equal_to_a_last_sample_off_the_float_grid(capsys, tmp_path):
    path = write_reference(tmp_path / "ref.csv", np.linspace(0.0, 2.0, 50))
    assert run_json(capsys, argv(BASE, "--reference", f"csv={path}", t_final="2"))["t_final"] == 2.0


def test_reference_csv_horizon_beyond_the_samples_is_refused_before_the_run(capsys, tmp_path, monkeypatch):
    import omnitrack.simulation
    path = write_reference(tmp_path / "ref.csv", np.linspace(0.0, 2.0, 201))
    monkeypatch.setattr(omnitrack.simulation, "simulate", lambda *a, **k: pytest.fail("the run started"))
    code, out, err = run(capsys, argv(BASE, "--reference", f"csv={path}"))
    assert code == 2 and out == ""
    assert err.strip() == (f"omnitrack: error: --t-final 3.0 goes beyond the end of --reference csv={path}, "
                           "whose samples end at t = 2.0 s; give samples up to at least T")


def test_csv_output_must_not_overwrite_the_reference(capsys, tmp_path):
    path = write_reference(tmp_path / "ref.csv", np.linspace(0.0, 4.0, 41))
    code, out, err = run(capsys, argv(BASE, "--reference", f"csv={path}", "--csv", path))
    assert code == 2 and out == ""
    assert err.strip() == f"omnitrack: error: --csv {path!r} is an input file of this command; write the output elsewhere"


T_GOOD = np.linspace(0.0, 4.0, 41)
BAD_REFERENCES = [
    # (times, positions or None, header, what the message must say)
    (T_GOOD, None, ("t", "q1", "q2"), "lacks the column 'q3'"),
    (T_GOOD, np.zeros((41, 4)), ("t", "q1", "q2", "q3", "q4"), "unknown column 'q4'"),
    (T_GOOD, None, ("time", "q1", "q2", "q3"), "unknown column 'time'"),
    (T_GOOD[:5], None, ("t", "q1", "q2", "q3"), "has 5 rows; a sampled reference needs at least 6"),
    (T_GOOD + 1.0, None, ("t", "q1", "q2", "q3"), "column t must start at 0"),
    (np.r_[0.0, 0.1, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 4.0], None, ("t", "q1", "q2", "q3"), "column t must be uniformly spaced"),
    (-T_GOOD, None, ("t", "q1", "q2", "q3"), "column t must be uniformly spaced and increasing"),
    (T_GOOD, np.where(np.arange(41)[:, None] == 7, np.nan, 1.0) * np.ones((41, 3)), ("t", "q1", "q2", "q3"),
     "row 8 (line 9), column q1: expected a finite number, got 'nan'"),
]


@pytest.mark.parametrize("t, q, header, message", BAD_REFERENCES, ids=[m[:40] for *_, m in BAD_REFERENCES])
def test_bad_reference_csv(capsys, tmp_path, t, q, header, message):
    if q is not None:
        q = q[:, :len(header) - 1]
    elif len(header) != 4:
        q = omnitrack.HarmonicReference.paper().evaluate(t)[0][:, :len(header) - 1]
    path = write_reference(tmp_path / "ref.csv", t, q, header)
    code, out, err = run(capsys, argv(BASE, "--reference", f"csv={path}", t_final="2"))
    assert code == 2 and out == ""
    lines = err.splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith(f"omnitrack: error: --reference csv={path}") and message in lines[0], err


def test_empty_reference_csv(capsys, tmp_path):
    path = tmp_path / "ref.csv"
    path.write_text("")
    code, out, err = run(capsys, argv(BASE, "--reference", f"csv={path}"))
    assert code == 2 and out == ""
    assert err.strip() == (f"omnitrack: error: --reference csv={path} is empty; expected a header row t,q1,q2,q3 "
                           "and one row per sample")


@pytest.mark.parametrize("spec, message", [
    ("csv=", "--reference csv= needs a file name"),
    ("csv=/nonexistent/ref.csv", "--reference csv=/nonexistent/ref.csv cannot be read: No such file"),
    ("csv", "--reference must be paper, ellipse=CX,CY,AX,AY,PSI0,RATE[,FREQ] or csv=FILE"),
])
def test_bad_reference_csv_spec(capsys, spec, message):
    code, out, err = run(capsys, argv(BASE, "--reference", spec))
    assert code == 2 and out == ""
    assert len(err.splitlines()) == 1 and message in err, err


def test_a_reader_that_stops_early_gets_no_traceback(tmp_path):
    """`python -m omnitrack simulate ... | head -c 1`: the CLI's output outgrows the pipe after the
    reader has gone; it exits with status 1 and writes no traceback."""
    script = tmp_path / "big.py"
    script.write_text("import sys, omnitrack.cli as cli, omnitrack.cli._simulate as simulate_command\n"
                      "simulate_command._readable_summary = lambda summary, inputs: 'x' * 10_000_000\n"
                      "sys.exit(cli.main(sys.argv[1:]))\n")
    args = [sys.executable, str(script)] + argv(BASE, t_final="0.5")
    pipeline = subprocess.run(" ".join(f"'{a}'" for a in args) + " | head -c 1 >/dev/null; exit ${PIPESTATUS[0]}",
                              shell=True, executable="/bin/bash", capture_output=True, text=True, timeout=120)
    assert "Traceback" not in pipeline.stderr and pipeline.returncode == 1, pipeline.stderr


def test_the_options_that_take_a_value_are_those_the_parsers_declare():
    """attach_negative_values keeps its own list of the value-taking options (it runs before
    argparse); it must be exactly the long options of the commands' parsers that take a value."""
    import argparse

    from omnitrack.cli import _parser

    declared = set()
    for action in _parser.build_parser()._actions:  # argparse offers no public walk of subparsers
        if isinstance(action, argparse._SubParsersAction):
            for sub in action.choices.values():
                declared |= {option for a in sub._actions if a.nargs != 0
                             for option in a.option_strings if option.startswith("--")}
    assert set(_parser._VALUE_OPTIONS) == declared
