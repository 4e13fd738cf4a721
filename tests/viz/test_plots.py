"""Figure builders: read the built figures' data back and check what a viewer would see."""

import gymnasium as gym
import numpy as np
import plotly.graph_objects as go
import pytest
from plotly.colors import sample_colorscale

from rlinf.core.history import History
from rlinf.core.mdp import GridGeometry, compile_env
from rlinf.viz import figures, plots
from rlinf.viz.plots import (
    ARROW_LENGTH,
    CELL_PX,
    OVERFLOW_COLOR,
    Q_LEVELS,
    CurveSeries,
    bar_histogram,
    cell_pixels,
    compact_number,
    grid_path,
    grid_policy_arrows,
    grid_q_triangles,
    grid_values,
    learning_curve,
    lines,
    q_table_heatmap,
    shared_range,
    symlog,
)
from rlinf.viz.streaming import streaming_curve_spec

UP, RIGHT, DOWN, LEFT = 0, 1, 2, 3  # CliffWalking's numbering


@pytest.fixture(scope="module")
def cliff() -> GridGeometry:
    return compile_env(gym.make("CliffWalking-v1")).grid


def _open_grid(rows: int, cols: int) -> GridGeometry:
    vectors = np.array([[-1, 0], [0, 1], [1, 0], [0, -1]], dtype=np.float64)
    return GridGeometry(
        shape=(rows, cols),
        start=(0,),
        goals=(rows * cols - 1,),
        hazards=(1,),
        unreachable=np.zeros(rows * cols, dtype=bool),
        action_vectors=vectors,
    )


def _one_hot(n_states: int, action: int, n_actions: int = 4) -> np.ndarray:
    pi = np.zeros((n_states, n_actions))
    pi[:, action] = 1.0
    return pi


def _pixel(fig: go.Figure, x: float, y: float) -> float:
    heat = fig.data[0]
    return heat.z[np.argmin(np.abs(heat.y - y)), np.argmin(np.abs(heat.x - x))]


def test_learning_curve_draws_a_line_and_a_closed_band_per_series():
    x = np.arange(5.0)
    mean = np.array([np.nan, 1.0, 2.0, 3.0, 4.0])
    series = [
        CurveSeries("hard", x, mean, mean - 1, mean + 1),
        CurveSeries("soft", x, x, x, x, color="red"),
    ]
    fig = learning_curve(series, y_title="return", x_title="episode", band_label="95% CI")
    assert len(fig.data) == 4
    band, line = fig.data[0], fig.data[1]
    assert band.fill == "toself" and band.hoverinfo == "skip"
    np.testing.assert_array_equal(band.x, [1, 2, 3, 4, 4, 3, 2, 1])
    np.testing.assert_array_equal(band.y, [2, 3, 4, 5, 3, 2, 1, 0])
    np.testing.assert_array_equal(line.y, mean)
    assert fig.data[3].line.color == "red" and fig.data[2].fillcolor == "red"
    assert "95% CI" in fig.layout.legend.title.text
    assert fig.layout.legend.orientation == "h"  # under the chart, not beside it
    assert fig.layout.xaxis.title.text == "episode"
    fig.to_json()


def test_legend_names_are_plain_text():
    x = np.arange(3.0)
    fig = learning_curve([CurveSeries('<a href="http://x">run</a>', x, x, x, x)], y_title="", x_title="", band_label="")
    assert {t.name for t in fig.data} == {'&lt;a href="http://x"&gt;run&lt;/a&gt;'}  # quotes stay: no tag to close


