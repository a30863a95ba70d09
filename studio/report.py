"""A session's results as files to hand around: CSV tables, a zip of them, one HTML page.

The one exporter: ``studio export`` and the REST API's ``GET .../export`` both write
:func:`export_zip` (the same session gives the same bytes, from either face), ``studio report``
writes :func:`html_report`.

With ``compute=True`` (the default) results the session lacks, or that are not current (made
from other sources or parameters: :meth:`Session.learned_is_current`,
:meth:`Session.run_is_current`), are computed first (:meth:`Session.learn`,
:meth:`Session.track`), and the session keeps them in memory (its file is not touched: save it
to keep them; the API exports from a scratch copy, so its session keeps what it had). With
``compute=False`` only the current results the session holds are written.

Files (:func:`export_csv`), comma-separated, a header line, ``\\n`` line ends, numbers written
so that they read back bit for bit (Python's shortest round-trip ``repr``):

- ``demonstrations.csv``: ``demo_id,t,x,y``: the selected demonstrations in the workspace frame
  (m; ``t`` s from each demonstration's start).
- ``learned_path.csv``: ``t,x,y,band_major_m,cov_xx,cov_xy,cov_yy``: the learned path (m), the
  band's 1σ half-width along its major axis (m; the report draws 2σ) and the GMR covariance (m²).
- ``run.csv``: the columns of :data:`studio.session.RUN_SERIES` (SI units, angles in rad).
- ``metrics.csv``: ``key,value``: the run's metrics (the keys of ``studio track --json``),
  each value as JSON (a number, ``null``, a string in quotes, a list).

An arm session (``Session.kind == "arm"``: :mod:`studio.pipeline.arm`) has its own files
(:data:`ARM_CSV_FILES`; its results are the learned gesture and its reproduction,
:meth:`Session.reproduce`), joint ``i`` being Sawyer's ``right_j{i}``:

- ``demonstrations.csv``: ``demo_id,origin,gesture,t,q0..q6``: the valid frames of every selected
  demonstration, of every gesture (origin ``vision`` or ``kinesthetic``; ``t`` s, the time
  stamps the valid frames kept; ``q`` rad).
- ``learned_trajectory.csv``: ``t,q0..q6,mean0..mean6,band0..band6``: the shown gesture's
  learned trajectory (``q``: what the arm plays, the GMR mean clipped and rate-limited into
  Sawyer's limits; ``mean``: the GMR mean as learnt, the band's centre; ``band`` the ±2σ
  half-width 2·sqrt(diag Σ); all rad).
- ``reproduction.csv``: :data:`studio.pipeline.arm.ARM_RUN_SERIES` (t s, q rad, the flange's
  ``ee_x, ee_y, ee_z`` m in Sawyer's base frame).
- ``metrics.csv``: ``key,value``: ``demos.*`` (frames, valid, valid fraction and drops by
  reason over every source: ``studio run``'s figures), ``learning.*`` (the learning report),
  ``reproduction.*`` (the reproduction's summary), values as JSON.

:func:`export_zip` holds those files and a ``README.txt`` that says what they are; its members
have a fixed time (1980-01-01) and order.

The HTML page (:func:`html_report`) is self-contained: inline CSS and inline SVG plots drawn
here, no script, no font, no image or link to fetch, so it can be mailed and opened offline.
"""

from __future__ import annotations

import html
import io
import json
import math
import zipfile
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from studio import __version__
from studio.errors import DataError, StudioError
from studio.pipeline.core import jsonable

if TYPE_CHECKING:
    from studio.session import LearnedResult, RunResult, Session

__all__ = [
    "ARM_CSV_FILES",
    "ARM_ZIP_FILES",
    "CSV_FILES",
    "ZIP_FILES",
    "ensure_results",
    "export_csv",
    "export_zip",
    "html_report",
]

#: The files of :func:`export_csv`, in order (``run.csv`` and ``metrics.csv`` only with a run).
CSV_FILES: tuple[str, ...] = ("demonstrations.csv", "learned_path.csv", "run.csv", "metrics.csv")
#: The members of :func:`export_zip`, in order.
ZIP_FILES: tuple[str, ...] = (*CSV_FILES, "README.txt")
#: The files of :func:`export_csv` for an arm session, in order (``learned_trajectory.csv`` and
#: ``metrics.csv`` only with a learned gesture, ``reproduction.csv`` only with a reproduction).
ARM_CSV_FILES: tuple[str, ...] = (
    "demonstrations.csv",
    "learned_trajectory.csv",
    "reproduction.csv",
    "metrics.csv",
)
#: The members of :func:`export_zip` for an arm session, in order.
ARM_ZIP_FILES: tuple[str, ...] = (*ARM_CSV_FILES, "README.txt")
#: Sawyer's joints as the arm files name them (``q{i}`` is ``right_j{i}``) and what each turns.
_ARM_JOINTS: tuple[tuple[str, str], ...] = (
    ("right_j0", "base yaw"),
    ("right_j1", "shoulder pitch"),
    ("right_j2", "upper-arm roll"),
    ("right_j3", "elbow"),
    ("right_j4", "forearm roll"),
    ("right_j5", "wrist pitch"),
    ("right_j6", "hand roll"),
)

#: Distinct colours of the demonstrations (Tableau 10, colour-blind friendly enough).
PALETTE: tuple[str, ...] = (
    "#4e79a7",
    "#f28e2b",
    "#59a14f",
    "#e15759",
    "#b07aa1",
    "#76b7b2",
    "#edc948",
    "#ff9da7",
    "#9c755f",
    "#bab0ac",
)
PATH_COLOUR, BAND_COLOUR, ROBOT_COLOUR = "#111111", "#2f6fd0", "#d62728"

#: Fixed zip member time, so that the same session gives the same bytes.
_ZIP_TIME = (1980, 1, 1, 0, 0, 0)
#: Most points a plotted line keeps (the page stays small; a run has ~10k samples).
_MAX_POINTS = 1500


