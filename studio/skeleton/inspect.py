"""``studio inspect FILE``: what a recording holds and what the skeleton stage makes of it."""

from __future__ import annotations

import math
import os

import numpy as np

from studio.skeleton.floor import FloorFit
from studio.skeleton.model import N_JOINTS, Confidence, Recording
from studio.skeleton.segment import Analysis, analyse_recording

#: The keys of :func:`inspect_recording`'s result, in order.
INSPECT_KEYS: tuple[str, ...] = (
    "format", "frames", "duration_s", "rate_hz", "bodies", "joints", "confidence", "floor",
    "ground_track", "segments",
)  # fmt: skip


def _finite(x: float) -> float | None:
    """JSON has no NaN: ``None`` for a non-finite number."""
    return float(x) if math.isfinite(x) else None


def floor_note(fit: FloorFit, fmt: str) -> str:
    """One line on how the floor was found; for the default estimate, why and how to fix it."""
    if fit.method != "default":
        return fit.note
    refused = next((a for a in fit.attempts if a.startswith("fit refused: ")), "")
    reason = refused.removeprefix("fit refused: ") or "no fit"
    height = (
        "the height of the BVH origin above the floor"
        if fmt == "bvh"
        else "the sensor's height above the floor"
    )
    return (
        f"floor not fitted: {reason}; the height and tilt are a guess. Pass --sensor-height "
        f"({height}, m) and --tilt (degrees, positive looking down)"
    )


def summarise(recording: Recording, analysis: Analysis) -> dict[str, object]:
    """The :func:`inspect_recording` dictionary of an already analysed recording."""
    times = recording.times
    steps = np.diff(times)
    rate = 1.0 / float(np.median(steps)) if steps.size and np.median(steps) > 0 else math.nan
    counts = np.zeros(3)
    for body in recording.bodies:
        present = body.present
        conf = body.confidence[present]
        finite = np.isfinite(body.positions[present]).all(axis=2)
        conf = np.where(finite, conf, Confidence.MISSING)
        counts += np.bincount(conf.ravel(), minlength=3)[:3]
    total = counts.sum()
    frac = counts / total if total else np.zeros(3)
    fl = analysis.floor
    bbox = analysis.track.bbox_m
    return {
        "format": recording.source.format,
        "frames": recording.n_frames,
        "duration_s": float(recording.duration_s),
        "rate_hz": _finite(rate),
        "bodies": [{"id": b.body_id, "frames": int(b.present.sum())} for b in recording.bodies],
        "joints": N_JOINTS,
        "confidence": {
            "tracked": float(frac[Confidence.TRACKED]),
            "inferred": float(frac[Confidence.INFERRED]),
            "missing": float(frac[Confidence.MISSING]),
        },
        "floor": {
            "method": fl.method,
            "height_m": _finite(fl.height_m),
            "tilt_deg": _finite(fl.tilt_deg),
            "ok": bool(fl.ok),
            "note": floor_note(fl, recording.source.format),
        },
        "ground_track": {
            "length_m": float(analysis.track.length_m),
            "bbox_m": [_finite(v) for v in bbox],
        },
        "segments": [s.as_dict() for s in analysis.segments],
    }


def inspect_recording(
    path: str | os.PathLike[str],
    *,
    body: str | None = None,
    sensor_height_m: float | None = None,
    tilt_deg: float | None = None,
    bvh_unit: str = "auto",
) -> dict[str, object]:
    """Read, clean and analyse a recording file; a JSON-ready summary.

    ``bvh_unit`` (``"auto"``, ``"m"``, ``"cm"``, ``"mm"``, ``"inch"``) applies to BVH files only.

    Keys (exactly :data:`INSPECT_KEYS`): ``format``, ``frames``, ``duration_s``, ``rate_hz``
    (median frame rate of the file), ``bodies`` (``[{id, frames}]``), ``joints`` (25),
    ``confidence`` (fractions ``tracked``/``inferred``/``missing`` of the joint samples of every
    body in the frames it appears in), ``floor`` (``method``, ``height_m``, ``tilt_deg``, ``ok``,
    and ``note``: how the floor was found, and for ``method == "default"`` why no fit and which
    options fix it; for BVH ``height_m`` is the height of the BVH origin above the floor),
    ``ground_track`` (``length_m``, ``bbox_m`` = ``[x_min, y_min, x_max, y_max]`` in the floor
    frame), ``segments`` (``[{start_s, end_s, activity}]``). Non-finite numbers are ``None``.

    Raises
    ------
    RecordingFormatError, DataError, ConfigError
        As the readers, :func:`~studio.skeleton.clean.clean_recording` and
        :func:`~studio.skeleton.floor.fit_floor` do.
    """
    from studio.skeleton.readers import read_recording

    recording = read_recording(path, bvh_unit=bvh_unit)
    analysis = analyse_recording(
        recording, body=body, sensor_height_m=sensor_height_m, tilt_deg=tilt_deg
    )
    return summarise(recording, analysis)


def _num(v: object, fmt: str) -> str:
    return "-" if v is None else format(v, fmt)


def format_inspect(summary: dict[str, object]) -> str:
    """A human-readable multi-line report of an :func:`inspect_recording` summary."""
    s = summary
    conf = s["confidence"]
    fl = s["floor"]
    gt = s["ground_track"]
    bodies = s["bodies"]
    lines = [
        f"format      {s['format']}",
        f"frames      {s['frames']} over {_num(s['duration_s'], '.2f')} s "
        f"(median {_num(s['rate_hz'], '.1f')} Hz), {s['joints']} joints",
        f"bodies      {len(bodies)}: "  # type: ignore[arg-type]
        + ", ".join(f"{b['id']} ({b['frames']} frames)" for b in bodies),  # type: ignore[union-attr]
        f"confidence  tracked {conf['tracked']:.1%}, inferred {conf['inferred']:.1%}, "  # type: ignore[index]
        f"missing {conf['missing']:.1%}",  # type: ignore[index]
        f"floor       {fl['method']}{'' if fl['ok'] else ' (not trustworthy)'}: "  # type: ignore[index]
        + (
            f"BVH origin {_num(fl['height_m'], '.3f')} m above the floor, frame tilted "  # type: ignore[index]
            if s["format"] == "bvh"
            else f"sensor {_num(fl['height_m'], '.3f')} m high, tilted "  # type: ignore[index]
        )
        + f"{_num(fl['tilt_deg'], '.1f')}°",  # type: ignore[index]
    ]
    if not fl["ok"] and fl.get("note"):  # type: ignore[index, union-attr]
        lines.append(f"            {fl['note']}")  # type: ignore[index]
    bbox = gt["bbox_m"]  # type: ignore[index]
    box = (
        "-"
        if any(v is None for v in bbox)
        else (f"x {bbox[0]:.2f}..{bbox[2]:.2f} m, y {bbox[1]:.2f}..{bbox[3]:.2f} m")
    )
    lines.append(f"ground      {gt['length_m']:.2f} m of CoG track; {box}")  # type: ignore[index]
    segs = s["segments"]
    lines.append(f"segments    {len(segs)}")  # type: ignore[arg-type]
    for seg in segs:  # type: ignore[union-attr]
        lines.append(f"  {seg['start_s']:7.2f} .. {seg['end_s']:7.2f} s  {seg['activity']}")
    return "\n".join(lines)
