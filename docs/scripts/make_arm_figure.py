"""docs/img/arm_mapping.png and docs/img/arm_validity.png: the human arm and the Sawyer it drives.

``python docs/scripts/make_arm_figure.py`` (a few seconds). For each of the arm paper's three
gestures (synthetic takes, :mod:`studio.skeleton.synth_arm`) at the top of the reach: the
demonstrator's right arm in the trunk frame, and Sawyer posed by the ``direct`` mapping and by the
``ik`` mapping (:mod:`studio.pipeline.arm`). Then, over nine takes, the fraction of frames each
mapping keeps and why the others are dropped.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from studio.pipeline.arm import REASONS, arm_demonstration, sawyer_by_ik, sawyer_from_angles
from studio.robot.sawyer import load_sawyer
from studio.skeleton import BodyTrack, clean_recording
from studio.skeleton.arm import arm_angles, pose_arm
from studio.skeleton.synth_arm import GESTURES, synthesize_gesture

OUT = Path(__file__).resolve().parents[1] / "img"


def _cleaned(rec):  # type: ignore[no-untyped-def]
    sk, _ = clean_recording(rec)
    return BodyTrack("c", sk.positions, sk.confidence), sk.times


def mapping_figure() -> Path:
    model = load_sawyer()
    shoulder = model.forward(np.zeros(7))[1, :3, 3]
    fig = plt.figure(figsize=(12, 4.6))
    for i, gesture in enumerate(GESTURES):
        rec, truth = synthesize_gesture(gesture, seed=1, artefacts=False)
        k = int(np.argmax(np.abs(truth.angles - truth.angles[0]).sum(axis=1)))  # top of the reach
        angles = arm_angles(rec.bodies[0], rec.times)
        human = pose_arm(angles.angles[k], lengths=(0.40, 0.40, 0.1345, 0.04))  # Sawyer's lengths
        q_direct = sawyer_from_angles(angles.angles[k])
        q_ik, _ = sawyer_by_ik(angles, model, frames=[k])
        ax = fig.add_subplot(1, 3, i + 1, projection="3d")
        h = human[[0, 1, 2, 4]] + shoulder
        ax.plot(*h.T, "-o", color="#444", lw=3, label="demonstrator (scaled)")
        for q, colour, label in (
            (q_direct, "#1f77b4", "Sawyer, direct"),
            (q_ik[k], "#d62728", "Sawyer, ik"),
        ):
            if not np.all(np.isfinite(q)):
                continue
            p = model.forward(q)[:, :3, 3]
            ax.plot(*p.T, "-o", color=colour, lw=2, ms=3, label=label)
        ax.scatter(*shoulder, color="k", s=20)
        ax.set_title(
            f"{gesture}: q = " + ", ".join(f"{np.degrees(x):.0f}" for x in q_direct) + "°",
            fontsize=8,
        )
        ax.set_xlim(-0.3, 1.1)
        ax.set_ylim(-0.8, 0.6)
        ax.set_zlim(-0.4, 1.3)
        ax.set_box_aspect((1.4, 1.4, 1.7))
        ax.set_xlabel("x forward (m)", fontsize=7)
        ax.set_ylabel("y left (m)", fontsize=7)
        ax.set_zlabel("z up (m)", fontsize=7)
        ax.tick_params(labelsize=6)
        ax.view_init(elev=18, azim=-60)
        if i == 0:
            ax.legend(fontsize=7, loc="upper left")
    fig.suptitle(
        "The right arm at the top of each gesture, and Sawyer driven by it (base frame; the human "
        "arm scaled to Sawyer's 0.40/0.40/0.13 m)",
        fontsize=9,
    )
    fig.tight_layout()
    path = OUT / "arm_mapping.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def validity_figure() -> Path:
    rows = []
    for gesture in GESTURES:
        for take in range(3):
            rec, _ = synthesize_gesture(gesture, seed=10 * take + 1)
            body, t = _cleaned(rec)
            for mapping in ("direct", "ik"):
                d = arm_demonstration(body, t, mapping=mapping)
                rows.append((f"{gesture} {take + 1}", mapping, d.frames, d.dropped))
    fig, axes = plt.subplots(1, 2, figsize=(11, 3.6), sharey=True)
    colours = dict(zip(REASONS, plt.cm.tab10.colors, strict=False))
    for ax, mapping in zip(axes, ("direct", "ik"), strict=True):
        sel = [r for r in rows if r[1] == mapping]
        names = [r[0] for r in sel]
        bottom = np.array([1.0 - sum(r[3].values()) / r[2] for r in sel])
        ax.bar(names, bottom, color="#8fbf8f", label="kept")
        for reason in REASONS:
            frac = np.array([r[3].get(reason, 0) / r[2] for r in sel])
            if frac.any():
                ax.bar(names, frac, bottom=bottom, color=colours[reason], label=reason)
                bottom = bottom + frac
        kept = np.mean([1.0 - sum(r[3].values()) / r[2] for r in sel])
        ax.set_title(f"{mapping}: {100 * kept:.0f} % of the frames kept", fontsize=9)
        ax.tick_params(axis="x", rotation=60, labelsize=7)
        ax.set_ylim(0, 1)
    axes[0].set_ylabel("fraction of frames")
    axes[1].legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    path = OUT / "arm_validity.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


if __name__ == "__main__":
    OUT.mkdir(parents=True, exist_ok=True)
    print(mapping_figure())
    print(validity_figure())
