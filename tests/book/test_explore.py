"""The live explorer of the results chapters (omnitrack.book.explore)."""
import numpy as np
import pytest

from omnitrack import simulate
from omnitrack.book import paper
from omnitrack.book.explore import GAIN_SCALES, Explorer, explore, live_session


def test_live_session_follows_the_jupyter_server_variable(monkeypatch):
    """Jupyter's server sets JPY_SESSION_NAME for a notebook's kernel; nbclient does not."""
    monkeypatch.delenv("OMNITRACK_WIDGETS", raising=False)
    monkeypatch.delenv("JPY_SESSION_NAME", raising=False)
    assert not live_session()
    monkeypatch.setenv("JPY_SESSION_NAME", "book/06_bounded.ipynb")
    assert live_session()   # the parent of this test process is not nbconvert
    monkeypatch.setenv("OMNITRACK_WIDGETS", "0")
    assert not live_session()


def test_static_execution_gets_a_precomputed_figure_not_widgets():
    """Without a live front end the explorer is matplotlib's JavaScript animation over the gain
    scales: one frame per scale, the paper's gains among them (its ISI that of the set-up), no
    network resource, and small enough for a page."""
    shown = explore("fig5-7", live=False)
    html = shown._repr_html_()
    assert "gains scaled by 0.125, 0.25, 0.5, 1, 2, 4, 8" in repr(shown).replace("every gain scaled", "gains scaled")
    assert html.count("data:image/png;base64") == len(GAIN_SCALES) and 'type="range"' in html
    assert "http://" not in html and "https://" not in html and len(html) < 1_500_000
    setup = paper.SETUPS["fig5-7"]
    direct = simulate(setup.controller, setup.q_initial, setup.dq_initial, setup.t_final, n_points=2,
                      rtol=1e-8, atol=1e-8)
    assert shown.isi[GAIN_SCALES.index(1.0)] == pytest.approx(direct.isi, rel=1e-12)
    assert shown.isi[0] != shown.isi[-1]
    with pytest.raises(ValueError, match="`scales` must be positive"):
        Explorer("fig5-7").static(scales=(0.0,))


@pytest.mark.parametrize("key", list(paper.SETUPS))
def test_defaults_reproduce_the_paper_setup(key):
    """At its defaults the explorer runs exactly the set-up of omnitrack.book.paper (same controller, start)."""
    ex = Explorer(key, rtol=1e-10)
    res, fig = ex.update(**ex.defaults)
    setup = paper.SETUPS[key]
    assert ex.controller(**{k: v for k, v in ex.defaults.items() if k.startswith(("gamma", "mu"))}) == setup.controller
    direct = simulate(setup.controller, setup.q_initial, setup.dq_initial, setup.t_final, n_points=2)
    assert res.isi == pytest.approx(direct.isi, rel=1e-9)
    np.testing.assert_allclose(res.q[0], setup.q_initial)
    assert len(fig.axes) == 2 and fig._repr_png_()[:4] == b"\x89PNG"


def test_changing_a_slider_redraws(monkeypatch):
    """Moving a slider re-runs the simulation with the slider's value."""
    ex = Explorer("fig2-4")
    w = ex.widget()
    calls = []
    real = ex.update

    def spy(**values):
        calls.append(values)
        return real(**values)

    monkeypatch.setattr(ex, "update", spy)
    slider = w.children[0].children[0]
    slider.value = slider.value * 2
    assert len(calls) == 1 and calls[0]["gamma12"] == pytest.approx(slider.value)


def test_error_scale_and_damping_are_applied():
    ex = Explorer("fig5-7")
    res, _ = ex.update(**{**ex.defaults, "error_scale": 0.5, "h": 70.0, "t_final": 5.0})
    e0 = np.asarray(paper.SETUPS["fig5-7"].q_initial) - res.reference.evaluate(0.0)[0]
    np.testing.assert_allclose(res.e[0], 0.5 * e0)
    assert res.params.h == pytest.approx(70.0)


def test_unknown_setup_is_refused():
    with pytest.raises(ValueError, match="`key` must be one of"):
        Explorer("fig99")