def test_symlog_keeps_sign_and_order_and_labels_ticks_in_data_units():
    y = np.array([-80000.0, -13.0, 0.0, 5.0])
    t = symlog(y)
    assert np.all(np.diff(t) > 0) and t[2] == 0 and np.sign(t[0]) == -1
    assert t[1] == pytest.approx(-np.log10(14.0))
    fig = learning_curve(
        [CurveSeries("a", np.arange(4.0), y, y, y)], y_title="", x_title="", band_label="", symlog=True
    )
    np.testing.assert_allclose(fig.data[1].y, t)
    np.testing.assert_array_equal(fig.data[1].customdata, y)  # hover shows the real value
    ticks = dict(zip(fig.layout.yaxis.ticktext, fig.layout.yaxis.tickvals))
    assert ticks["−10"] == pytest.approx(symlog(np.array([-10.0]))[0]) and "0" in ticks
    assert "−100,000" in ticks  # thousands separated, no exponent, plotly's own minus


def test_vertical_marks_span_the_chart_with_one_hover_text_each():
    x = np.arange(10.0)
    marks = [(np.array([3.0, 7.0]), ["β → 10", "world edited"], "red")]
    fig = learning_curve([CurveSeries("a", x, -x, -x - 1, -x + 1)], y_title="", x_title="", band_label="", marks=marks)
    marks = fig.data[-1]
    np.testing.assert_array_equal(marks.x[[0, 1, 3, 4]], [3, 3, 7, 7])
    assert (marks.y[0], marks.y[1]) == (-10.0, 1.0)  # the band's full span
    assert list(marks.text[[1, 4]]) == ["β → 10", "world edited"] and marks.showlegend is False


def test_grid_values_masks_unreachable_writes_values_and_marks_cells(cliff):
    values = np.arange(48, dtype=float)
    fig = grid_values(cliff, values, title="V", text_fmt=".2f", colorbar_title="V(s)")
    heat, numbers, labels = fig.data
    assert heat.z.shape == (4, 12)
    assert np.isnan(heat.z[3, 1:11]).all()
    assert heat.z[3, 0] == 36 and heat.z[3, 11] == 47 and heat.z[0, 5] == 5
    reachable = [s for s in range(48) if not cliff.unreachable[s]]
    assert list(numbers.text) == [compact_number(float(s)) for s in reachable]
    assert sorted(labels.text) == sorted(["S", "G"] + ["✕"] * 10)
    s = list(labels.text).index("S")
    assert round(labels.x[s]) == 0 and round(labels.y[s]) == 3
    assert fig.layout.yaxis.range[0] > fig.layout.yaxis.range[1]  # row 0 on top
    assert len(grid_values(cliff, values, title="V", text_fmt=None).data) == 2  # no numbers
    fig.to_json()


def test_cells_are_square_big_enough_and_the_colour_bar_is_as_tall_as_the_grid(cliff):
    fig = grid_values(cliff, np.zeros(48), title="V")
    cell = cell_pixels(cliff)
    assert cell >= 45 and CELL_PX[0] == 45
    m = fig.layout.margin
    assert fig.layout.width - m.l - m.r == 12 * cell  # the plot area is exactly the cells
    assert fig.layout.height - m.t - m.b == 4 * cell
    assert fig.data[0].colorbar.len == 1  # a fraction of the plot area: the grid's height
    wide = _open_grid(40, 40)
    assert cell_pixels(wide) == CELL_PX[0]  # never below the minimum, however wide


def test_corner_numbers_never_touch_the_arrows_or_the_marks(cliff):
    """Numbers sit in the top-left corner, arrows on the centre cross, S in the bottom-right:
    in pixels, a number's box (9 px font, at most five characters) misses every arrow."""
    values = -np.linspace(1, 99.9, 48)
    fig = grid_values(cliff, values, title="V")
    grid_policy_arrows(cliff, np.full((48, 4), 1.0), base=fig)  # the longest possible arrows
    cell = cell_pixels(cliff)
    numbers = fig.data[1]
    assert numbers.textposition == "bottom right" and numbers.textfont.size == 9
    em = {".": 0.32, "-": 0.36, "k": 0.56, "e": 0.62}  # DejaVu Sans advance widths; digits 0.64
    width = max(sum(em.get(ch, 0.64) for ch in t) for t in numbers.text) * 9 / cell
    height = 1.3 * 9 / cell
    for x, y in zip(numbers.x, numbers.y):
        c, r = round(x + 0.5), round(y + 0.5)
        assert x + width < c - 2 / cell  # left of the vertical arrows' 2 px shafts
        assert y + height < r - 7 / cell  # above the horizontal arrows' heads
    assert ARROW_LENGTH + 6 / cell < 0.5  # heads stay inside their cell


