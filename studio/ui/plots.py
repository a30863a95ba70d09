"""The studio's plots: uPlot widgets (``server.gui.add_uplot``), which stream cheaply.

uPlot re-sends the whole data tuple on every update (viser has no append), so the run plots are
updated at most :data:`PLOT_HZ` times a second and thinned to :data:`MAX_POINTS` points.

Run plots (panel ``Plots``), titled as the issue names them, against the simulated time in s:
``x error`` and ``y error`` (cm, true minus time reference), ``heading error`` (deg, against the
path), ``speed`` (m/s, the command), ``steering`` (deg, the command) and ``control-step time``
(ms, the controller's own time per step). The Learning panel's ``Model selection`` plot shows
BIC and AIC (left axis) and the held-out log-likelihood per sample (right axis) over K.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import viser.uplot as up

#: Most updates of the run plots per second.
PLOT_HZ = 8.0
#: Most points a run plot is sent (thinned evenly beyond it).
MAX_POINTS = 1500

#: title -> (series in the run's samples, factor, unit, colour)
RUN_PLOTS: dict[str, tuple[str, float, str, str]] = {
    "x error": ("x_err", 100.0, "cm", "#d9480f"),
    "y error": ("y_err", 100.0, "cm", "#1971c2"),
    "heading error": ("heading_err", 180.0 / math.pi, "deg", "#2f9e44"),
    "speed": ("v_cmd", 1.0, "m/s", "#7048e8"),
    "steering": ("delta_cmd", 180.0 / math.pi, "deg", "#e8590c"),
    "control-step time": ("step_s", 1000.0, "ms", "#495057"),
}
#: The mobile-robot paper's real-robot bounds (Li et al. 2021, Fig. 4b and 5b) the operator can
#: draw on the error plots: label -> (position bound [cm], heading bound [deg]). Off by default:
#: the simulated errors are tens of times smaller, and the bounds would set the plots' scale.
PAPER_BOUNDS: dict[str, tuple[float, float] | None] = {
    "off": None,
    "straight line (Fig. 4: ±5 cm, ±1°)": (5.0, 1.0),
    "C-shape (Fig. 5: ±6 cm, ±2°)": (6.0, 2.0),
}
#: The plots the bounds go on, and which of the two bounds.
_BOUNDED: dict[str, int] = {"x error": 0, "y error": 0, "heading error": 1}

#: Every series a run's progress events must carry for the plots and the robot.
RUN_KEYS: tuple[str, ...] = (
    "t",
    "x",
    "y",
    "heading",
    "ref_x",
    "ref_y",
    "x_err",
    "y_err",
    "heading_err",
    "v_cmd",
    "delta_cmd",
    "step_s",
)

#: What an empty plot is sent: two x values and no y. viser's uPlot keeps the x range relative
#: to the data's from one update to the next; from empty data that range is NaN for good (the
#: plot then never draws again), so a plot is never sent fewer than two x values.
_EMPTY = (np.array([0.0, 1.0]), np.array([np.nan, np.nan]))


def _axes(unit: str) -> tuple[Any, ...]:
    return (
        up.Axis(label="t (s)", stroke="#868e96", size=32),
        up.Axis(label=unit, stroke="#868e96", size=48),
    )


def run_plots(gui: Any) -> dict[str, Any]:
    """The six run plots, empty; ``{title: handle}``."""
    out: dict[str, Any] = {}
    for title, (_, _, unit, colour) in RUN_PLOTS.items():
        bound = _bound_series(False)
        out[title] = gui.add_uplot(
            data=_empty(title),
            series=(
                up.Series(label="t"),
                up.Series(label=f"{title} ({unit})", stroke=colour, width=1.5),
                *(bound if title in _BOUNDED else ()),
            ),
            title=title,
            scales={"x": up.Scale(time=False, auto=True), "y": up.Scale(auto=True)},
            axes=_axes(unit),
            legend=up.Legend(show=False),
            aspect=2.4,
        )
    return out


def _bound_series(show: bool) -> tuple[Any, Any]:
    """The two dashed bound series of an error plot (+bound, −bound), shown or hidden."""
    s = up.Series(
        label="the paper's bound", stroke="#868e96", width=1.0, dash=[5.0, 4.0], show=show
    )
    return (s, dict(s))


def thin(n: int, limit: int = MAX_POINTS) -> np.ndarray | slice:
    """Indices of at most ``limit`` of ``n`` samples, evenly spaced, last one kept."""
    if n <= limit:
        return slice(0, n)
    idx = np.linspace(0, n - 1, limit).round().astype(np.int64)
    return np.unique(idx)


def _empty(title: str) -> tuple[np.ndarray, ...]:
    """An empty plot's data: :data:`_EMPTY` and, on a bounded plot, its two bound series."""
    if title not in _BOUNDED:
        return _EMPTY
    return (*_EMPTY, _EMPTY[1], _EMPTY[1])


