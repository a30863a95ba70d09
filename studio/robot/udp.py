"""Joint angles to a robot bridge over UDP, one datagram per sample, at a held rate.

The arm paper's system (Ogenyi, Ju and Liu, "An Intuitive Robot Learning from Human
Demonstration") sends the joint angles computed on the Kinect PC to the Sawyer over UDP. Here a
joint trajectory is resampled to the stream's rate, kept inside the joint's position and velocity
limits, and sent one sample per datagram as JSON::

    {"seq": 0, "t": 0.0, "names": ["right_j0", ..., "right_j6"], "q": [7 floats, rad],
     "valid": true}

``seq`` counts from 0; ``t`` is the sample's time from the start of the stream [s]; after the
trajectory's end the last sample is held (sent again with new ``seq`` and ``t``) until the
stream's duration. The rate is held by a monotonic clock against the stream's start (sample k is
due at start + k / rate), so it does not drift however long the stream runs; a sample that is
late is sent at once, never skipped. A receiver a ROS node can wrap is in ``docs/arm.md``.
"""

from __future__ import annotations

import json
import socket
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from studio.errors import ConfigError

#: Most datagrams per second the stream sends (a bridge reads at 100–1000 Hz).
MAX_RATE_HZ = 1000.0


@dataclass(frozen=True)
class StreamReport:
    """What a stream sent: ``sent`` datagrams over ``duration_s`` (wall clock) at ``rate_hz``;
    ``clipped`` and ``rate_limited`` samples that the position and velocity limits changed;
    ``max_late_s`` the latest a datagram left after its due time; ``stopped`` whether it was
    stopped before its end."""

    sent: int
    duration_s: float
    rate_hz: float
    clipped: int
    rate_limited: int
    max_late_s: float
    stopped: bool

    @property
    def achieved_hz(self) -> float:
        """The rate the datagrams went out at, first to last (0 for fewer than two)."""
        return (self.sent - 1) / self.duration_s if self.duration_s > 0 else 0.0

    def as_dict(self) -> dict[str, float | int | bool]:
        """JSON-ready: the fields, ``achieved_hz``, and ``max_late_ms`` for ``max_late_s``."""
        return {
            "sent": self.sent,
            "duration_s": self.duration_s,
            "rate_hz": self.rate_hz,
            "achieved_hz": self.achieved_hz,
            "clipped": self.clipped,
            "rate_limited": self.rate_limited,
            "max_late_ms": 1e3 * self.max_late_s,
            "stopped": self.stopped,
        }