def test_compact_numbers_fit_five_characters():
    for v in (-13.24, -100.0, -0.05, 0.0, -1234.5, -80000.0, 3e-4, 1e6, -2e7):
        assert len(compact_number(v)) <= 5, (v, compact_number(v))
    assert compact_number(-13.24) == "-13.2" and compact_number(-1234.5) == "-1234"
    assert compact_number(-80000.0) == "-80k" and compact_number(float("nan")) == ""


@pytest.mark.parametrize(
    ("action", "d_col", "d_row", "angle"),
    [(RIGHT, 1, 0, 90), (LEFT, -1, 0, -90), (UP, 0, -1, 0), (DOWN, 0, 1, 180)],
)
def test_arrow_points_the_way_of_the_action(cliff, action, d_col, d_row, angle):
    fig = grid_policy_arrows(cliff, _one_hot(48, action))
    shafts, heads = fig.data[-2:]
    start = 24  # row 2, col 0
    i = list(heads.customdata[:, 0]).index(start)
    x0, x1 = shafts.x[3 * i : 3 * i + 2]
    y0, y1 = shafts.y[3 * i : 3 * i + 2]
    assert (x0, y0) == (0, 2)
    assert (x1 - x0, y1 - y0) == pytest.approx((ARROW_LENGTH * d_col, ARROW_LENGTH * d_row))
    assert (heads.x[i], heads.y[i]) == (x1, y1)
    assert heads.marker.symbol == "arrow"
    assert (heads.marker.angle[i] - angle) % 360 == pytest.approx(0)