def run_plot_data(
    samples: dict[str, np.ndarray], upto: int, bounds: tuple[float, float] | None = None
) -> dict[str, tuple[np.ndarray, ...]]:
    """``{title: (t, y[, +bound, −bound])}`` of the first ``upto`` samples, scaled and thinned;
    ``bounds`` (cm, deg) of :data:`PAPER_BOUNDS` on the error plots. When None the bound series
    repeat ``y`` (and are hidden, :func:`set_run_plots`): a series of NaN would make the plot's
    y range NaN, and uPlot then draws nothing at all."""
    t = samples["t"][:upto]
    if len(t) < 2:
        return {title: _empty(title) for title in RUN_PLOTS}
    sel = thin(len(t))
    out = {}
    for title, (key, factor, _, _) in RUN_PLOTS.items():
        y = samples.get(key)
        if y is None:
            out[title] = _empty(title)
            continue
        ts = np.ascontiguousarray(t[sel])
        data: tuple[np.ndarray, ...] = (ts, np.ascontiguousarray(y[:upto][sel] * factor))
        if title in _BOUNDED:
            if bounds is None:
                data = (*data, data[1], data[1])
            else:
                b = bounds[_BOUNDED[title]]
                data = (*data, np.full(len(ts), b), np.full(len(ts), -b))
        out[title] = data
    return out


def set_run_plots(
    handles: dict[str, Any],
    samples: dict[str, np.ndarray],
    upto: int,
    bounds: tuple[float, float] | None = None,
) -> None:
    """Show the first ``upto`` samples of a run on every run plot (with the paper's bounds)."""
    for title, data in run_plot_data(samples, upto, bounds).items():
        h = handles[title]
        if title in _BOUNDED and bool(h.series[2].get("show")) != (bounds is not None):
            h.series = (*h.series[:2], *_bound_series(bounds is not None))
        h.data = data


def clear_run_plots(handles: dict[str, Any]) -> None:
    for title, h in handles.items():
        h.data = _empty(title)


def selection_plot(gui: Any) -> Any:
    """BIC/AIC (left axis) and held-out log-likelihood (right axis) over K."""
    return gui.add_uplot(
        data=(np.array([1.0, 2.0]), *([np.array([np.nan, np.nan])] * 3)),
        series=(
            up.Series(label="K"),
            up.Series(label="BIC", stroke="#1971c2", width=2, scale="ic"),
            up.Series(label="AIC", stroke="#74c0fc", width=2, dash=[6, 4], scale="ic"),
            up.Series(label="held-out log-lik./sample", stroke="#e8590c", width=2, scale="ll"),
        ),
        title="Model selection",
        scales={
            "x": up.Scale(time=False, auto=True),
            "ic": up.Scale(auto=True),
            "ll": up.Scale(auto=True),
        },
        axes=(
            up.Axis(label="K", stroke="#868e96", size=30),
            up.Axis(scale="ic", label="BIC, AIC", stroke="#1971c2", size=60),
            up.Axis(
                scale="ll",
                label="held-out",
                stroke="#e8590c",
                side=1,
                size=50,
                grid=up.Axis_Grid(show=False),
            ),
        ),
        legend=up.Legend(show=True),
        aspect=1.6,
    )


def selection_data(sel: dict[str, Any]) -> tuple[np.ndarray, ...]:
    """The Model selection plot's data from ``hub.model_selection``'s answer."""
    k = np.asarray(sel["candidates"], dtype=np.float64)

    def col(name: str) -> np.ndarray:
        v = sel.get(name)
        if v is None:
            return np.full(len(k), np.nan)
        return np.array([np.nan if x is None else float(x) for x in v], dtype=np.float64)

    return (k, col("bic"), col("aic"), col("heldout"))


__all__ = [
    "MAX_POINTS",
    "PLOT_HZ",
    "RUN_KEYS",
    "RUN_PLOTS",
    "clear_run_plots",
    "run_plot_data",
    "run_plots",
    "selection_data",
    "selection_plot",
    "set_run_plots",
    "thin",
]
