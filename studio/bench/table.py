"""Timing helper and the benchmark table format."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class BenchRow:
    """One line of the benchmark table.

    ``ours_s`` and ``peer_s`` are seconds per call (median of repeats). ``ratio`` is
    ``peer_s / ours_s`` (above 1: ours is faster). ``target`` says what the issue asks for and
    ``note`` anything a reader needs (accuracy reached, iterations, "peer not installed").
    """

    section: str
    what: str
    ours_s: float
    peer: str = ""
    peer_s: float | None = None
    target: str = ""
    note: str = ""

    @property
    def ratio(self) -> float | None:
        if self.peer_s is None or self.ours_s <= 0:
            return None
        return self.peer_s / self.ours_s

    def as_dict(self) -> dict[str, object]:
        return {
            "section": self.section,
            "what": self.what,
            "ours_s": self.ours_s,
            "peer": self.peer,
            "peer_s": self.peer_s,
            "ratio": self.ratio,
            "target": self.target,
            "note": self.note,
        }


def time_call(fn: Callable[[], object], *, repeat: int = 7, min_time_s: float = 0.05) -> float:
    """Median seconds per call of ``fn``.

    Each of ``repeat`` samples runs ``fn`` enough times in a row to last at least ``min_time_s``
    (so sub-millisecond calls are not dominated by timer resolution); one warm-up call first.
    """
    fn()
    t0 = time.perf_counter()
    fn()
    once = max(time.perf_counter() - t0, 1e-9)
    inner = max(1, int(min_time_s / once))
    samples = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(inner):
            fn()
        samples.append((time.perf_counter() - t0) / inner)
    return float(np.median(samples))


def _fmt_time(s: float | None) -> str:
    if s is None:
        return "-"
    if s < 1e-3:
        return f"{s * 1e6:.1f} µs"
    if s < 1.0:
        return f"{s * 1e3:.2f} ms"
    return f"{s:.2f} s"


def format_table(rows: list[BenchRow]) -> str:
    """A plain-text table: section, what, ours, peer, peer time, ratio, target, note."""
    header = ("section", "what", "ours", "peer", "peer time", "peer/ours", "target", "note")
    body = [
        (
            r.section,
            r.what,
            _fmt_time(r.ours_s),
            r.peer or "-",
            _fmt_time(r.peer_s),
            f"{r.ratio:.1f}x" if r.ratio is not None else "-",
            r.target,
            r.note,
        )
        for r in rows
    ]
    widths = [
        max(len(h), *(len(b[i]) for b in body)) if body else len(h) for i, h in enumerate(header)
    ]
    lines = ["  ".join(h.ljust(w) for h, w in zip(header, widths, strict=True))]
    lines.append("  ".join("-" * w for w in widths))
    lines += ["  ".join(c.ljust(w) for c, w in zip(b, widths, strict=True)) for b in body]
    return "\n".join(lines)