def test_arrow_length_follows_probability_and_skips_cells_with_no_choice(cliff):
    pi = np.zeros((48, 4))
    pi[:, RIGHT], pi[:, UP] = 0.8, 0.2
    _, heads = grid_policy_arrows(cliff, pi).data[-2:]
    states = heads.customdata[:, 0].astype(int)
    assert set(states) == set(range(37))  # rows 0-2 and the start; not the cliff or the goal
    right = heads.customdata[:, 1] == 0.8
    np.testing.assert_allclose(heads.x[right] - states[right] % 12, ARROW_LENGTH * 0.8)
    np.testing.assert_allclose(heads.y[~right] - states[~right] // 12, -ARROW_LENGTH * 0.2)


def test_arrows_are_black_on_light_cells_and_white_on_dark_ones(cliff):
    dark = np.arange(48) < 24
    fig = grid_policy_arrows(cliff, np.full((48, 4), 0.25), dark=dark)
    heads = [t for t in fig.data if getattr(t, "mode", None) == "markers"]
    assert [h.marker.color for h in heads] == ["white", "black"]
    assert set(heads[0].customdata[:, 0].astype(int)) == set(range(24))


def test_frozen_lake_arrows_use_its_own_action_numbering():
    geom = compile_env(gym.make("FrozenLake-v1")).grid
    _, heads = grid_policy_arrows(geom, _one_hot(16, 2)).data[-2:]  # FrozenLake: 2 = right
    np.testing.assert_allclose(heads.marker.angle, 90)


def test_arrows_and_path_add_to_a_base_figure(cliff):
    base = grid_values(cliff, np.zeros(48), title="V")
    fig = grid_policy_arrows(cliff, np.full((48, 4), 0.25), base=base)
    assert fig is base and len(fig.data) == 5
    path = [36, 24, 25, 26, 35, 47]
    fig = grid_path(cliff, path, base=fig)
    assert fig is base and len(fig.data) == 6
    np.testing.assert_array_equal(fig.data[-1].x, [0, 0, 1, 2, 11, 11])
    np.testing.assert_array_equal(fig.data[-1].y, [3, 2, 2, 2, 2, 3])
    fig.to_json()


def test_trace_count_does_not_grow_with_the_grid():
    counts = []
    for rows, cols in [(4, 12), (30, 30)]:
        geom = _open_grid(rows, cols)
        n = rows * cols
        fig = grid_values(geom, np.zeros(n), title="V")
        grid_policy_arrows(geom, np.full((n, 4), 0.25), base=fig)
        grid_path(geom, [0, 1, 2], base=fig)
        q = np.tile(np.linspace(-5, 0, n)[:, None], (1, 4))  # every colour level used
        triangles = grid_q_triangles(geom, q, title="Q", numbers=True)
        counts.append((len(fig.data), len(triangles.data)))
    assert counts[0] == counts[1] == (6, Q_LEVELS + 5)  # levels, hover, numbers, diagonals, borders, labels


def _triangles(fig: go.Figure) -> list[tuple[str, np.ndarray, np.ndarray]]:
    """(fill colour, x corners, y corners) of every filled triangle of a Q picture."""
    out = []
    for t in fig.data:
        if t.fill == "toself":
            xs, ys = np.asarray(t.x, dtype=float).reshape(-1, 5), np.asarray(t.y, dtype=float).reshape(-1, 5)
            out += [(t.fillcolor, x[:4], y[:4]) for x, y in zip(xs, ys)]
    return out


def _inside(px: float, py: float, xs: np.ndarray, ys: np.ndarray) -> bool:
    """Whether (px, py) lies in the triangle of the first three corners (the fourth closes it)."""
    (x1, x2, x3), (y1, y2, y3) = xs[:3], ys[:3]
    d = (y2 - y3) * (x1 - x3) + (x3 - x2) * (y1 - y3)
    a = ((y2 - y3) * (px - x3) + (x3 - x2) * (py - y3)) / d
    b = ((y3 - y1) * (px - x3) + (x1 - x3) * (py - y3)) / d
    return a > 0 and b > 0 and a + b < 1


def test_triangles_are_polygons_coloured_by_the_q_of_the_action_they_face(cliff):
    q = np.random.default_rng(0).normal(size=(48, 4))
    fig = grid_q_triangles(cliff, q, title="Q")
    tris = _triangles(fig)
    assert len(tris) == 4 * int((~cliff.unreachable).sum())  # four per cell the agent stands in
    lo, hi = plots.robust_range(np.where(cliff.unreachable[:, None], np.nan, q))
    levels = sample_colorscale("Viridis", np.linspace(0, 1, Q_LEVELS))
    s, row, col = 13, 1, 1
    for (px, py), action in {(0.35, 0.05): RIGHT, (-0.35, -0.05): LEFT, (0.05, -0.35): UP, (-0.05, 0.35): DOWN}.items():
        (color,) = [c for c, xs, ys in tris if _inside(col + px, row + py, xs, ys)]
        k = min(int((q[s, action] - lo) / (hi - lo) * Q_LEVELS), Q_LEVELS - 1)
        assert color == levels[k], action
    assert not any(_inside(5, 3, xs, ys) for _, xs, ys in tris)  # a cliff cell has none
    (hover,) = [t for t in fig.data if t.marker.showscale]
    at = list(hover.customdata[:, 0]).index(s) + RIGHT
    assert hover.text[at] == "right (1)" and hover.customdata[at, 1] == q[s, RIGHT]
    fig.to_json()


def test_the_cliffs_minus_100_gets_the_overflow_colour_not_the_scale(cliff):
    """A learned cliff Q: −13..−1 for safe moves, about −113 for a step off the edge."""
    q = -np.linspace(1, 13, 48)[:, None] + np.zeros((48, 4))
    q[24:36, DOWN] -= 100  # the row above the cliff, stepping down
    lo, hi = plots.robust_range(np.where(cliff.unreachable[:, None], np.nan, q))
    assert lo > -30 and hi == -1  # the scale spans the safe moves
    fig = grid_q_triangles(cliff, q, title="Q", numbers=True)
    red = [t for t in fig.data if t.fill == "toself" and t.fillcolor == OVERFLOW_COLOR]
    assert len(red) == 1 and len(red[0].x) == 5 * 12  # exactly the twelve steps off the edge
    (bar,) = [t for t in fig.data if t.marker.showscale]
    assert bar.marker.colorbar.title.text == f"Q (red: below {compact_number(lo)})"
    numbers = [t for t in fig.data if t.mode == "text" and len(t.text) == len(_triangles(fig))]
    assert numbers and compact_number(q[30, DOWN]) in numbers[0].text  # "Numbers in cells" writes each Q


def test_q_triangles_have_cell_borders_thicker_than_the_diagonals(cliff):
    fig = grid_q_triangles(cliff, np.zeros((48, 4)), title="Q")
    lines = [t for t in fig.data if t.mode == "lines" and t.fill is None and t.line.width]
    widths = sorted(t.line.width for t in lines)
    assert widths == [1, 2]  # diagonals 1 px, borders 2 px
    borders = max(lines, key=lambda t: t.line.width)
    x = np.asarray(borders.x, dtype=float)
    assert set(np.unique(x[np.isfinite(x)])) >= {c - 0.5 for c in range(13)}  # every column edge


def test_q_table_heatmap_puts_states_along_x():
    q = np.random.default_rng(1).normal(size=(500, 6))
    fig = q_table_heatmap(q, title="Taxi", action_names=["S", "N", "E", "W", "pick", "drop"])
    assert len(fig.data) == 1
    np.testing.assert_array_equal(fig.data[0].z, q.T)
    assert list(fig.data[0].y) == ["S", "N", "E", "W", "pick", "drop"]


def test_shared_range_ignores_nan():
    assert shared_range(np.array([np.nan, -3.0, 1.0]), np.array([[2.0, np.nan]])) == (-3.0, 2.0)
    assert shared_range(np.full(3, np.nan)) == (0.0, 1.0)
    assert shared_range(np.array([2.0, 2.0])) == (1.5, 2.5)


def test_bar_histogram_groups_one_trace_per_agent():
    fig = bar_histogram(
        ["near goal", "far goal", "none"],
        {"hard": np.array([9, 1, 0]), "soft": np.array([4, 5, 1])},
        title="goal reached",
        y_title="rollouts",
    )
    assert [t.name for t in fig.data] == ["hard", "soft"] and fig.layout.barmode == "group"
    np.testing.assert_array_equal(fig.data[1].y, [4, 5, 1])


def test_lines_draw_bands_and_reference_levels_on_a_log_axis():
    beta = np.logspace(-2, 1, 6)
    fig = lines(
        beta,
        {"soft": (np.ones(6), np.zeros(6), np.full(6, 2.0)), "entropy": np.arange(6.0)},
        x_title="β",
        y_title="return",
        title="sweep",
        log_x=True,
        hlines={"hard Q": -13.0},
    )
    assert [t.fill for t in fig.data].count("toself") == 1
    assert len(fig.data) == 4 and fig.layout.xaxis.type == "log"
    ref = fig.data[-1]
    assert ref.name == "hard Q" and list(ref.y) == [-13.0, -13.0]
    assert list(ref.x) == pytest.approx([beta[0], beta[-1]])


def test_the_watched_agent_walks_over_its_value_picture():
    """Seen in chromium: an animated transition blanked the V heatmap while the agent moved."""
    from rlinf.viz.figures import agent_picture, episode_animation, value_figure

    mdp = compile_env(gym.make("CliffWalking-v1"))
    q = np.zeros((48, 4))
    pic = agent_picture(mdp, q, np.zeros(48), soft=False, beta=1.0)
    fig = episode_animation(mdp, value_figure(mdp, pic, title=""), [36, 24, 25], title="t")
    assert [f.traces for f in fig.frames] == [(0, len(fig.data) - 1)] * 3
    assert all(f.data[0].type == "heatmap" for f in fig.frames)
    play = fig.layout.updatemenus[0].buttons[0].args[1]
    assert play["transition"]["duration"] == 0 and play["frame"]["redraw"] is True
    assert all(step.args[1]["transition"]["duration"] == 0 for step in fig.layout.sliders[0].steps)


def test_grid_titles_are_plain_text(cliff):
    fig = grid_values(cliff, np.zeros(48), title="<a href='http://x'>run</a>")
    assert fig.layout.title.text == "&lt;a href='http://x'&gt;run&lt;/a&gt;"


def test_an_as_printed_agent_picture_breaks_ties_to_the_first_action(cliff_mdp):
    q = np.zeros((cliff_mdp.n_states, cliff_mdp.n_actions))
    q[:, 2] = q[:, 1] = 1.0  # actions 1 and 2 tie everywhere
    split = figures.agent_picture(cliff_mdp, q, np.zeros(48), soft=False, beta=1.0)
    first = figures.agent_picture(cliff_mdp, q, np.zeros(48), soft=False, beta=1.0, ties="first")
    np.testing.assert_array_equal(split.pi[0], [0.0, 0.5, 0.5, 0.0])
    np.testing.assert_array_equal(first.pi[0], [0.0, 1.0, 0.0, 0.0])


def _history(seeds: int, n: int) -> History:
    rng = np.random.default_rng(0)
    return History.from_arrays(
        returns=-rng.integers(13, 100, (seeds, n)).astype(float),
        lengths=rng.integers(13, 100, (seeds, n)),
        truncated=np.zeros((seeds, n), bool),
        entropy=rng.random((seeds, n)),
        epsilon=np.full(n, 0.1),
        alpha=np.full(n, 0.5),
        beta=np.ones(n),
        world_rev=np.zeros(n, np.int64),
    )


def test_curve_axis_titles_say_what_is_drawn():
    runs = [("a", _history(3, 300))]
    whole = figures.curves_spec(runs, figures.CurveOptions(recent=1000))
    assert whole["layout"]["xaxis"]["title"]["text"] == "episode, all 300 episodes (fewer than the last 1000 asked)"
    tail = figures.curves_spec(runs, figures.CurveOptions(recent=100))
    assert tail["layout"]["xaxis"]["title"]["text"] == "episode, last 100 episodes"
    steps = figures.curves_spec(runs, figures.CurveOptions(x_axis="steps"))
    assert steps["layout"]["xaxis"]["title"]["text"] == "environment steps per seed (mean over seeds)"
    assert whole["layout"]["legend"]["title"]["text"] == "shaded: 95% CI over 3 seeds"
    one = figures.curves_spec([("a", _history(1, 300))], figures.CurveOptions())
    assert one["layout"]["legend"]["title"]["text"] == "shaded: nothing (one seed)"


def test_a_beta_chart_joins_its_points_in_beta_order():
    fig = figures.beta_figure(
        np.array([10.0, 1.0, 100.0, 0.3]),
        {"soft": (np.array([4.0, 3.0, 5.0, 1.0]), np.array([3.5, 2.5, 4.5, 0.5]), np.array([4.5, 3.5, 5.5, 1.5]))},
        y_title="return",
        title="t",
    )
    lines = [t for t in fig.data if t.name == "soft" and t.fill != "toself"]
    assert lines and list(lines[0].x) == [0.3, 1.0, 10.0, 100.0] and list(lines[0].y) == [1.0, 3.0, 4.0, 5.0]


def test_the_return_axis_fits_the_means_not_the_bands_first_wild_episodes():
    """Fig. 3.4 on the cliff: 5 seeds' CI at episode 0 spans about ±10,000; the means sit at −13..−2,000."""
    x = np.arange(300.0)
    mean = -13 - 2000 * np.exp(-x / 20)
    lo, hi = mean - 5, mean + 5
    lo[:3], hi[:3] = -12_000.0, 10_000.0
    fig = learning_curve([CurveSeries("q", x, mean, lo, hi)], y_title="return", x_title="episode", band_label="CI")
    bottom, top = fig.layout.yaxis.range
    assert mean.min() > bottom > -2300 and mean.max() < top < 100  # never +10,000
    assert fig.layout.yaxis.separatethousands and fig.layout.yaxis.exponentformat == "none"
    stream = streaming_curve_spec(
        [CurveSeries("q", x, mean, lo, hi)], y_title="return", x_title="episode", band_label="CI"
    )
    assert stream["y_range"] == pytest.approx([bottom, top])  # the canvas chart uses the same fit


def test_an_edited_world_marks_its_cells_in_every_grid_picture():
    from rlinf.core.config import TrainConfig
    from rlinf.core.envs import CellEdit
    from rlinf.core.training import build_mdp

    edits = (CellEdit(30, "reward", -10.0), CellEdit(5, "cliff"), CellEdit(30, "reward", -5.0))
    mdp = build_mdp(TrainConfig(env="CliffWalking-v1", algo="q", edits=edits))
    assert mdp.grid.edited == ((30, "reward −5 on entering"), (5, "cliff"))  # a cell edited twice: its last
    pic = figures.agent_picture(mdp, np.zeros((48, 4)), np.ones(48), soft=False, beta=1.0)
    for kind in figures.PICTURE_KINDS:
        fig = figures.picture(
            kind, mdp, pic, zrange=figures.picture_range([pic], kind), numbers=True, path=False, title=""
        )
        (outline,) = [t for t in fig.data if t.name == "edited"]
        centres = np.nanmean(np.asarray(outline.x, dtype=float).reshape(-1, 6)[:, :4], axis=1)
        assert list(centres) == [6, 5] and outline.line.dash == "dash", kind  # columns of cells 30 and 5
        hover = [t for t in fig.data if t.hovertemplate == "%{text}<extra></extra>"]
        assert list(hover[0].text) == ["edited: reward −5 on entering", "edited: cliff"]
    plain = build_mdp(TrainConfig(env="CliffWalking-v1", algo="q"))
    assert plain.grid.edited == () and not [
        t for t in figures.value_figure(plain, pic, title="").data if t.name == "edited"
    ]


def test_every_plotly_text_of_every_picture_kind_is_escaped(cliff_mdp):
    """A run label full of markup reaches titles of V, Q, visits, the Taxi table and the watch
    animation only through plots.escape (the Taxi table's title was not escaped)."""
    label = '<a href="http://evil.invalid/x">Click</a> <span style="font-size:60px">HUGE</span>'
    taxi = compile_env("Taxi-v4")
    for mdp in (cliff_mdp, taxi):
        n = mdp.prob.shape[0]
        pic = figures.agent_picture(mdp, np.zeros((n, mdp.prob.shape[1])), np.ones(n), soft=False, beta=1.0)
        for kind in figures.PICTURE_KINDS:
            zr = figures.picture_range([pic], kind)
            fig = figures.picture(kind, mdp, pic, zrange=zr, numbers=True, path=True, title=label)
            text = fig.layout.title.text
            assert "<a" not in text and "<span" not in text and "&lt;a href" in text, (mdp.env_id, kind, text)
    cliff_pic = figures.agent_picture(cliff_mdp, np.zeros((48, 4)), np.ones(48), soft=False, beta=1.0)
    base = figures.value_figure(cliff_mdp, cliff_pic, title="")
    watch = figures.episode_animation(cliff_mdp, base, [36, 24], title=label)
    assert "<a" not in watch.layout.title.text and "&lt;span" in watch.layout.title.text
