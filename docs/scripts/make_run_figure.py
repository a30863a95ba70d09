"""Make docs/img/studio_run.png: the whole chain on the default session, as ``studio run`` runs it.

For each take: the demonstrations found in the recording (grey), the learned DMP+GMR path with its
GMR band (blue), and the robot's true path in the tracked run (red); below, the lateral error of
the run over time. Needs matplotlib (``pip install -e ".[docs]"``)::

    python docs/scripts/make_run_figure.py
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from studio.pipeline import DEFAULT_SESSION, Pipeline, session_recordings

OUT = Path(__file__).resolve().parents[1] / "img" / "studio_run.png"


def main() -> None:
    takes = session_recordings(DEFAULT_SESSION)
    fig, axes = plt.subplots(
        2, len(takes), figsize=(6 * len(takes), 8), gridspec_kw={"height_ratios": [3, 1]}
    )
    for col, path in enumerate(takes):
        pipe = Pipeline.for_file(path, scenario="field", compensator="dob")
        demos, plan, run = pipe.demonstrations(), pipe.plan(), pipe.run()
        ax = axes[0, col]
        for i, (_, xy) in enumerate(demos.tracks):
            label = "demonstrations" if i == 0 else None
            ax.plot(xy[:, 0], xy[:, 1], color="0.6", lw=1, label=label)
        # 2-sigma band: the major axis of each GMR covariance, drawn across the path.
        tangent = np.gradient(plan.path, axis=0)
        normal = np.c_[-tangent[:, 1], tangent[:, 0]]
        normal /= np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), 1e-12)
        sd = np.sqrt(np.einsum("ni,nij,nj->n", normal, plan.covariance, normal))
        lo, hi = plan.path - 2 * sd[:, None] * normal, plan.path + 2 * sd[:, None] * normal
        ax.fill(
            np.r_[lo[:, 0], hi[::-1, 0]], np.r_[lo[:, 1], hi[::-1, 1]],
            color="tab:blue", alpha=0.15, lw=0, label="GMR band (2 σ)",
        )  # fmt: skip
        ax.plot(plan.path[:, 0], plan.path[:, 1], color="tab:blue", lw=2, label="learned path")
        ax.plot(run.pose[:, 0], run.pose[:, 1], "--", color="tab:red", lw=1.5, label="robot")
        ax.plot(*plan.goal, "k*", ms=12, label="goal")
        ax.set_aspect("equal")
        ax.set_title(f"{path.name}: {len(demos.tracks)} demonstrations → DMP+GMR → MPC")
        ax.set_xlabel("x [m] (workspace)")
        ax.set_ylabel("y [m]")
        ax.grid(alpha=0.3)
        ax.legend(loc="best", fontsize=8)
        ax = axes[1, col]
        ax.plot(run.t, run.lateral * 100, color="tab:red", lw=1)
        ax.set_xlabel("t [s]")
        ax.set_ylabel("lateral error to the\nreference [cm]")
        s = run.summary()
        ax.set_title(
            f"field scenario: max {s['max_lateral_m'] * 100:.2f} cm, "
            f"heading max {s['max_heading_deg']:.2f}° after 2 s; robot within "
            f"{s['max_from_path_m'] * 100:.2f} cm of the learned path",
            fontsize=9,
        )
        ax.grid(alpha=0.3)
    fig.tight_layout()
    OUT.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(OUT, dpi=110)
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
