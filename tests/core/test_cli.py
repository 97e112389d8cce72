"""The command line ``python -m omnitrack``: output, agreement with the API, and bad input."""
from __future__ import annotations

import json
import subprocess
import sys
import types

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
    assert code == 0 and "simulate" in out and "reproduce" in out
    code, out, _ = run(capsys, ["simulate", "--help"])
    assert code == 0
    for option in ("--controller", "--gamma", "--mu", "--q-initial", "--dq-initial", "--t-final", "--h", "--json"):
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
    fake.run = lambda out_dir, progress=True: calls.append((out_dir, progress)) or [f"{out_dir}/a.csv"]
    monkeypatch.setitem(sys.modules, "omnitrack.book.export", fake)
    code, out, err = run(capsys, ["reproduce", "--out", str(tmp_path)] + (["--quiet"] if quiet else []))
    assert code == 0 and err == ""
    assert calls == [(str(tmp_path), not quiet)]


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
