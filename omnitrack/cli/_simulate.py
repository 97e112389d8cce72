"""``simulate``: one closed-loop run, its summary printed (readable, or one JSON object).

With ``--csv FILE`` the run is also sampled on ``--n-points`` equally spaced times and written
to FILE (the columns of :meth:`omnitrack.simulation.SimulationResult.to_frame`); the file is
checked and prepared before the run and put in place only when complete.
"""
from __future__ import annotations

import json

import numpy as np

from ._errors import EXIT_STATUS, OPTION_OF, UsageError, cli_message, error_line
from ._io import cell, check_output, json_safe, unchanged, write_csv
from ._options import add_controller_options, add_run_options, count, run_inputs, simulate_keywords, triple
from ._references import input_files
from ._signals import interrupted

# The columns of the --csv time series; the applied inputs only under --input-limit.
_SERIES_COLUMNS = ("t",) + tuple(f"{name}{j}" for name in ("q", "dq", "e", "de", "U") for j in (1, 2, 3))
_APPLIED_COLUMNS = ("U1_applied", "U2_applied", "U3_applied")


def add_parser(commands) -> None:
    """Add ``simulate`` and its options to ``commands``, the subparsers of the command line."""
    sim = commands.add_parser(
        "simulate", allow_abbrev=False, help="run one closed-loop simulation",
        description="Simulate the robot (2.6) with the parameters (4.1) tracking the ellipse (4.2) "
                    "(or the --reference) under one controller, and print the final errors and the "
                    "indices of Sect. 4.",
        epilog="Vectors are three comma-separated numbers, e.g. --q-initial 101,-98,-2.21. " + EXIT_STATUS)
    add_controller_options(sim)
    sim.add_argument("--q-initial", required=True, metavar="X,Y,PSI",
                     help="initial configuration q(0): m, m, rad")
    sim.add_argument("--dq-initial", required=True, metavar="VX,VY,W",
                     help="initial rate q'(0): m/s, m/s, rad/s")
    add_run_options(sim)
    sim.add_argument("--csv", metavar="FILE",
                     help="also write the time series t, q, dq, e, de, U (and U_applied under "
                          "--input-limit) to FILE")
    sim.add_argument("--n-points", metavar="N", dest="n_points",
                     help="number of equally spaced times of --csv, >= 2 (default: 2001)")
    sim.add_argument("--json", action="store_true", help="print one JSON object")
    sim.set_defaults(handler=run)


def run(args) -> int:
    """Run ``simulate`` for the parsed ``args``; returns the exit status."""
    inputs = _simulate_inputs(args)
    inputs["csv"] = args.csv
    target = check_output(args.csv, "--csv", input_files(inputs)) if args.csv is not None else None
    try:
        return _simulate_into(args, inputs, target)
    except KeyboardInterrupt as exc:
        if target is None:
            raise
        if target.committed:
            raise interrupted(exc, f"after the run; {target.name} was written") from None
        raise interrupted(exc, f"during the run; {target.name} not written ({unchanged(target)})") from None
    finally:
        if target is not None:
            target.discard()


def _simulate_inputs(args) -> dict:
    """Check the ``simulate`` options and turn them into the arguments of the run."""
    q_initial, dq_initial = _state_option(args, "q_initial"), _state_option(args, "dq_initial")
    inputs = run_inputs(args)
    # Without --csv no time series is needed: the summary comes from the integrated indices.
    inputs.update(q_initial=q_initial, dq_initial=dq_initial, n_points=None)
    if args.n_points is not None:
        if args.csv is None:
            raise UsageError("--n-points sets the times of --csv; give --csv FILE too")
        inputs["n_points"] = count(args.n_points, "n_points", minimum=2)
    elif args.csv is not None:
        inputs["n_points"] = 2001
    return inputs


def _state_option(args, option: str):
    """The initial state ``--q-initial`` or ``--dq-initial``, within the simulator's blow-up bound."""
    from ..simulation import DEFAULT_BLOWUP

    values = triple(getattr(args, option), option)
    if max(abs(v) for v in values) > DEFAULT_BLOWUP:
        raise UsageError(f"{OPTION_OF[option]} must lie within +-{DEFAULT_BLOWUP:g} in every component "
                         f"(the simulator's blow-up bound), got {getattr(args, option)!r}")
    return values


