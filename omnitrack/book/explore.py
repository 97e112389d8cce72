"""Live exploration of the paper's set-ups in Jupyter: sliders that re-simulate and redraw.

:func:`explore` returns ipywidgets controls for the gains, the damping h and the size of the initial
error of one of the section-4 set-ups (``omnitrack.book.paper.SETUPS``). Every change re-runs the
simulation (compiled, a few milliseconds) and redraws the path and the tracking error, well within
a second. When the chapter is executed without a live Jupyter front end (the book build, nbval, a
script), :func:`explore` returns a precomputed interactive figure instead
(:meth:`Explorer.static`): the same two panels for a small grid of gain scales, played by
matplotlib's JavaScript animation, whose slider steps through the grid in the static HTML page,
served from the build with no network.

Imports ipywidgets and matplotlib when called; ``import omnitrack`` does not.
"""
from __future__ import annotations

import dataclasses
import os

import numpy as np

from ..controllers import UnboundedController
from ..parameters import RobotParameters
from .paper import SETUPS
from ..reference import HarmonicReference

__all__ = ["Explorer", "StaticExplorer", "explore", "live_session", "GAIN_SCALES"]

#: The gain scales the static explorer precomputes: every gain of the set-up times each factor.
GAIN_SCALES = (0.125, 0.25, 0.5, 1.0, 2.0, 4.0, 8.0)


def live_session() -> bool:
    """Whether this kernel serves an open notebook in a Jupyter front end.

    Jupyter's server sets ``JPY_SESSION_NAME`` for the kernels of its sessions; nbclient (the
    book build, nbval) does not. ``jupyter nbconvert --execute`` sets it too, so a kernel whose
    parent process is nbconvert does not count as live. ``OMNITRACK_WIDGETS=1`` or ``0``
    overrides the detection.
    """
    forced = os.environ.get("OMNITRACK_WIDGETS")
    if forced in ("0", "1"):
        return forced == "1"
    if not os.environ.get("JPY_SESSION_NAME"):
        return False
    try:
        import psutil

        parent = " ".join(psutil.Process(os.getppid()).cmdline())
    except Exception:  # no psutil, or the parent cannot be inspected: trust the variable
        return True
    return "nbconvert" not in parent


class StaticExplorer:
    """A precomputed interactive figure: the explorer's panels over a grid of gain scales.

    Its HTML is matplotlib's JavaScript animation (frames embedded as images, a slider and
    buttons to step through them), self-contained; its text says what the frames hold.
    """

    def __init__(self, key: str, scales, html: str, isi: tuple):
        self.key, self.scales, self.html, self.isi = key, tuple(scales), html, tuple(isi)
        self.text = (f"The set-up `{key}` with every gain scaled by "
                     + ", ".join(f"{s:g}" for s in self.scales)
                     + " (the slider steps through them); in Jupyter, live controls for the gains, "
                       "the damping h and the initial error.")

    def __repr__(self) -> str:
        return self.text

    def _repr_html_(self) -> str:
        return (f'<div class="omnitrack-explorer"><p><em>{self.text}</em></p>{self.html}</div>')