def ensure_results(session: Session) -> tuple[LearnedResult, RunResult]:
    """The session's learned path and run, current (computed when missing or not current); an
    arm session's learned gesture and its reproduction."""
    if not session.learned_is_current():
        session.learn()
    if not session.run_is_current():
        if session.kind == "arm":
            session.reproduce()
        else:
            session.track()
    assert session.learned is not None and session.run is not None
    return session.learned, session.run


def _results(session: Session, compute: bool) -> tuple[LearnedResult | None, RunResult | None]:
    """The current results (computed first with ``compute``); a stale one is left out."""
    if compute:
        return ensure_results(session)
    return (
        session.learned if session.learned_is_current() else None,
        session.run if session.run_is_current() else None,
    )


# ---------------------------------------------------------------------------------------------
# CSV
# ---------------------------------------------------------------------------------------------


def _fmt(v: float) -> str:
    return repr(float(v)) if math.isfinite(v) else ""


def _csv(header: Sequence[str], rows: Iterable[Sequence[Any]]) -> bytes:
    out = [",".join(header)]
    for row in rows:
        out.append(",".join(v if isinstance(v, str) else _fmt(v) for v in row))
    return ("\n".join(out) + "\n").encode("utf-8")


def export_csv(session: Session, *, compute: bool = True) -> dict[str, bytes]:
    """File name → CSV bytes: demonstrations, learned path with band, run (module docstring).

    ``compute``: learn and track first when the session lacks (current) results; else the
    files of missing results are left out (``demonstrations.csv`` is always there).

    Raises
    ------
    DataError
        The session holds no selected demonstration (nothing to export or learn).

    An arm session gives :data:`ARM_CSV_FILES` (module docstring); its errors are those of
    :meth:`Session.learn` on it (e.g. :class:`~studio.errors.ConfigError`: nothing to learn).
    """
    if session.kind == "arm":
        return _arm_csv(session, compute)
    learned, run = _results(session, compute)
    demos = session.pipeline.demonstrations()
    files: dict[str, bytes] = {}
    files["demonstrations.csv"] = _csv(
        ("demo_id", "t", "x", "y"),
        (
            (did, t[i], xy[i, 0], xy[i, 1])
            for did, (t, xy) in zip(demos.ids, demos.tracks, strict=True)
            for i in range(len(t))
        ),
    )
    if learned is not None:
        plan = learned.plan
        cov, band = plan.covariance, plan.band_m
        files["learned_path.csv"] = _csv(
            ("t", "x", "y", "band_major_m", "cov_xx", "cov_xy", "cov_yy"),
            (
                (
                    plan.t[i],
                    plan.path[i, 0],
                    plan.path[i, 1],
                    band[i],
                    cov[i, 0, 0],
                    cov[i, 0, 1],
                    cov[i, 1, 1],
                )
                for i in range(len(plan.t))
            ),
        )
    if run is not None:
        from studio.session import RUN_SERIES

        cols = [np.asarray(run.series[k], float) for k in RUN_SERIES]
        files["run.csv"] = _csv(RUN_SERIES, zip(*cols, strict=True))
        files["metrics.csv"] = _csv(
            ("key", "value"), ((k, _json_cell(v)) for k, v in run.summary.items())
        )
    return files


def _json_cell(value: Any) -> str:
    """A metric as JSON in one CSV cell (quoted as CSV wants when it holds , or ")."""
    text = json.dumps(jsonable(value), separators=(",", ":"), allow_nan=False)
    if any(c in text for c in ',"\n'):
        text = '"' + text.replace('"', '""') + '"'
    return text


def _readme(session: Session, names: Iterable[str]) -> bytes:
    what = _ARM_README if session.kind == "arm" else _README
    lines = [
        f"LfD Studio {__version__} export of the session {session.name!r}.",
        "Comma-separated, one header line; numbers read back bit for bit; empty cells: "
        "undefined (NaN).",
        "",
        *(f"{n}: {what[n]}." for n in names if n in what),
    ]
    return ("\n".join(lines) + "\n").encode("utf-8")


#: What each exported file of a mobile session holds (the README's lines).
_README: dict[str, str] = {
    "demonstrations.csv": "the selected demonstrations in the workspace frame: demo_id, t "
    "(s from each one's start), x, y (m)",
    "learned_path.csv": "the learned path: t (s), x, y (m), band_major_m (1 sigma half-width "
    "of the GMR band along its major axis, m), cov_xx, cov_xy, cov_yy (m^2)",
    "run.csv": "the tracked run's time series (SI units, angles in rad)",
    "metrics.csv": "the run's metrics (the keys of `studio track --json`), values as JSON",
}

#: What each exported file of an arm session holds (the README's lines).
_ARM_README: dict[str, str] = {
    "demonstrations.csv": "the valid frames of every selected demonstration, of every gesture, "
    "in Sawyer's joints: demo_id (RECORDING/0), origin (vision: a Kinect recording mapped onto "
    "Sawyer by the arm chain; kinesthetic: a joint table, the robot's own poses), gesture, t "
    "(s, the time stamps the valid frames kept: invalid frames are dropped, not filled), "
    "q0..q6 (right_j0..right_j6, rad)",
    "learned_trajectory.csv": "the shown gesture's learned joint trajectory (GMM/GMR over "
    "normalised time, over the demonstrations' mean duration): t (s from its start), q0..q6 "
    "(rad, what the arm plays: the GMR mean clipped to Sawyer's joint limits and rate-limited "
    "to its velocity limits), mean0..mean6 (rad, the GMR mean as learnt: the band's centre), "
    "band0..band6 (rad, the 2 sigma half-width of the band, 2*sqrt of the GMR covariance's "
    "diagonal: the band drawn is mean +- band)",
    "reproduction.csv": "the simulated Sawyer playing the learned trajectory: t (s), q0..q6 "
    "(right_j0..right_j6, rad), ee_x, ee_y, ee_z (the flange, right_hand, in Sawyer's base "
    "frame by forward kinematics, m)",
    "metrics.csv": "key,value, values as JSON: demos.* over every source (frames, valid frames, "
    "valid_fraction, dropped: frames dropped by reason), learning.* (the learning report: "
    "gesture, n_components K, pca_variance_kept as a fraction, rms_joint_error_rad per joint "
    "j0..j6 in rad, ee_error_cm the mean flange distance to the demonstrations in cm, "
    "duration_s, demos learned from), reproduction.* (within_limits, max_velocity_fraction: "
    "the fastest joint's speed over its limit, samples, ...)",
}