def resample(
    t: np.ndarray, q: np.ndarray, rate_hz: float, duration_s: float | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """The trajectory at ``rate_hz``: times k / rate from 0 (s, (K,)) and q (K, J) by linear
    interpolation of ``q`` (N, J) at ``t`` (N,) s (shifted to start at 0), then its last sample
    held until ``duration_s`` (default: the trajectory's length)."""
    t = np.asarray(t, dtype=np.float64)
    q = np.asarray(q, dtype=np.float64)
    if q.ndim != 2 or len(q) != len(t) or len(t) == 0:
        raise ConfigError(f"a trajectory is t (N,) and q (N, J), got {t.shape} and {q.shape}")
    if not (np.isfinite(t).all() and np.isfinite(q).all()):
        raise ConfigError("the trajectory has non-finite times or angles")
    if np.any(np.diff(t) <= 0):
        raise ConfigError("the trajectory's times must increase")
    if not 0 < rate_hz <= MAX_RATE_HZ:
        raise ConfigError(f"--rate: expected 0 < HZ <= {MAX_RATE_HZ:g}, got {rate_hz:g}")
    t = t - t[0]
    length = float(t[-1])
    duration = length if duration_s is None else float(duration_s)
    if not np.isfinite(duration) or duration < 0:
        raise ConfigError(f"--duration: expected a time >= 0 s, got {duration_s}")
    k = np.arange(int(np.floor(duration * rate_hz + 1e-9)) + 1)
    tk = k / rate_hz
    qk = np.column_stack([np.interp(tk, t, q[:, j]) for j in range(q.shape[1])])
    return tk, qk


def limit(
    q: np.ndarray,
    lower: Sequence[float],
    upper: Sequence[float],
    velocity: Sequence[float],
    dt: float,
) -> tuple[np.ndarray, int, int]:
    """``q`` (K, J) inside the position limits and stepping at most ``velocity`` · dt per
    sample: clip, then rate-limit from the first sample on. Returns the limited q and how many
    samples each changed (clipped, rate-limited)."""
    lo, hi, v = (np.asarray(a, dtype=np.float64) for a in (lower, upper, velocity))
    clipped = np.clip(q, lo, hi)
    n_clipped = int(np.count_nonzero((clipped != q).any(axis=1)))
    out = clipped.copy()
    step = v * dt
    n_rate = 0
    for k in range(1, len(out)):
        d = np.clip(clipped[k] - out[k - 1], -step, step)
        if np.any(d != clipped[k] - out[k - 1]):
            n_rate += 1
        out[k] = out[k - 1] + d
    return out, n_clipped, n_rate


def datagram(seq: int, t: float, names: Sequence[str], q: np.ndarray, valid: bool = True) -> bytes:
    """One sample as the stream's JSON datagram (UTF-8)."""
    return json.dumps(
        {
            "seq": seq,
            "t": round(t, 6),
            "names": list(names),
            "q": [float(x) for x in q],
            "valid": bool(valid),
        },
        separators=(",", ":"),
    ).encode()


def parse_address(text: str) -> tuple[str, int]:
    """``"HOST:PORT"`` (``[::1]:PORT`` for IPv6) → (host, port), or a one-line ConfigError."""
    host, sep, port = text.rpartition(":")
    host = host.strip("[]")
    if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise ConfigError(f"--udp {text!r}: expected HOST:PORT, e.g. 127.0.0.1:9000", field="udp")
    return host, int(port)


def stream(
    t: np.ndarray,
    q: np.ndarray,
    *,
    address: tuple[str, int] = ("127.0.0.1", 9000),
    names: Sequence[str],
    lower: Sequence[float],
    upper: Sequence[float],
    velocity: Sequence[float],
    rate_hz: float = 100.0,
    duration_s: float | None = None,
    stop: threading.Event | None = None,
    on_sample: Callable[[int], None] | None = None,
    clock: Callable[[], float] = time.monotonic,
    sleep: Callable[[float], None] = time.sleep,
) -> StreamReport:
    """Send the trajectory ``q`` (N, J) at ``t`` (N,) s to ``address`` as described in the
    module docstring; returns when done or when ``stop`` is set."""
    if len(names) != np.asarray(q).shape[-1]:
        raise ConfigError(f"{len(names)} joint names for {np.asarray(q).shape[-1]} joints")
    tk, qk = resample(t, q, rate_hz, duration_s)
    qk, n_clip, n_rate = limit(qk, lower, upper, velocity, 1.0 / rate_hz)
    family = socket.AF_INET6 if ":" in address[0] else socket.AF_INET
    late = 0.0
    sent = 0
    with socket.socket(family, socket.SOCK_DGRAM) as sock:
        start = clock()
        for k in range(len(tk)):
            if stop is not None and stop.is_set():
                break
            due = start + tk[k]
            wait = due - clock()
            if wait > 0:
                sleep(wait)
            late = max(late, clock() - due)
            sock.sendto(datagram(k, float(tk[k]), names, qk[k]), address)
            sent += 1
            if on_sample is not None:
                on_sample(k)
        elapsed = clock() - start
    return StreamReport(
        sent=sent,
        duration_s=elapsed,
        rate_hz=rate_hz,
        clipped=n_clip,
        rate_limited=n_rate,
        max_late_s=late,
        stopped=sent < len(tk),
    )