@dataclasses.dataclass
class Explorer:
    """A section-4 set-up with adjustable gains, damping and initial error.

    Parameters
    ----------
    key : str
        A key of ``omnitrack.book.paper.SETUPS`` (``"fig2-4"``, ``"fig5-7"``, ``"fig8-10"``, ``"fig11-12"``).
    rtol : float
        Tolerance of the re-simulations (1e-8 is ample for the eye and keeps a redraw fast).

    Examples
    --------
    >>> ex = Explorer("fig5-7")
    >>> res, fig = ex.update(gamma12=32.0, gamma3=1.5, h=9.0, error_scale=1.0, t_final=120.0)
    >>> res.controller.gamma, res.params.h, len(fig.axes)
    ((32.0, 32.0, 1.5), 9.0, 2)
    """

    key: str = "fig5-7"
    rtol: float = 1e-8

    def __post_init__(self) -> None:
        if self.key not in SETUPS:
            raise ValueError(f"`key` must be one of {', '.join(SETUPS)}, got {self.key!r}.")
        self.setup = SETUPS[self.key]
        ref = HarmonicReference.paper()
        q_ref, dq_ref, _ = ref.evaluate(0.0)
        self._reference = ref
        self._start = (np.asarray(q_ref), np.asarray(dq_ref))
        self._error0 = (np.asarray(self.setup.q_initial) - q_ref, np.asarray(self.setup.dq_initial) - dq_ref)

    @property
    def defaults(self) -> dict:
        """The paper's values of the adjustable quantities for this set-up."""
        c = self.setup.controller
        out = {"gamma12": c.gamma[0], "gamma3": c.gamma[2], "h": RobotParameters.paper().h,
               "error_scale": 1.0, "t_final": self.setup.t_final}
        if isinstance(c, UnboundedController):
            out.update(mu12=c.mu[0], mu3=c.mu[2])
        return out

    def controller(self, gamma12: float, gamma3: float, mu12: float | None = None, mu3: float | None = None):
        """The set-up's controller type with the given gains."""
        c = self.setup.controller
        gamma = (gamma12, gamma12, gamma3)
        if isinstance(c, UnboundedController):
            return UnboundedController(gamma, (c.mu[0] if mu12 is None else mu12,) * 2
                                       + (c.mu[2] if mu3 is None else mu3,))
        return dataclasses.replace(c, gamma=gamma)

    def update(self, *, gamma12: float, gamma3: float, h: float, error_scale: float, t_final: float,
               mu12: float | None = None, mu3: float | None = None):
        """Re-simulate with these values; return the result and a figure (path and error norm)."""
        from .plotting.inline import InlineFigure
        from ..simulation import simulate

        ctrl = self.controller(gamma12, gamma3, mu12, mu3)
        q_initial = self._start[0] + error_scale * self._error0[0]
        dq_initial = self._start[1] + error_scale * self._error0[1]
        res = simulate(ctrl, q_initial, dq_initial, t_final, params=RobotParameters.paper().with_damping(h),
                       rtol=self.rtol, atol=self.rtol, n_points=1501)
        fig = InlineFigure(figsize=(10.0, 4.0), layout="constrained")
        ax_path, ax_err = fig.subplots(1, 2)
        q_ref = self._reference.evaluate(res.t)[0]
        ax_path.plot(q_ref[:, 0], q_ref[:, 1], color="black", lw=0.9, label="Reference")
        ax_path.plot(res.q[:, 0], res.q[:, 1], "--", color="tab:blue", lw=1.4, label="Response")
        ax_path.set(xlabel="x, m", ylabel="y, m", aspect="equal")
        ax_path.legend(loc="best")
        norm = np.linalg.norm(res.e, axis=1)
        ax_err.semilogy(res.t, np.maximum(norm, 1e-12), color="tab:blue")
        ax_err.axhline(res.settle_tol, color="gray", lw=0.8, ls=":")
        ax_err.set(xlabel="time, s", ylabel=r"$\|e\|$, m and rad",
                   title=f"ISI = {res.isi:.6g} N²·s, RMSE(e) = {res.rmse_e:.4g}")
        return res, fig

    def static(self, scales=GAIN_SCALES, *, dpi: int = 60) -> StaticExplorer:
        """The two panels of :meth:`update` for each gain scale in ``scales`` (every gain of the
        set-up times the factor; damping, start and horizon the paper's), as one interactive figure.
        """
        import matplotlib

        matplotlib.use("Agg", force=False)
        import matplotlib.pyplot as plt
        from matplotlib.animation import FuncAnimation

        from ..simulation import simulate
        from .plotting.offline import offline_jshtml

        scales = tuple(float(s) for s in scales)
        if not scales or any(not (s > 0 and np.isfinite(s)) for s in scales):
            raise ValueError(f"`scales` must be positive finite factors, got {scales!r}.")
        d = self.defaults
        runs = []
        for s in scales:
            ctrl = self.controller(s * d["gamma12"], s * d["gamma3"],
                                   None if "mu12" not in d else s * d["mu12"], None if "mu3" not in d else s * d["mu3"])
            runs.append(simulate(ctrl, self.setup.q_initial, self.setup.dq_initial, d["t_final"],
                                 rtol=self.rtol, atol=self.rtol, n_points=1201))
        fig, (ax_path, ax_err) = plt.subplots(1, 2, figsize=(9.0, 3.6), layout="constrained", dpi=dpi)
        q_ref = self._reference.evaluate(runs[0].t)[0]
        ax_path.plot(q_ref[:, 0], q_ref[:, 1], color="black", lw=0.9, label="reference")
        (path,) = ax_path.plot([], [], "--", color="tab:blue", lw=1.2, label="response")
        every = np.concatenate([np.vstack([r.q[:, :2] for r in runs]), q_ref[:, :2]])
        pad = 0.05 * (every.max(axis=0) - every.min(axis=0))
        ax_path.set(xlabel="x, m", ylabel="y, m", aspect="equal",
                    xlim=(every[:, 0].min() - pad[0], every[:, 0].max() + pad[0]),
                    ylim=(every[:, 1].min() - pad[1], every[:, 1].max() + pad[1]))
        ax_path.legend(loc="upper right", fontsize=8)
        norms = [np.maximum(np.linalg.norm(r.e, axis=1), 1e-12) for r in runs]
        (err,) = ax_err.plot(runs[0].t, norms[0], color="tab:blue")
        ax_err.set_yscale("log")
        ax_err.set_ylim(min(n.min() for n in norms) / 2, 2 * max(n.max() for n in norms))
        ax_err.set_xlim(0.0, d["t_final"])
        ax_err.axhline(runs[0].settle_tol, color="gray", lw=0.8, ls=":")
        ax_err.set(xlabel="time, s", ylabel=r"$\|e\|$, m and rad")
        title = fig.suptitle("")

        def draw(k):
            path.set_data(runs[k].q[:, 0], runs[k].q[:, 1])
            err.set_data(runs[k].t, norms[k])
            title.set_text(f"gains × {scales[k]:g}: ISI = {runs[k].isi:.3g} N²·s, RMSE(e) = {runs[k].rmse_e:.3g}")
            return path, err, title

        anim = FuncAnimation(fig, draw, frames=len(runs), interval=900, blit=False)
        html = offline_jshtml(anim.to_jshtml(default_mode="once"))
        plt.close(fig)
        return StaticExplorer(self.key, scales, html, [r.isi for r in runs])

    def widget(self):
        """The ipywidgets controls with their live output."""
        import ipywidgets as W
        from IPython.display import display

        d = self.defaults
        sliders = {
            "gamma12": W.FloatLogSlider(value=d["gamma12"], base=10, min=-1.5, max=2.5, description="γ1 = γ2"),
            "gamma3": W.FloatLogSlider(value=d["gamma3"], base=10, min=-1.5, max=2.0, description="γ3"),
            "h": W.FloatLogSlider(value=d["h"], base=10, min=-0.5, max=2.3, description="h"),
            "error_scale": W.FloatLogSlider(value=1.0, base=10, min=-2, max=1, description="e(0) ×"),
            "t_final": W.FloatSlider(value=d["t_final"], min=10, max=300, step=10, description="T, s"),
        }
        if "mu12" in d:
            sliders["mu12"] = W.FloatLogSlider(value=d["mu12"], base=10, min=-1, max=2.5, description="μ1 = μ2")
            sliders["mu3"] = W.FloatLogSlider(value=d["mu3"], base=10, min=-1, max=2.5, description="μ3")
        for s in sliders.values():
            s.continuous_update = False
        out = W.Output()

        def redraw(_change=None):
            _, fig = self.update(**{k: s.value for k, s in sliders.items()})
            out.clear_output(wait=True)
            with out:
                display(fig)

        for s in sliders.values():
            s.observe(redraw, names="value")
        redraw()
        return W.VBox([W.HBox(list(sliders.values())[:3]), W.HBox(list(sliders.values())[3:]), out])


def explore(key: str = "fig5-7", *, live: bool | None = None):
    """Controls for a section-4 set-up in a live Jupyter session; a precomputed interactive figure
    elsewhere (:meth:`Explorer.static`).

    Parameters
    ----------
    key : str
        A key of ``omnitrack.book.paper.SETUPS``.
    live : bool, optional
        Force the widgets on or off; by default :func:`live_session` decides.
    """
    explorer = Explorer(key)
    if not (live_session() if live is None else live):
        return explorer.static()
    return explorer.widget()