def export_zip(session: Session, *, compute: bool = True) -> bytes:
    """The files of :func:`export_csv` and a README.txt in one zip (:data:`ZIP_FILES`); the
    same session gives the same bytes."""
    files = export_csv(session, compute=compute)
    files["README.txt"] = _readme(session, files)
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as zf:
        for name, data in files.items():
            info = zipfile.ZipInfo(name, date_time=_ZIP_TIME)
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = 0o644 << 16
            zf.writestr(info, data)
    return buf.getvalue()


# ---------------------------------------------------------------------------------------------
# An arm session's files
# ---------------------------------------------------------------------------------------------

_Q = tuple(f"q{i}" for i in range(7))


def _arm_validity(view: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """``frames``, ``valid``, ``valid_fraction``, ``dropped`` (by reason) over ``view``'s
    demonstrations (entries of :func:`~studio.pipeline.arm.arm_demos_view`)."""
    frames = sum(d["frames"] for d in view)
    valid = sum(d["valid"] for d in view)
    dropped: dict[str, int] = {}
    for d in view:
        for reason, n in d["dropped"].items():
            dropped[reason] = dropped.get(reason, 0) + n
    return {
        "frames": frames,
        "valid": valid,
        "valid_fraction": valid / frames if frames else 0.0,
        "dropped": dropped,
    }


def _arm_metrics(
    view: Sequence[dict[str, Any]], learned: LearnedResult, run: RunResult | None
) -> list[tuple[str, Any]]:
    """The rows of an arm session's ``metrics.csv``: ``demos.*``, ``learning.*``,
    ``reproduction.*`` (module docstring)."""
    rows = [(f"demos.{k}", v) for k, v in _arm_validity(view).items()]
    rows += [(f"learning.{k}", v) for k, v in learned.report.items()]
    if run is not None:
        rows += [(f"reproduction.{k}", v) for k, v in run.summary.items()]
    return rows


def _arm_csv(session: Session, compute: bool) -> dict[str, bytes]:
    """:func:`export_csv` of an arm session (:data:`ARM_CSV_FILES`)."""
    from studio.pipeline.arm import arm_demos_view

    learned, run = _results(session, compute)
    view = arm_demos_view(session.pipeline)
    files: dict[str, bytes] = {}
    files["demonstrations.csv"] = _csv(
        ("demo_id", "origin", "gesture", "t", *_Q),
        (
            (d["id"], d["origin"], d["gesture"], t, *q)
            for d in view
            if d["selected"]
            for t, q in zip(d["t"], d["q"], strict=True)
        ),
    )
    if learned is not None:
        plan = learned.plan
        cols = [plan.t, *plan.q.T, *plan.mean.T, *plan.band.T]
        files["learned_trajectory.csv"] = _csv(
            ("t", *_Q, *(f"mean{i}" for i in range(7)), *(f"band{i}" for i in range(7))),
            zip(*cols, strict=True),
        )
    if run is not None:
        from studio.pipeline.arm import ARM_RUN_SERIES

        cols = [np.asarray(run.series[k], float) for k in ARM_RUN_SERIES]
        files["reproduction.csv"] = _csv(ARM_RUN_SERIES, zip(*cols, strict=True))
    if learned is not None:
        files["metrics.csv"] = _csv(
            ("key", "value"), ((k, _json_cell(v)) for k, v in _arm_metrics(view, learned, run))
        )
    return files


# ---------------------------------------------------------------------------------------------
# SVG plots
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class _Line:
    """A polyline in data units; ``dash`` an SVG dash array."""

    x: np.ndarray
    y: np.ndarray
    colour: str
    label: str = ""
    width: float = 1.5
    dash: str = ""
    marker: bool = False  #: dots at the ends (start filled, end hollow)
    opacity: float = 1.0  #: below 1: drawn faint (the arm's demonstrations behind the mean)


@dataclass(frozen=True)
class _Area:
    """A filled polygon in data units (the band)."""

    x: np.ndarray
    y: np.ndarray
    colour: str
    label: str = ""
    opacity: float = 0.22


def _nice_ticks(lo: float, hi: float, n: int = 6) -> list[float]:
    """Round tick values covering ``[lo, hi]`` (1, 2, 2.5, 5 × 10^k steps)."""
    span = hi - lo
    if not span > 0:
        return [lo]
    raw = span / max(n - 1, 1)
    mag = 10.0 ** math.floor(math.log10(raw))
    # the round step whose tick count is nearest to n (ties: more ticks)
    steps = [m * mag for m in (0.5, 1.0, 2.0, 2.5, 5.0, 10.0)]
    step = min(steps, key=lambda st: (abs(math.floor(span / st) + 1 - n), st))
    first = math.ceil(lo / step - 1e-9) * step
    count = math.floor((hi - first) / step + 1e-9) + 1
    ticks = [first + i * step for i in range(max(count, 1))]
    return [0.0 if abs(v) < step * 1e-9 else v for v in ticks]


def _tick_label(v: float, ticks: Sequence[float]) -> str:
    step = abs(ticks[1] - ticks[0]) if len(ticks) > 1 else abs(v) or 1.0
    decimals = max(0, -math.floor(math.log10(step) + 1e-9)) if step < 1 else 0
    if abs(step * 10**decimals - round(step * 10**decimals)) > 1e-6:
        decimals += 1  # a 2.5 or 0.25 step: one more digit (else 7.5 would read "8")
    return f"{v:.{decimals}f}"


def _thin(x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """At most :data:`_MAX_POINTS` points, always keeping the last."""
    n = len(x)
    if n <= _MAX_POINTS:
        return x, y
    idx = np.unique(np.r_[np.linspace(0, n - 1, _MAX_POINTS).round().astype(int), n - 1])
    return x[idx], y[idx]


def svg_plot(
    lines: Sequence[_Line],
    areas: Sequence[_Area] = (),
    *,
    xlabel: str,
    ylabel: str,
    title: str,
    equal: bool = False,
    zero_line: bool = False,
    width: int = 760,
    height: int = 300,
    uid: str = "plot",
) -> str:
    """One inline ``<svg>`` plot with axes, ticks, grid and a legend; ``equal`` keeps 1:1.

    ``uid``: the plot's id within the page (its clip path is named after it).
    """
    ml, mr, mt, mb = 62, 14, 30, 44
    pw, ph = width - ml - mr, height - mt - mb
    xs = [a.x for a in areas] + [ln.x for ln in lines]
    ys = [a.y for a in areas] + [ln.y for ln in lines]
    allx = np.concatenate([np.asarray(v, float).ravel() for v in xs]) if xs else np.zeros(1)
    ally = np.concatenate([np.asarray(v, float).ravel() for v in ys]) if ys else np.zeros(1)
    allx, ally = allx[np.isfinite(allx)], ally[np.isfinite(ally)]
    x0, x1 = (float(allx.min()), float(allx.max())) if allx.size else (0.0, 1.0)
    y0, y1 = (float(ally.min()), float(ally.max())) if ally.size else (0.0, 1.0)
    if zero_line:
        y0, y1 = min(y0, 0.0), max(y1, 0.0)
    for lo, hi, name in ((x0, x1, "x"), (y0, y1, "y")):
        if hi - lo < 1e-12:
            pad = max(abs(lo) * 0.1, 1e-3)
            if name == "x":
                x0, x1 = lo - pad, hi + pad
            else:
                y0, y1 = lo - pad, hi + pad
    px, py = (x1 - x0) * 0.04, (y1 - y0) * 0.06
    x0, x1, y0, y1 = x0 - px, x1 + px, y0 - py, y1 + py
    if equal:  # one metre is as long across as up
        sx, sy = pw / (x1 - x0), ph / (y1 - y0)
        s = min(sx, sy)
        cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
        x0, x1 = cx - pw / s / 2, cx + pw / s / 2
        y0, y1 = cy - ph / s / 2, cy + ph / s / 2

    def to_x(v: np.ndarray | float) -> np.ndarray:
        return ml + (np.asarray(v, float) - x0) / (x1 - x0) * pw

    def to_y(v: np.ndarray | float) -> np.ndarray:
        return mt + (y1 - np.asarray(v, float)) / (y1 - y0) * ph

    def pts(x: np.ndarray, y: np.ndarray) -> str:
        ok = np.isfinite(x) & np.isfinite(y)
        return " ".join(f"{a:.1f},{b:.1f}" for a, b in zip(to_x(x[ok]), to_y(y[ok]), strict=True))

    e = html.escape
    out = [
        f'<svg class="plot" viewBox="0 0 {width} {height}" width="{width}" height="{height}" '
        f'role="img" aria-label="{e(title)}">',
        f'<text x="{ml}" y="18" class="title">{e(title)}</text>',
        f'<rect x="{ml}" y="{mt}" width="{pw}" height="{ph}" class="frame"/>',
    ]
    xt, yt = _nice_ticks(x0, x1, 8), _nice_ticks(y0, y1, 6)
    for v in xt:
        gx = float(to_x(v))
        out.append(f'<line x1="{gx:.1f}" y1="{mt}" x2="{gx:.1f}" y2="{mt + ph}" class="grid"/>')
        out.append(
            f'<text x="{gx:.1f}" y="{mt + ph + 16}" class="tick" text-anchor="middle">'
            f"{_tick_label(v, xt)}</text>"
        )
    for v in yt:
        gy = float(to_y(v))
        out.append(f'<line x1="{ml}" y1="{gy:.1f}" x2="{ml + pw}" y2="{gy:.1f}" class="grid"/>')
        out.append(
            f'<text x="{ml - 6}" y="{gy + 4:.1f}" class="tick" text-anchor="end">'
            f"{_tick_label(v, yt)}</text>"
        )
    if zero_line:
        gy = float(to_y(0.0))
        out.append(f'<line x1="{ml}" y1="{gy:.1f}" x2="{ml + pw}" y2="{gy:.1f}" class="zero"/>')
    out.append(
        f'<text x="{ml + pw / 2:.0f}" y="{height - 8}" class="label" text-anchor="middle">'
        f"{e(xlabel)}</text>"
    )
    out.append(
        f'<text transform="translate(14 {mt + ph / 2:.0f}) rotate(-90)" class="label" '
        f'text-anchor="middle">{e(ylabel)}</text>'
    )
    out.append(
        f'<clipPath id="clip-{uid}"><rect x="{ml}" y="{mt}" width="{pw}" height="{ph}"/></clipPath>'
    )
    out.append(f'<g clip-path="url(#clip-{uid})">')
    for a in areas:
        out.append(
            f'<polygon points="{pts(*_thin(a.x, a.y))}" fill="{a.colour}" '
            f'fill-opacity="{a.opacity}" stroke="none"/>'
        )
    for ln in lines:
        x, y = _thin(np.asarray(ln.x, float), np.asarray(ln.y, float))
        dash = f' stroke-dasharray="{ln.dash}"' if ln.dash else ""
        if ln.opacity < 1.0:
            dash += f' stroke-opacity="{ln.opacity:g}"'
        out.append(
            f'<polyline points="{pts(x, y)}" fill="none" stroke="{ln.colour}" '
            f'stroke-width="{ln.width}" stroke-linejoin="round"{dash}/>'
        )
        if ln.marker and len(x):
            out.append(
                f'<circle cx="{float(to_x(x[0])):.1f}" cy="{float(to_y(y[0])):.1f}" r="3.5" '
                f'fill="{ln.colour}"/>'
                f'<circle cx="{float(to_x(x[-1])):.1f}" cy="{float(to_y(y[-1])):.1f}" r="3.5" '
                f'fill="white" stroke="{ln.colour}" stroke-width="1.5"/>'
            )
    out.append("</g></svg>")
    legend = [(a.colour, a.label, "area") for a in areas if a.label]
    legend += [(ln.colour, ln.label, "line") for ln in lines if ln.label]
    out += _legend(legend)
    return "\n".join(out)


def _legend(items: Sequence[tuple[str, str, str]]) -> list[str]:
    """A plot's legend: ``(colour, label, "line" | "area")`` each; nothing when empty."""
    if not items:
        return []
    out = ['<div class="legend">']
    for colour, label, kind in items:
        out.append(
            f'<span><i class="{kind}" style="background:{colour}"></i>{html.escape(label)}</span>'
        )
    out.append("</div>")
    return out


def _band_polygon(path: np.ndarray, cov: np.ndarray, k: float) -> tuple[np.ndarray, np.ndarray]:
    """The band ±``k``σ across the path: the covariance's spread along each point's normal."""
    d = np.gradient(path, axis=0) if len(path) > 1 else np.array([[1.0, 0.0]])
    norm = np.linalg.norm(d, axis=1, keepdims=True)
    d = np.where(norm > 1e-12, d / np.maximum(norm, 1e-12), np.array([1.0, 0.0]))
    n = np.stack([-d[:, 1], d[:, 0]], axis=1)
    sigma = np.sqrt(np.maximum(np.einsum("ni,nij,nj->n", n, cov, n), 0.0))
    left, right = path + k * sigma[:, None] * n, path - k * sigma[:, None] * n
    poly = np.concatenate([left, right[::-1]])
    return poly[:, 0], poly[:, 1]


# ---------------------------------------------------------------------------------------------
# The HTML page
# ---------------------------------------------------------------------------------------------

_CSS = """
body { font: 14px/1.45 system-ui, -apple-system, "Segoe UI", sans-serif; color: #222;
       max-width: 800px; margin: 24px auto; padding: 0 16px; }
h1 { font-size: 22px; margin-bottom: 4px; } h2 { font-size: 17px; margin-top: 28px;
     border-bottom: 1px solid #ddd; padding-bottom: 3px; }
.meta { color: #666; margin-top: 0; }
table { border-collapse: collapse; width: 100%; margin: 8px 0; font-size: 13px; }
th, td { text-align: left; padding: 3px 8px; border-bottom: 1px solid #eee; vertical-align: top; }
th { background: #f6f6f6; } td.num { text-align: right; font-variant-numeric: tabular-nums; }
tr.changed td { background: #fff7e0; } .note { color: #666; font-size: 12px; }
svg.plot { display: block; max-width: 100%; height: auto; margin-top: 10px; }
svg .title { font-size: 13px; font-weight: 600; fill: #222; }
svg .tick { font-size: 11px; fill: #555; } svg .label { font-size: 12px; fill: #333; }
svg .frame { fill: none; stroke: #999; } svg .grid { stroke: #e6e6e6; }
svg .zero { stroke: #888; stroke-dasharray: 3 3; }
.legend { font-size: 12px; margin: 2px 0 0 62px; } .legend span { margin-right: 14px;
  white-space: nowrap; } .legend i { display: inline-block; width: 14px; height: 3px;
  vertical-align: middle; margin-right: 5px; } .legend i.area { height: 10px; opacity: .4; }
.error { color: #b00020; } pre { white-space: pre-wrap; font-size: 12px; }
"""


def _unit(key: str) -> str:
    """The unit of a run metric, from its name (``step_us_p99``, ``max_heading_deg_all``)."""
    parts = key.split("_")
    if "us" in parts:
        return "µs"
    if "deg" in parts:
        return "deg"
    return {"m": "m", "s": "s"}.get(parts[-1], "")


def _value(v: Any) -> str:
    if v is None:
        return "—"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return f"{v:.4g}" if math.isfinite(v) else "—"
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{k}: {_value(x)}" for k, x in v.items()) + "}"
    return str(v)


def _table(
    header: Sequence[str], rows: Iterable[Sequence[Any]], *, changed: Sequence[bool] = ()
) -> str:
    e = html.escape
    out = ["<table><tr>" + "".join(f"<th>{e(h)}</th>" for h in header) + "</tr>"]
    for i, row in enumerate(rows):
        cls = ' class="changed"' if i < len(changed) and changed[i] else ""
        cells = []
        for v in row:
            num = isinstance(v, int | float) and not isinstance(v, bool)
            cells.append(f"<td{' class=num' if num else ''}>{e(_value(v))}</td>")
        out.append(f"<tr{cls}>" + "".join(cells) + "</tr>")
    out.append("</table>")
    return "\n".join(out)


def html_report(session: Session, *, compute: bool = True) -> str:
    """One self-contained HTML page of the session (module docstring); returns its text.

    Sections: sources, demonstrations (each in its own colour) with the learned path, its 2σ
    band and the robot's run; the run's lateral, heading and x/y errors over time; the
    learning summary, the run's metrics, and every parameter (those off their default marked).

    An arm session's page (:func:`_arm_html`): sources, the demonstrations per gesture with
    their validity, the learned joint trajectories with their 2σ band (one plot per joint, in
    degrees, the demonstrations faint), the reproduction's flange path (top and side views),
    the metrics, and the parameters the arm chain uses.
    """
    if session.kind == "arm":
        return _arm_html(session, compute)
    try:
        learned, run = _results(session, compute)
        why_none = ""
    except StudioError as exc:  # nothing to learn from, a run that fails: the page says why
        learned, run = _results(session, False)
        why_none = " ".join(str(exc).split())
    e = html.escape
    pipe = session.pipeline
    demos_report = pipe.demos_report()
    try:
        demos = pipe.demonstrations()
    except DataError as exc:
        demos, demos_error = None, str(exc)
    else:
        demos_error = ""

    body: list[str] = _head(session)

    # -- the workspace plot ---------------------------------------------------------------------
    body.append("<h2>Demonstrations and learned path</h2>")
    lines: list[_Line] = []
    areas: list[_Area] = []
    if demos is not None:
        for i, (did, (_, xy)) in enumerate(zip(demos.ids, demos.tracks, strict=True)):
            lines.append(_Line(xy[:, 0], xy[:, 1], PALETTE[i % len(PALETTE)], did, 1.3))
    if learned is not None:
        plan = learned.plan
        bx, by = _band_polygon(plan.path, plan.covariance, 2.0)
        areas.append(_Area(bx, by, BAND_COLOUR, "learned path's 2σ band"))
        lines.append(
            _Line(plan.path[:, 0], plan.path[:, 1], PATH_COLOUR, "learned path", 2.4, marker=True)
        )
    if run is not None:
        lines.append(
            _Line(
                run.series["x"],
                run.series["y"],
                ROBOT_COLOUR,
                "robot (simulated run)",
                1.4,
                dash="5 3",
            )
        )
    if lines:
        body.append(
            svg_plot(
                lines,
                areas,
                xlabel="x [m]",
                ylabel="y [m]",
                equal=True,
                height=440,
                uid="workspace",
                title="workspace (start ●, goal ○)",
            )
        )
    if demos_error and demos_error != why_none:
        body.append(f'<p class="error">{e(demos_error)}</p>')
    if why_none:
        body.append(f'<p class="error">No results: {e(why_none)}</p>')
    rows = [
        (d["id"], d["recording"], d["start_s"], d["end_s"], d["length_m"], d["selected"])
        for d in demos_report["demos"]
    ]
    body.append(
        _table(("demonstration", "source", "start [s]", "end [s]", "length [m]", "selected"), rows)
    )
    for rid, msg in demos_report["errors"].items():
        body.append(f'<p class="error">{e(rid)}: {e(msg)}</p>')

    # -- the run's errors over time ------------------------------------------------------------
    if run is not None:
        s = run.series
        t = np.asarray(s["t"], float)
        sm = run.summary
        body.append(
            f"<h2>Tracked run: {e(str(sm.get('scenario', '')))} scenario, "
            f"{e(str(sm.get('compensator', '')))} compensator</h2>"
        )
        body.append(
            svg_plot(
                [_Line(t, np.asarray(s["lateral"]) * 100.0, ROBOT_COLOUR)],
                xlabel="t [s]",
                ylabel="lateral [cm]",
                title="lateral error",
                zero_line=True,
                uid="lateral",
            )
        )
        body.append(
            svg_plot(
                [_Line(t, np.degrees(np.asarray(s["heading_err"])), "#9467bd")],
                xlabel="t [s]",
                ylabel="heading [deg]",
                title="heading error",
                zero_line=True,
                uid="heading",
            )
        )
        body.append(
            svg_plot(
                [
                    _Line(t, np.asarray(s["x_err"]) * 100.0, PALETTE[0], "x error"),
                    _Line(t, np.asarray(s["y_err"]) * 100.0, PALETTE[1], "y error"),
                ],
                xlabel="t [s]",
                ylabel="error [cm]",
                zero_line=True,
                uid="xy",
                title="position error against the time reference",
            )
        )
        body.append("<h2>Run metrics</h2>")
        body.append(_table(("metric", "value", "unit"), ((k, v, _unit(k)) for k, v in sm.items())))
    elif not compute or why_none:
        body.append('<p class="note">No tracked run in this session yet.</p>')

    # -- learning and parameters -----------------------------------------------------------------
    if learned is not None:
        rep = learned.report
        body.append("<h2>Learning</h2>")
        body.append(
            _table(
                ("skill", "value"),
                [(k, v) for k, v in rep.get("skill", {}).items()]
                + [(f"plan.{k}", v) for k, v in rep.get("plan", {}).items()],
            )
        )
        body.append(
            '<p class="note">n_components is the K chosen; band_max_m is the largest 1σ '
            "half-width of the band (the plot draws 2σ).</p>"
        )
    body += _tail(session)
    return _page(session, body, _CSS)


def _head(session: Session) -> list[str]:
    """The page's title, dates and sources table (every session kind)."""
    e = html.escape
    return [
        f"<h1>{e(session.name)}</h1>",
        f'<p class="meta">LfD Studio session · created {e(session.created)} · modified '
        f"{e(session.modified)} · studio {e(session.studio_version)} (report by studio "
        f"{e(__version__)})</p>",
        "<h2>Sources</h2>",
        _table(
            ("id", "file", "kind", "bytes", "SHA-256"),
            (
                (s.id, s.name, _SOURCE_KINDS.get(s.kind, s.kind), s.size, s.sha256[:16] + "…")
                for s in session.sources
            ),
        ),
    ]


#: How the sources table names a source's kind (others: as they are).
_SOURCE_KINDS: dict[str, str] = {
    "trajectory": "demonstration table",
    "joints": "joint table (kinesthetic)",
}


def _tail(session: Session, groups: Sequence[str] | None = None) -> list[str]:
    """The notes and the parameters (of ``groups`` only, when given; those off their default
    marked)."""
    from studio.pipeline import describe

    e = html.escape
    body: list[str] = []
    if session.notes:
        body.append("<h2>Notes</h2>")
        for key, text in session.notes.items():
            if "\n" in text.strip() or len(text) > 600:  # a licence: folded, as typed
                body.append(f"<details><summary>{e(key)}</summary><pre>{e(text)}</pre></details>")
            else:
                body.append(f"<p><b>{e(key)}</b>: {e(text)}</p>")
    body.append("<h2>Parameters</h2>")
    info = describe()
    current = session.params.model_dump(mode="json")
    prow, changed = [], []
    for name, meta in info.items():
        ns, field = name.split(".", 1)
        if groups is not None and ns not in groups:
            continue
        value = current[ns][field]
        prow.append((name, value, meta["default"], meta["description"]))
        changed.append(value != meta["default"])
    body.append(_table(("parameter", "value", "default", "meaning"), prow, changed=changed))
    body.append('<p class="note">Highlighted: changed from the default.</p>')
    return body


def _page(session: Session, body: Sequence[str], css: str) -> str:
    """The self-contained page around ``body``."""
    e = html.escape
    return (
        '<!DOCTYPE html>\n<html lang="en">\n<head>\n<meta charset="utf-8">\n'
        '<meta name="viewport" content="width=device-width, initial-scale=1">\n'
        f"<title>{e(session.name)} · LfD Studio report</title>\n<style>{css}</style>\n"
        "</head>\n<body>\n" + "\n".join(body) + "\n</body>\n</html>\n"
    )


# ---------------------------------------------------------------------------------------------
# An arm session's page
# ---------------------------------------------------------------------------------------------

#: Added to :data:`_CSS` on an arm session's page: small plots two to a row.
_ARM_CSS = """
h3 { font-size: 15px; margin: 18px 0 2px; }
.grid2 { display: grid; grid-template-columns: 1fr 1fr; column-gap: 16px; }
.grid2 svg.plot { margin-top: 6px; }
"""
#: The parameter groups an arm session's results depend on (``session.learn_params``).
_ARM_GROUPS: tuple[str, ...] = ("recording", "demos", "arm")


def _dropped(counts: dict[str, int]) -> str:
    """``"untracked 2, velocity 17"``; ``"none"`` when nothing was dropped."""
    return ", ".join(f"{r} {n}" for r, n in counts.items()) or "none"


def _on_plan_time(t: Sequence[float], t0: float, duration: float) -> np.ndarray:
    """A demonstration's times on the learned trajectory's: normalised s = (t − t₀)/(t_end − t₀)
    (how :func:`studio.pipeline.arm.learn_arm` aligns them), stretched to the learned
    duration."""
    tt = np.asarray(t, dtype=np.float64)
    span = tt[-1] - tt[0] if len(tt) > 1 else 0.0
    u = (tt - tt[0]) / span if span > 0 else np.zeros_like(tt)
    return t0 + u * duration


def _arm_html(session: Session, compute: bool) -> str:
    """:func:`html_report` of an arm session."""
    from studio.pipeline.arm import arm_demos_view
    from studio.robot.sawyer import load_sawyer

    try:
        learned, run = _results(session, compute)
        why_none = ""
    except StudioError as exc:  # nothing to learn from: the page says why
        learned, run = _results(session, False)
        why_none = " ".join(str(exc).split())
    e = html.escape
    errors: dict[str, str] = {}
    view = arm_demos_view(session.pipeline, errors=errors)
    plan = learned.plan if learned is not None else None
    used = list(plan.demo_ids) if plan is not None else []
    body = _head(session)

    # -- the demonstrations, gesture by gesture -------------------------------------------------
    body.append("<h2>Demonstrations</h2>")
    gestures = list(dict.fromkeys(d["gesture"] for d in view))
    for g in gestures:
        members = [d for d in view if d["gesture"] == g]
        shown = plan is not None and g == plan.gesture
        body.append(f"<h3>Gesture {e(g)}{' (learned and shown)' if shown else ''}</h3>")
        body.append(
            _table(
                (
                    "demonstration",
                    "origin",
                    "frames",
                    "valid",
                    "valid [%]",
                    "dropped (by reason)",
                    "selected",
                    "learned from",
                ),
                (
                    (
                        d["id"],
                        d["origin"],
                        d["frames"],
                        d["valid"],
                        100.0 * d["valid_fraction"],
                        _dropped(d["dropped"]),
                        d["selected"],
                        (d["id"] in used) if shown else None,
                    )
                    for d in members
                ),
            )
        )
    for rid, msg in errors.items():
        body.append(f'<p class="error">{e(rid)}: {e(msg)}</p>')
    if why_none:
        body.append(f'<p class="error">No results: {e(why_none)}</p>')
    body.append(
        '<p class="note">Only valid frames are kept: a frame is dropped for the first reason '
        "that fails (untracked, short_vector, collinear, not_finite, ik_failed, joint_limit, "
        "velocity: docs/arm.md). A demonstration with fewer than 10 valid frames is not learned "
        "from.</p>"
    )

    # -- the learned joint trajectories ---------------------------------------------------------
    colour = {did: PALETTE[i % len(PALETTE)] for i, did in enumerate(used)}
    origin = {d["id"]: d["origin"] for d in view}
    demos = [d for d in view if d["id"] in colour]
    if plan is not None:
        t = np.asarray(plan.t, dtype=np.float64)
        t0, dur = float(t[0]), float(t[-1] - t[0])
        on_t = {d["id"]: _on_plan_time(d["t"], t0, dur) for d in demos}
        qd = {d["id"]: np.degrees(np.asarray(d["q"], dtype=np.float64)) for d in demos}
        mean, band = np.degrees(plan.mean), np.degrees(plan.band)
        q = np.degrees(plan.q)
        clipped = bool(np.max(np.abs(plan.q - plan.mean)) > 1e-6)  # the limits changed it
        rep = learned.report if learned is not None else {}
        pca = rep.get("pca")
        body.append(f"<h2>Learned joint trajectories: gesture {e(plan.gesture)}</h2>")
        body.append(
            f"<p>GMM/GMR over time with K = {plan.n_components} components "
            + (
                f"after PCA from 7-D to {pca}-D (variance kept "
                f"{100.0 * plan.pca_variance_kept:.1f} %)"
                if pca
                else "in full 7-D"
            )
            + f", from {len(used)} demonstration{'s' if len(used) != 1 else ''}; "
            f"{len(t)} samples over {dur:.2f} s.</p>"
        )
        items = [(colour[d["id"]], f"{d['id']} ({d['origin']})", "line") for d in demos] + [
            (BAND_COLOUR, "GMR mean ± 2σ", "area"),
            (PATH_COLOUR, "learned (played)", "line"),
        ]
        if clipped:
            items.append((PATH_COLOUR, "GMR mean before the limits (dotted)", "line"))
        body += _legend(items)
        body.append('<div class="grid2">')
        for j, (name, what) in enumerate(_ARM_JOINTS):
            lines = [
                _Line(
                    on_t[did],
                    qd[did][:, j],
                    colour[did],
                    width=1.0,
                    dash="4 2" if origin[did] == "kinesthetic" else "",
                    opacity=0.55,
                )
                for did in on_t
            ]
            if clipped:
                lines.append(_Line(t, mean[:, j], PATH_COLOUR, width=1.2, dash="2 2"))
            lines.append(_Line(t, q[:, j], PATH_COLOUR, width=2.0))
            area = _Area(
                np.r_[t, t[::-1]],
                np.r_[mean[:, j] + band[:, j], (mean[:, j] - band[:, j])[::-1]],
                BAND_COLOUR,
            )
            body.append(
                svg_plot(
                    lines,
                    [area],
                    xlabel="t [s]",
                    ylabel=f"{name} [deg]",
                    title=f"{name} · {what}",
                    width=380,
                    height=230,
                    uid=f"joint{j}",
                )
            )
        body.append("</div>")
        body.append(
            '<p class="note">Angles in degrees (the files: radians). Each demonstration is drawn '
            "on its normalised time stretched to the learned duration (how they are aligned for "
            "learning: by their start and end, no DTW); kinesthetic ones dashed. The band is "
            "the GMR mean ± 2σ per joint.</p>"
        )
    elif not why_none:
        body.append('<p class="note">No learned gesture in this session yet.</p>')

    # -- the reproduction: the flange path --------------------------------------------------------
    if run is not None:
        s = run.series
        g = e(str(run.summary.get("gesture", "")))
        body.append(f"<h2>Reproduction on the simulated Sawyer: gesture {g}</h2>")
        model = load_sawyer()
        fk = {
            d["id"]: model.forward(np.asarray(d["q"], dtype=np.float64))[:, -1, :3, 3]
            for d in demos
            if len(d["q"])
        }
        ee = np.column_stack([np.asarray(s[k], dtype=np.float64) for k in ("ee_x", "ee_y", "ee_z")])
        body += _legend(
            [(colour[did], f"{did} (flange by FK)", "line") for did in fk]
            + [(ROBOT_COLOUR, "reproduction (start ●, end ○)", "line")]
        )
        body.append('<div class="grid2">')
        for k, (axis, view_name) in enumerate(((1, "top view (x–y)"), (2, "side view (x–z)"))):
            lines = [
                _Line(p[:, 0], p[:, axis], colour[did], width=1.0, opacity=0.55)
                for did, p in fk.items()
            ]
            lines.append(_Line(ee[:, 0], ee[:, axis], ROBOT_COLOUR, width=2.0, marker=True))
            body.append(
                svg_plot(
                    lines,
                    xlabel="x [m]",
                    ylabel=f"{'yz'[k]} [m]",
                    title=f"flange path, {view_name}",
                    equal=True,
                    width=380,
                    height=330,
                    uid=f"flange{'yz'[k]}",
                )
            )
        body.append("</div>")
        body.append(
            '<p class="note">The flange (right_hand) in Sawyer\'s base frame, x forward, z up; '
            "the demonstrations' by forward kinematics of their valid frames.</p>"
        )
    elif plan is not None and not why_none:
        body.append('<p class="note">No reproduction in this session yet.</p>')

    # -- the metrics ------------------------------------------------------------------------------
    body.append("<h2>Metrics</h2>")
    allv = _arm_validity(view)
    rows: list[tuple[str, Any, str]] = [
        ("frames (every source)", allv["frames"], "frames"),
        ("valid (every source)", 100.0 * allv["valid_fraction"], "%"),
    ]
    rows += [(f"dropped: {r}", n, "frames") for r, n in allv["dropped"].items()]
    if plan is not None and learned is not None:
        rep = learned.report
        gv = _arm_validity([d for d in view if d["gesture"] == plan.gesture])
        rows += [
            (f"valid (gesture {plan.gesture})", 100.0 * gv["valid_fraction"], "%"),
            ("demonstrations learned from", len(used), ""),
            ("GMM components K", plan.n_components, ""),
            ("K requested", rep.get("n_components_requested"), ""),
            ("PCA", f"{rep['pca']}-D" if rep.get("pca") else "none (full 7-D)", ""),
            ("PCA variance kept", 100.0 * plan.pca_variance_kept, "%"),
            ("flange error (mean distance to the demonstrations)", plan.ee_error_cm, "cm"),
            ("duration", plan.duration_s, "s"),
        ]
    if run is not None:
        sm = run.summary
        rows += [
            ("reproduction within Sawyer's limits", sm.get("within_limits"), ""),
            (
                "fastest joint (of its velocity limit)",
                100.0 * float(sm.get("max_velocity_fraction", float("nan"))),
                "%",
            ),
            ("reproduction samples", sm.get("samples"), ""),
        ]
    body.append(_table(("metric", "value", "unit"), rows))
    if plan is not None:
        rms = np.degrees(np.asarray(plan.rms_joint_error_rad, dtype=np.float64))
        body.append(
            _table(
                (
                    "joint",
                    "turns",
                    "RMS joint error [deg]",
                    "largest 2σ [deg]",
                    "learned min [deg]",
                    "learned max [deg]",
                ),
                (
                    (
                        name,
                        what,
                        float(rms[j]),
                        float(np.max(np.degrees(plan.band[:, j]))),
                        float(np.min(np.degrees(plan.q[:, j]))),
                        float(np.max(np.degrees(plan.q[:, j]))),
                    )
                    for j, (name, what) in enumerate(_ARM_JOINTS)
                ),
            )
        )
        body.append(
            '<p class="note">RMS joint error and flange error: the learned trajectory against '
            "each demonstration it was learned from, on normalised time; 2σ: the band's "
            "half-width.</p>"
        )

    body += _tail(session, _ARM_GROUPS)
    body.append(
        '<p class="note">The parameters an arm session uses (floor, skill, plan and run belong '
        "to the mobile robot's chain).</p>"
    )
    return _page(session, body, _CSS + _ARM_CSS)
