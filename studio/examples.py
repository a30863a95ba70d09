"""The example sessions shipped in ``sessions/``: one session file each, made from recordings.

``c_shape`` and ``straight_line`` are the five synthetic walks of ``sessions/default``;
``real_walk`` is a real motion-capture walk from ``sessions/real`` with its credit and licence
in the session's notes. Each holds its recording (embedded), the parameters and the learned
path (no tracked run, to keep the files small). ``arm_gestures`` is an arm session: the arm
paper's three gestures (toward the right, toward the robot, pointing upward), three synthetic
vision takes each from :mod:`studio.skeleton.synth_arm` (NTU RGB+D text, which keeps the
inferred joints), learned for the first gesture. Rebuild them, byte for byte, with::

    python -m studio.examples --out sessions            # all
    python -m studio.examples --out sessions arm_gestures  # one

Nothing here computes beyond :meth:`Session.learn <studio.session.Session.learn>`; the times
are a constant so the same code gives the same bytes.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from studio.errors import ConfigError
from studio.pipeline import SESSIONS_DIR
from studio.session import Session
from studio.sessionfile import load_session, save_session

#: created/modified of every example (so rebuilding gives the same bytes).
EXAMPLE_TIME = "2026-01-01T00:00:00Z"

REAL = SESSIONS_DIR / "real"


@dataclass(frozen=True)
class _Recipe:
    description: str
    recording: Path | None
    patch: dict[str, Any] = field(default_factory=dict)
    notes: dict[str, str] = field(default_factory=dict)
    licence: Path | None = None
    kind: str = "mobile"
    #: made in code instead of read from ``recording``: ``[(file name, bytes)]``
    sources: Callable[[], list[tuple[str, bytes]]] | None = None


#: The arm example's takes: (gesture, synth_arm seed) as ``synth_arm.write_gestures`` numbers them.
ARM_TAKES: tuple[tuple[str, int], ...] = tuple(
    (g, 100 * gi + k) for gi, g in enumerate(("right", "forward", "up")) for k in range(3)
)


def _arm_takes() -> list[tuple[str, bytes]]:
    """The nine synthetic takes of ``arm_gestures`` as NTU RGB+D text (``right_1.skeleton``...;
    deterministic: the demonstrator is seeded, coordinates rounded to 0.1 mm)."""
    from studio.skeleton.readers.ntu import dumps_ntu
    from studio.skeleton.synth_arm import synthesize_gesture

    out = []
    counts: dict[str, int] = {}
    for gesture, seed in ARM_TAKES:
        counts[gesture] = counts.get(gesture, 0) + 1
        rec, _ = synthesize_gesture(gesture, seed=seed)
        out.append((f"{gesture}_{counts[gesture]}.skeleton", dumps_ntu(rec)))
    return out


_SYNTHETIC = (
    "Synthetic Kinect v2 recording made by studio/skeleton/synth.py (nobody was recorded; no "
    "licence restrictions): see sessions/default/README.md."
)

_RECIPES: dict[str, _Recipe] = {
    "c_shape": _Recipe(
        "C-shape: five synthetic walks of a 3.8 m 'C' (radius 0.9 m, 240°), one Kinectron "
        "JSON recording; K chosen automatically",
        SESSIONS_DIR / "default" / "c_shape.json.gz",
        notes={"source": _SYNTHETIC},
    ),
    "straight_line": _Recipe(
        "Straight line: five synthetic walks of a 2.5 m diagonal line, one NTU RGB+D recording; "
        "K chosen automatically",
        SESSIONS_DIR / "default" / "straight_line.skeleton",
        notes={"source": _SYNTHETIC},
    ),
    "real_walk": _Recipe(
        "Real walk: optical motion capture (BVH, 120 Hz) of a person walking a 15 m loop out "
        "and back, from PyMO (MIT); one demonstration, K chosen automatically",
        REAL / "pymo_AV_8Walk_Meredith_HVHA_Rep1.bvh.gz",
        notes={
            "credit": "BVH walking clip AV_8Walk_Meredith_HVHA_Rep1 from omimo/PyMO "
            "(https://github.com/omimo/PyMO) @ ba24f5f8d8911173f41e2ea1a367fa7955a6da9f, "
            "demos/data/AV_8Walk_Meredith_HVHA_Rep1.bvh (the clip's own origin is not stated "
            "there), byte for byte, gzip -9n; see sessions/real/README.md and SOURCES.md.",
            "demonstrations": "The automatic split finds one demonstration: the whole 8.8 s "
            "walk, 15 m out along an S and back round a loop (the figure is about 63 units "
            "tall, read as inches). With one demonstration, 'auto' takes the smallest K whose "
            "path reproduces it (within 0.1 % of its length).",
        },
        licence=REAL / "licenses" / "LICENSE.PyMO.txt",
    ),
    "arm_gestures": _Recipe(
        "Arm gestures: the arm paper's three gestures (right, forward toward the robot, up), "
        "three synthetic Kinect v2 takes each, onto a simulated Sawyer; GMM/GMR over time after "
        "PCA to 2-D, K chosen automatically (3-5), learned for the first gesture",
        None,
        kind="arm",
        sources=_arm_takes,
        notes={
            "source": "Synthetic: nobody was recorded. Nine takes made by "
            "studio/skeleton/synth_arm.py (seeds 0-2, 100-102 and 200-202 by gesture), with its "
            "artefacts: depth jitter, inferred thumbs, hand tips and elbows, short dropouts; "
            "no licence restrictions. Stored as NTU RGB+D text, which keeps the inferred "
            "joints. The learned result is the first gesture's (right); choose another with "
            "arm.gesture.",
        },
    ),
}

#: name → one-line description of each shipped example.
EXAMPLES: dict[str, str] = {name: r.description for name, r in _RECIPES.items()}


def example_names() -> tuple[str, ...]:
    return tuple(EXAMPLES)


def _recipe(name: str) -> _Recipe:
    if not isinstance(name, str) or name not in _RECIPES:
        raise ConfigError(
            f"unknown example {name!r}; expected one of {', '.join(EXAMPLES)}", field="example"
        )
    return _RECIPES[name]


def example_path(name: str) -> Path:
    """The shipped file of an example (``sessions/<name>.zip``)."""
    _recipe(name)
    return SESSIONS_DIR / f"{name}.zip"


def load_example(name: str) -> Session:
    """The shipped example session ``name`` (:class:`ConfigError` for an unknown name)."""
    return load_session(example_path(name))


def make_example(name: str) -> Session:
    """Build the example ``name`` from its recording (learns the skill; no run)."""
    recipe = _recipe(name)
    s = Session(name=name, created=EXAMPLE_TIME, modified=EXAMPLE_TIME, kind=recipe.kind)
    if recipe.sources is not None:
        for fname, data in recipe.sources():
            s.add_source(fname, data)
    else:
        assert recipe.recording is not None
        s.add_source(recipe.recording.name, recipe.recording.read_bytes())
    if recipe.patch:
        s.update_params(recipe.patch)
    s.notes = {"description": recipe.description, **recipe.notes}
    if recipe.licence is not None:
        s.notes["licence"] = recipe.licence.read_text(encoding="utf-8")
    s.learn()
    s.created = s.modified = EXAMPLE_TIME  # adding and patching touched them
    return s


def build_examples(out_dir: str | Path, names: Sequence[str] | None = None) -> list[Path]:
    """Write the examples (all, or ``names``) as ``<out_dir>/<name>.zip``; returns the paths."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    return [save_session(make_example(n), out / f"{n}.zip") for n in names or EXAMPLES]


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m studio.examples --out sessions``: rebuild the example session files."""
    parser = argparse.ArgumentParser(prog="python -m studio.examples", description=main.__doc__)
    parser.add_argument("--out", default=str(SESSIONS_DIR), help="folder (default: %(default)s)")
    parser.add_argument(
        "names", nargs="*", help=f"examples to build (default: all of {', '.join(EXAMPLES)})"
    )
    args = parser.parse_args(argv)
    for name in args.names:
        try:
            _recipe(name)
        except ConfigError as exc:
            parser.error(str(exc))
    for name in args.names or EXAMPLES:
        t0 = time.perf_counter()
        (path,) = build_examples(args.out, [name])
        print(f"{path}  {path.stat().st_size} bytes  {time.perf_counter() - t0:.2f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
