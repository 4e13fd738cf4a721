"""What the live-figures component sends is the figure plotly itself would send: the same traces
and layout, numbers for numbers (typed arrays decoded), NaN kept, plus only the keys it adds
(the zoom-keeping uirevisions; the template name dropped)."""

from __future__ import annotations

import base64
import json

import numpy as np
import pytest

from rlinf.core.config import TrainConfig
from rlinf.core.training import train
from rlinf.viz import figures
from ui.live_figures import figure_json

DTYPES = {"f8": np.float64, "f4": np.float32, "i1": np.int8, "i2": np.int16, "i4": np.int32, "u1": np.uint8}


def plain(obj):
    """Typed arrays decoded to lists of floats (NaN as None), so both encodings compare."""
    if isinstance(obj, dict) and set(obj) >= {"dtype", "bdata"}:
        values = np.frombuffer(base64.b64decode(obj["bdata"]), dtype=DTYPES[obj["dtype"]]).astype(np.float64)
        if "shape" in obj:
            values = values.reshape([int(n) for n in obj["shape"].split(",")])
        return plain(values.tolist())
    if isinstance(obj, dict):
        return {k: plain(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [plain(v) for v in obj]
    if isinstance(obj, float):
        return None if np.isnan(obj) else obj
    return obj


def as_plotly_sends_it(fig) -> dict:
    return plain(json.loads(fig.to_json(validate=False)))


def trained(algo: str, episodes: int = 60):
    return train(TrainConfig(algo=algo, seeds=3, episodes=episodes), run_id=f"t-{algo}")


def live_figures_of(run) -> list:
    hist = run.history.view()
    hist.returns[0, 5] = np.nan  # a NaN must travel as NaN
    opts = figures.CurveOptions()
    curves = [figures.curves_figure([("a", hist)], opts, title="Return"), figures.curves_figure([("a", hist)], opts)]
    pic = figures.agent_picture(run.mdp, run.state.q.mean(axis=0), run.state.visits.sum(axis=0), soft=True, beta=1.0)
    pictures = [
        figures.value_figure(run.mdp, pic, title="V", numbers=True, path=True),
        figures.q_figure(run.mdp, pic, title="Q"),
        figures.visits_figure(run.mdp, pic, title="visits"),
    ]
    return curves + pictures


@pytest.mark.parametrize("index", range(5), ids=["return", "curve", "v", "q", "visits"])
def test_the_component_sends_what_plotly_would(index: int):
    fig = live_figures_of(trained("soft"))[index]
    sent = plain(json.loads(figure_json(fig)))
    expected = as_plotly_sends_it(fig)
    assert sent["data"] == expected["data"]
    layout = {k: v for k, v in sent["layout"].items() if k != "uirevision"}
    for axis in ("xaxis", "yaxis"):
        if axis in layout:
            layout[axis] = {k: v for k, v in layout[axis].items() if k != "uirevision"}
    expected_layout = {k: v for k, v in expected["layout"].items() if k != "template"}
    assert layout == expected_layout
    assert sent["width"] == (f"{fig.layout.width}px" if fig.layout.width else "100%")


def test_an_axis_keeps_its_zoom_until_its_title_changes():
    hist = trained("q").history.view()
    linear = json.loads(figure_json(figures.curves_figure([("a", hist)], figures.CurveOptions(y_scale="linear"))))
    symlog = json.loads(figure_json(figures.curves_figure([("a", hist)], figures.CurveOptions(y_scale="symlog"))))
    assert linear["layout"]["uirevision"] == symlog["layout"]["uirevision"] == "live"
    assert linear["layout"]["xaxis"]["uirevision"] == symlog["layout"]["xaxis"]["uirevision"]
    assert linear["layout"]["yaxis"]["uirevision"] != symlog["layout"]["yaxis"]["uirevision"]
