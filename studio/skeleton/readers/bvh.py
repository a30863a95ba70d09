"""BioVision hierarchy (BVH) motion capture, mapped onto the Kinect v2 body model.

A BVH file is a ``HIERARCHY`` (``ROOT``/``JOINT``/``End Site`` blocks with an ``OFFSET`` and
``CHANNELS``, each joint with its own channel and rotation order) and a ``MOTION`` block
(``Frames: N``, ``Frame Time: dt``, N lines of channel values, angles in degrees).

Forward kinematics, per joint ``j`` with parent ``p`` and channels in file order::

    R_j = R_p · R_c1(a1) · R_c2(a2) · R_c3(a3)      (rotation channels, in their order)
    x_j = x_p + R_p · t_j

where ``t_j`` is the joint's OFFSET with any position channel replacing its component (for the
root this makes the position channels the root's absolute position, as Blender and PyMO read
them), and ``R_X``, ``R_Y``, ``R_Z`` are the right-handed elementary rotations. So a joint with
``Zrotation Xrotation Yrotation`` turns as ``R_z(a) R_x(b) R_y(c)`` (intrinsic Z, X, Y).

The BVH world frame is kept (y up by convention), scaled to metres by ``unit``; named joints are
mapped onto the 25 Kinect v2 joints (:data:`BVH_ALIASES`), the rest of the body model is MISSING.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from studio.errors import ConfigError, RecordingFormatError
from studio.skeleton.model import (
    JOINT_INDEX,
    JOINT_NAMES,
    N_JOINTS,
    BodyTrack,
    Confidence,
    Recording,
    Source,
)
from studio.skeleton.readers._common import (
    MAX_ABS_COORD_M,
    MAX_BODY_FRAMES,
    MAX_SPAN_S,
    MIN_STEP_S,
    decode_text,
    is_number_token,
    num,
    strict_ascii,
)

#: Metres per file unit for the units ``read_bvh`` accepts besides ``"auto"``.
BVH_UNITS: dict[str, float] = {"m": 1.0, "cm": 0.01, "mm": 0.001, "inch": 0.0254}
#: ``unit="auto"``: rest-pose figure size (file units) -> unit. The bands overlap nowhere and
#: each maps to a figure of 0.3 to 3 m (inches: 0.76 to 2.03 m, so an adult in inches is never
#: taken for centimetres, and a 62.7-unit figure is 1.59 m).
AUTO_BANDS: tuple[tuple[float, float, str], ...] = (
    (0.3, 3.0, "m"),
    (30.0, 80.0, "inch"),
    (80.0, 300.0, "cm"),
    (300.0, 3000.0, "mm"),
)
_MAX_ABS_ANGLE_DEG = 1e6

_CHANNEL_KINDS: dict[str, tuple[str, int]] = {
    "xposition": ("pos", 0), "yposition": ("pos", 1), "zposition": ("pos", 2),
    "xrotation": ("rot", 0), "yrotation": ("rot", 1), "zrotation": ("rot", 2),
}  # fmt: skip


def _side(templates: tuple[str, ...]) -> dict[str, tuple[str, ...]]:
    """Left and right alias lists from templates with ``{s}`` (left/right) and ``{c}`` (l/r)."""
    return {
        side: tuple(t.format(s=word, c=letter) for t in templates)
        for side, word, letter in (("Left", "left", "l"), ("Right", "right", "r"))
    }


def _build_aliases() -> dict[str, tuple[str, ...]]:
    # Names are compared normalised (see _norm): lower case, alphanumerics only, any namespace
    # prefix such as "mixamorig:" dropped; an End Site is "<parent>/end". First match wins and a
    # BVH joint serves one Kinect joint only, so SpineMid takes "spine" before SpineShoulder
    # looks at "spine1" (CMU: Spine, Spine1; Mixamo: Spine, Spine1, Spine2).
    per_side = {
        "Shoulder": ("{s}arm", "{s}uparm", "{s}upperarm", "{c}shldr", "{s}shoulder"),
        "Elbow": ("{s}forearm", "{s}lowarm", "{s}lowerarm", "{s}elbow", "{c}forearm"),
        "Wrist": ("{s}hand", "{s}wrist", "{c}hand"),
        "Hand": ("{s}handmiddle1", "{s}handindex1", "{s}fingerbase", "{s}handcenter"),
        "HandTip": (
            "{s}handmiddle4", "{s}handend", "{s}handtip", "{s}handmiddle3/end",
            "{s}handindex3/end", "{s}hand/end", "{c}hand/end",
        ),
        "Thumb": (
            "{s}handthumb4", "{s}handthumb3/end", "{s}handthumb2/end", "{s}handthumb1/end",
            "{s}thumb/end", "{s}handthumb/end", "{s}handthumb3", "{s}handthumb1", "{c}thumb",
        ),
        "Hip": ("{s}upleg", "{s}hip", "{s}thigh", "{c}thigh", "{s}upperleg"),
        "Knee": ("{s}leg", "{s}knee", "{s}lowleg", "{s}shin", "{c}shin", "{s}lowerleg"),
        "Ankle": ("{s}foot", "{s}ankle", "{c}foot"),
        "Foot": ("{s}toebase", "{s}toe", "{s}toes", "{s}forefoot", "{s}foot/end"),
    }  # fmt: skip
    aliases: dict[str, tuple[str, ...]] = {
        "SpineBase": ("hips", "pelvis", "hip", "root"),
        "SpineMid": ("spine", "lowerback", "spine1", "abdomen", "torso"),
        "Neck": ("neck", "neck1", "lowerneck"),
        "Head": ("head",),
        "SpineShoulder": ("spine2", "spine3", "chest2", "upperchest", "chest", "spine1", "thorax"),
    }
    for part, templates in per_side.items():
        for side, names in _side(templates).items():
            aliases[f"{part}{side}"] = names
    assert set(aliases) == set(JOINT_NAMES)
    return aliases


#: Kinect v2 joint -> normalised BVH joint names tried in order.
BVH_ALIASES: dict[str, tuple[str, ...]] = _build_aliases()
#: Clavicle joints whose origins' midpoint stands in for SpineShoulder when no alias matches.
_CLAVICLES = (
    ("leftshoulder", "rightshoulder"),
    ("leftcollar", "rightcollar"),
    ("lcollar", "rcollar"),
)


@dataclass
class _Joint:
    name: str
    parent: int
    line: int
    offset: np.ndarray = field(default_factory=lambda: np.zeros(3))
    channels: list[str] = field(default_factory=list)
    first_channel: int = 0
    end_site: bool = False


def _norm(name: str) -> str:
    return re.sub(r"[^0-9a-z/]", "", name.rsplit(":", 1)[-1].lower())


def read_bvh(
    data: bytes,
    path: str,
    *,
    unit: str = "auto",
    joint_map: Mapping[str, str | None] | None = None,
) -> Recording:
    """Parse a BVH file and map it onto the 25-joint body model.

    Parameters
    ----------
    data
        The file's content (already decompressed).
    path
        Name used in error messages and in the source.
    unit
        The file's length unit: ``"m"``, ``"cm"``, ``"mm"``, ``"inch"``, or ``"auto"`` to pick
        it from the rest-pose figure size ``h`` (largest extent of the joints with all rotations
        zero) by :data:`AUTO_BANDS`.
    joint_map
        Overrides of the name mapping: Kinect v2 joint name -> BVH joint name as in the file
        (an End Site is ``"<parent> End Site"``), or ``None`` to leave that joint MISSING.

    Returns
    -------
    Recording
        ``times`` = ``arange(N) * dt`` s; one body ``"0"``; positions ``(N, 25, 3)`` metres in
        the BVH world frame; mapped joints TRACKED, SpineShoulder from the clavicles INFERRED,
        unmapped joints MISSING (NaN).

    Raises
    ------
    RecordingFormatError
        With line (and channel) for any deviation from the grammar, unknown channel names,
        duplicate joint names, a frame line with the wrong number of values, a non-numeric or
        non-finite value, ``Frames`` not matching the lines, a ``Frame Time`` below 1 ms or
        above 10 s, more than 24 h of frames, or joints further than 100 m from the origin.
    ConfigError
        For an unknown ``unit`` or a ``joint_map`` key that is no Kinect v2 joint.
    """
    if unit != "auto" and unit not in BVH_UNITS:
        raise ConfigError(f"unknown BVH unit {unit!r}; expected one of {[*BVH_UNITS, 'auto']}")
    text = decode_text(data, path)
    lines = text.split("\n")
    motion = next((i for i, line in enumerate(lines) if line.split()[:1] == ["MOTION"]), None)
    if motion is None:
        raise RecordingFormatError(path, "no MOTION section (truncated file?)", line=len(lines))
    joints = _parse_hierarchy(lines[:motion], path)
    n_channels = sum(len(j.channels) for j in joints)
    if n_channels == 0:
        raise RecordingFormatError(path, "the hierarchy declares no channels", line=motion)
    n_frames, dt, first_data = _parse_motion_header(lines, motion, path)
    values = _parse_frames(lines, first_data, n_frames, joints, n_channels, path)

    scale, unit_note = _unit_scale(joints, unit, path)
    world = _forward_kinematics(joints, values) * scale  # (N, J, 3) metres
    bad = np.flatnonzero(~(np.abs(world) <= MAX_ABS_COORD_M).all(axis=2).all(axis=1))
    if bad.size:
        f = int(bad[0])
        j = int(np.argmax(~(np.abs(world[f]) <= MAX_ABS_COORD_M).all(axis=1)))
        raise RecordingFormatError(
            path,
            f"joint {joints[j].name} is at {np.round(world[f, j], 1).tolist()} m in frame "
            f"{f + 1}; expected within ±{MAX_ABS_COORD_M:g} m (wrong unit or corrupt values?)",
            line=first_data + f + 1,
        )

    chosen = _map_joints(joints, joint_map, path)
    positions = np.full((n_frames, N_JOINTS, 3), np.nan)
    confidence = np.zeros((n_frames, N_JOINTS), dtype=np.uint8)
    for k, source in chosen.items():
        if isinstance(source, int):
            positions[:, k] = world[:, source]
            confidence[:, k] = Confidence.TRACKED
        else:  # a pair of clavicles
            positions[:, k] = 0.5 * (world[:, source[0]] + world[:, source[1]])
            confidence[:, k] = Confidence.INFERRED
    mapping = ";".join(
        f"{JOINT_NAMES[k]}="
        + (
            joints[s].name
            if isinstance(s, int)
            else f"mid({joints[s[0]].name},{joints[s[1]].name})"
        )
        for k, s in sorted(chosen.items())
    )
    missing = [JOINT_NAMES[k] for k in range(N_JOINTS) if k not in chosen]
    notes = [
        unit_note,
        "BVH world frame kept (y up by convention), not a Kinect camera frame",
        f"joints mapped: {mapping}",
    ]
    if missing:
        notes.append(f"no BVH joint for {', '.join(missing)}: MISSING")
    times = np.arange(n_frames, dtype=np.float64) * dt
    return Recording(
        times=times,
        bodies=(BodyTrack(body_id="0", positions=positions, confidence=confidence),),
        source=Source(path=str(path), format="bvh", notes=tuple(notes)),
        metadata={
            "frame_time_s": repr(dt),
            "bvh_unit": unit_note.split()[1],
            "bvh_joints": str(sum(1 for j in joints if not j.end_site)),
            "joint_map": mapping,
        },
    )


def _parse_hierarchy(lines: list[str], path: str) -> list[_Joint]:
    """Joints (End Sites included) in file order, parents before children."""
    tokens = [(tok, i + 1) for i, line in enumerate(lines) for tok in line.split()]
    pos = 0
    last_line = max(len(lines), 1)

    def take(what: str) -> tuple[str, int]:
        nonlocal pos
        if pos >= len(tokens):
            raise RecordingFormatError(
                path, f"hierarchy ends early; expected {what}", line=last_line
            )
        pos += 1
        return tokens[pos - 1]

    def expect(word: str) -> int:
        tok, line = take(repr(word))
        if tok != word:
            raise RecordingFormatError(path, f"expected {word!r}, got {tok[:40]!r}", line=line)
        return line

    def number(what: str) -> float:
        tok, line = take(what)
        if not is_number_token(tok):
            raise RecordingFormatError(
                path, f"expected {what} (a number), got {tok[:40]!r}", line=line
            )
        value = float(tok)
        if not abs(value) < 1e9:
            raise RecordingFormatError(path, f"{what} {tok!r} is not a sane number", line=line)
        return value

    if not tokens:
        raise RecordingFormatError(path, "expected HIERARCHY", line=1)
    expect("HIERARCHY")
    line = expect("ROOT")
    name, _ = take("the root's name")
    joints = [_Joint(name=name, parent=-1, line=line)]
    names = {name}
    expect("{")
    stack = [0]
    n_channels = 0
    while stack:
        tok, line = take("OFFSET, CHANNELS, JOINT, End Site or '}'")
        here = joints[stack[-1]]
        if tok == "OFFSET":
            here.offset = np.array([number("an OFFSET value") for _ in range(3)])
        elif tok == "CHANNELS":
            if here.end_site:
                raise RecordingFormatError(path, "an End Site has no CHANNELS", line=line)
            count_tok, cline = take("the channel count")
            if not count_tok.isdigit() or not 0 <= int(count_tok) <= 6:
                raise RecordingFormatError(
                    path, f"expected a channel count 0..6, got {count_tok[:40]!r}", line=cline
                )
            chans = []
            for _ in range(int(count_tok)):
                ch, chline = take("a channel name")
                key = ch.lower()
                if key not in _CHANNEL_KINDS:
                    raise RecordingFormatError(
                        path,
                        f"unknown channel {ch[:40]!r}; expected X/Y/Z position or rotation",
                        line=chline,
                    )
                if key in chans:
                    raise RecordingFormatError(path, f"channel {ch} given twice", line=chline)
                chans.append(key)
            here.channels = chans
            here.first_channel = n_channels
            n_channels += len(chans)
        elif tok == "JOINT":
            if here.end_site:
                raise RecordingFormatError(path, "an End Site has no child joints", line=line)
            name, nline = take("a joint name")
            if name in names:
                raise RecordingFormatError(path, f"joint name {name!r} used twice", line=nline)
            names.add(name)
            expect("{")
            joints.append(_Joint(name=name, parent=stack[-1], line=line))
            stack.append(len(joints) - 1)
        elif tok == "End":
            expect("Site")
            if here.end_site:
                raise RecordingFormatError(path, "an End Site inside an End Site", line=line)
            expect("{")
            joints.append(
                _Joint(name=f"{here.name} End Site", parent=stack[-1], line=line, end_site=True)
            )
            stack.append(len(joints) - 1)
        elif tok == "}":
            stack.pop()
        else:
            raise RecordingFormatError(
                path,
                f"expected OFFSET, CHANNELS, JOINT, End Site or '}}', got {tok[:40]!r}",
                line=line,
            )
    if pos < len(tokens):
        tok, line = tokens[pos]
        raise RecordingFormatError(
            path, f"expected MOTION after the root's closing brace, got {tok[:40]!r}", line=line
        )
    return joints


def _parse_motion_header(lines: list[str], motion: int, path: str) -> tuple[int, float, int]:
    """``(frame count, frame time s, index of the first frame line)``."""
    i = motion + 1
    header: list[tuple[int, str]] = []
    while i < len(lines) and len(header) < 2:
        if lines[i].strip():
            header.append((i, lines[i]))
        i += 1
    if len(header) < 2:
        raise RecordingFormatError(
            path, "expected 'Frames: N' and 'Frame Time: dt' after MOTION", line=motion + 1
        )
    (fi, fline), (ti, tline) = header
    m = re.fullmatch(r"\s*Frames\s*:\s*(\S+)\s*", fline)
    if not m or not m.group(1).isdigit():
        raise RecordingFormatError(
            path, f"expected 'Frames: N' (a whole number), got {fline.strip()[:40]!r}", line=fi + 1
        )
    n_frames = int(m.group(1))
    if n_frames < 1:
        raise RecordingFormatError(path, "Frames: 0; the file holds no frames", line=fi + 1)
    m = re.fullmatch(r"\s*Frame\s+Time\s*:\s*(\S+)\s*", tline)
    dt = float(m.group(1)) if m and is_number_token(m.group(1)) else float("nan")
    if not MIN_STEP_S - 1e-12 <= dt <= 10.0:
        raise RecordingFormatError(
            path,
            f"expected 'Frame Time: dt' with {num(MIN_STEP_S)} ≤ dt ≤ 10 s, got "
            f"{tline.strip()[:40]!r}",
            line=ti + 1,
        )
    if (n_frames - 1) * dt > MAX_SPAN_S or n_frames > MAX_BODY_FRAMES:
        raise RecordingFormatError(
            path,
            f"Frames: {n_frames} at {num(dt)} s is {num((n_frames - 1) * dt / 3600, 4)} h; "
            f"expected at most {num(MAX_SPAN_S / 3600)} h and {MAX_BODY_FRAMES} frames",
            line=fi + 1,
        )
    return n_frames, dt, ti + 1


def _parse_frames(
    lines: list[str],
    first: int,
    n_frames: int,
    joints: list[_Joint],
    n_channels: int,
    path: str,
) -> np.ndarray:
    """``(N, C)`` float64 channel values (degrees for rotations, file units for positions)."""
    end = len(lines)
    while end > first and not lines[end - 1].strip():
        end -= 1
    got = end - first
    if got < n_frames:
        raise RecordingFormatError(
            path,
            f"Frames says {n_frames} but only {got} frame lines follow (truncated file?)",
            line=max(end, 1),
        )
    if got > n_frames:
        raise RecordingFormatError(
            path,
            f"{got} frame lines but Frames says {n_frames}",
            line=first + n_frames + 1,
        )
    rows = [line.split() for line in lines[first:end]]
    for r, row in enumerate(rows):
        if len(row) != n_channels:
            raise RecordingFormatError(
                path,
                f"expected {n_channels} channel values (as the hierarchy declares), got {len(row)}",
                line=first + r + 1,
            )
    flat = [tok for row in rows for tok in row]
    try:
        values = np.array(flat, dtype=np.float64).reshape(n_frames, n_channels)
    except (ValueError, OverflowError):
        values = None
    labels = [f"{j.name} {c[0].upper()}{c[1:]}" for j in joints for c in j.channels]
    if values is None or not all(strict_ascii(line) for line in lines[first:end]):
        for r, row in enumerate(rows):
            for c, tok in enumerate(row):
                if not is_number_token(tok):
                    raise RecordingFormatError(
                        path,
                        f"expected a number, got {tok[:40]!r}",
                        line=first + r + 1,
                        field=labels[c],
                    )
            if not strict_ascii(lines[first + r]):
                raise RecordingFormatError(
                    path,
                    "a character other than ASCII digits, signs, '.', 'e' and white space in "
                    "a frame line",
                    line=first + r + 1,
                )
        raise RecordingFormatError(path, "channel values could not be converted to numbers")
    bad = ~(np.abs(values) <= _MAX_ABS_ANGLE_DEG)
    if bad.any():
        r, c = np.unravel_index(int(np.argmax(bad)), bad.shape)
        raise RecordingFormatError(
            path,
            f"value {num(values[r, c])} is not finite or absurd (beyond ±{_MAX_ABS_ANGLE_DEG:g})",
            line=first + int(r) + 1,
            field=labels[c],
        )
    return values


def _unit_scale(joints: list[_Joint], unit: str, path: str) -> tuple[float, str]:
    """Metres per file unit and a note saying how it was chosen."""
    if unit != "auto":
        return BVH_UNITS[unit], f"unit {unit} (given)"
    rest = np.zeros((len(joints), 3))
    for k, joint in enumerate(joints):
        rest[k] = joint.offset + (rest[joint.parent] if joint.parent >= 0 else 0.0)
    size = float((rest.max(axis=0) - rest.min(axis=0)).max())
    for lo, hi, name in AUTO_BANDS:
        if lo <= size < hi:
            return BVH_UNITS[name], f"unit {name} (auto: rest-pose figure {size:.4g} units tall)"
    raise RecordingFormatError(
        path,
        f"cannot guess the length unit from a rest-pose figure {size:.4g} units tall; "
        "give the unit (m, cm, mm or inch)",
    )


def _elementary(axis: int, angle: np.ndarray) -> np.ndarray:
    """``(N, 3, 3)`` right-handed rotations by ``angle`` ``(N,)`` radians about x, y or z."""
    c, s = np.cos(angle), np.sin(angle)
    out = np.zeros((angle.shape[0], 3, 3))
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    out[:, axis, axis] = 1.0
    out[:, i, i] = c
    out[:, j, j] = c
    out[:, i, j] = -s
    out[:, j, i] = s
    return out


def _forward_kinematics(joints: list[_Joint], values: np.ndarray) -> np.ndarray:
    """``(N, J, 3)`` world positions (file units) of every joint, End Sites included."""
    n = values.shape[0]
    world = np.empty((n, len(joints), 3))
    rot: dict[int, np.ndarray] = {}
    has_children = {j.parent for j in joints}
    rad = np.deg2rad(values)
    for k, joint in enumerate(joints):
        local_t = np.broadcast_to(joint.offset, (n, 3)).copy()
        local_r: np.ndarray | None = None
        for c, name in enumerate(joint.channels):
            kind, axis = _CHANNEL_KINDS[name]
            column = joint.first_channel + c
            if kind == "pos":
                local_t[:, axis] = values[:, column]
            else:
                step = _elementary(axis, rad[:, column])
                local_r = step if local_r is None else local_r @ step
        if joint.parent < 0:
            world[:, k] = local_t
            parent_r = None
        else:
            parent_r = rot.get(joint.parent)
            moved = local_t if parent_r is None else np.einsum("nij,nj->ni", parent_r, local_t)
            world[:, k] = world[:, joint.parent] + moved
        if k in has_children:
            if parent_r is None:
                rot[k] = local_r if local_r is not None else np.broadcast_to(np.eye(3), (n, 3, 3))
            else:
                rot[k] = parent_r if local_r is None else parent_r @ local_r
    return world


def _map_joints(
    joints: list[_Joint], joint_map: Mapping[str, str | None] | None, path: str
) -> dict[int, int | tuple[int, int]]:
    """Kinect v2 joint index -> BVH joint index (or a pair of clavicles for SpineShoulder)."""
    by_norm: dict[str, int] = {}
    by_name: dict[str, int] = {}
    for k, joint in enumerate(joints):
        by_name[joint.name] = k
        key = _norm(joints[joint.parent].name) + "/end" if joint.end_site else _norm(joint.name)
        by_norm.setdefault(key, k)
    overrides = dict(joint_map or {})
    for key in overrides:
        if key not in JOINT_INDEX:
            raise ConfigError(
                f"joint_map: {key!r} is not a Kinect v2 joint; expected {JOINT_NAMES}"
            )
    chosen: dict[int, int | tuple[int, int]] = {}
    used: set[int] = set()
    for kname in JOINT_NAMES:
        k = JOINT_INDEX[kname]
        if kname in overrides:
            target = overrides[kname]
            if target is None:
                continue
            if target not in by_name:
                raise RecordingFormatError(
                    path, f"joint_map: no joint {target!r} in the hierarchy (for {kname})"
                )
            chosen[k] = by_name[target]
            used.add(by_name[target])
            continue
        for alias in BVH_ALIASES[kname]:
            idx = by_norm.get(alias)
            if idx is not None and idx not in used:
                chosen[k] = idx
                used.add(idx)
                break
    k = JOINT_INDEX["SpineShoulder"]
    if k not in chosen and "SpineShoulder" not in overrides:
        for left, right in _CLAVICLES:
            if left in by_norm and right in by_norm:
                chosen[k] = (by_norm[left], by_norm[right])
                break
    return chosen