def _simulate_into(args, inputs: dict, target) -> int:
    """The run of ``simulate``, its ``--csv`` written into the prepared ``target`` (or None)."""
    from ..simulation import SimulationError, simulate

    try:
        result = simulate(inputs["controller"], inputs["q_initial"], inputs["dq_initial"], inputs["t_final"],
                          n_points=inputs["n_points"] if inputs["n_points"] is not None else 0,
                          **simulate_keywords(inputs))
    except SimulationError as exc:
        unwritten = f" ({target.label} not written; {unchanged(target)})" if target is not None else ""
        error_line(f"{cli_message(exc)}{unwritten}")
        return 1
    except (ValueError, TypeError) as exc:
        raise UsageError(cli_message(exc)) from None
    if target is not None:
        header, rows = _series_rows(result)
        write_csv(target, header, rows)
    summary = result.summary()
    if args.json:
        record = dict(summary, q_initial=list(inputs["q_initial"]), dq_initial=list(inputs["dq_initial"]),
                      param_changes=inputs["param_changes"], params=result.params.as_dict(),
                      reference=inputs["reference_record"])
        if args.csv is not None:
            record.update(csv=args.csv, n_points=inputs["n_points"])
        print(json.dumps(json_safe(record), allow_nan=False))
    else:
        print(_readable_summary(summary, inputs))
    return 0


def _series_rows(result):
    """The rows of the ``--csv`` time series of ``result``, and its header."""
    blocks = [result.t[:, None], result.q, result.dq, result.e, result.de, result.U]
    header = list(_SERIES_COLUMNS)
    if np.isfinite(result.input_limit):
        blocks.append(result.U_applied)
        header += _APPLIED_COLUMNS
    table = np.concatenate(blocks, axis=1)
    return header, ([cell(v) for v in row] for row in table)


def _vector_text(values) -> str:
    """``(a, b, c)``, each to six significant digits."""
    return "(" + ", ".join(f"{v:.6g}" for v in values) + ")"


def _reference_text(record: dict) -> str:
    """The reference of the run in words, from its record."""
    spec = record["spec"]
    if spec == "paper":
        return "the ellipse (4.2)"
    if spec.startswith("csv="):
        return (f"sampled from {record['file']} ({record['samples']} samples every {record['step']:g} s, "
                f"quintic spline)")
    return f"ellipse {spec.partition('=')[2]} (CX,CY,AX,AY,PSI0,RATE[,FREQ])"


def _readable_summary(summary: dict, inputs: dict) -> str:
    """The summary printed without ``--json``: one labelled line per item, the labels aligned."""
    ctrl = summary["controller"]
    gains = ", ".join(f"{key} = {_vector_text(ctrl[key])}" for key in ("gamma", "mu", "kp", "kd") if key in ctrl)
    if "third" in ctrl:
        gains += f", third = {ctrl['third']}"
    solver = summary["solver"]
    t_settle = summary["t_settle"]
    settle = (f"{t_settle:.6g} s (||e|| < {summary['settle_tol']:g} from then on)" if t_settle is not None
              else f"not settled (||e|| >= {summary['settle_tol']:g} at T)")
    rows = [
        ("controller", f"{ctrl['controller']} {ctrl['equation']}, {gains}"),
        ("horizon", f"T = {summary['t_final']:g} s, h = {summary['h']:.6g} N s/m, "
                    f"q(0) = {_vector_text(inputs['q_initial'])}, q'(0) = {_vector_text(inputs['dq_initial'])}"),
        ("reference", _reference_text(inputs["reference_record"])),
    ]
    changes = {k: v for k, v in inputs["param_changes"].items() if k != "h"}
    if changes:
        rows.append(("parameters", "(4.1) with " + ", ".join(f"{k} = {v:g}" for k, v in changes.items())))
    if inputs["input_limit"] is not None:
        rows.append(("input limit", f"|U_j| <= {inputs['input_limit']:g} N"))
    rows += [
        ("e(T)", _vector_text(summary["e_final"])),
        ("e'(T)", _vector_text(summary["de_final"])),
        ("ISI", f"{summary['isi']:.7e}"),
        ("RMSE(e)", f"{summary['rmse_e']:.7g}"),
        ("RMSE(e')", f"{summary['rmse_de']:.7g}"),
        ("settling time", settle),
        ("solver", f"{solver['backend']}, {solver['nsteps']} steps ({solver['nrejected']} rejected), "
                   f"{solver['nfev']} evaluations, rtol = {solver['rtol']:g}, atol = {solver['atol']:g}"),
    ]
    if inputs["n_points"] is not None:
        rows.append(("time series", f"{inputs['n_points']} times written to {inputs['csv']}"))
    width = max(len(label) for label, _ in rows)
    return "\n".join(f"{label:<{width}}  {text}" for label, text in rows)
