"""The arm's learning side by side (issue 9 §5, docs/arm.md) on the example ``arm_gestures``:
the code as shipped before DTW (normalised time, k-means start, K by held-out likelihood), then
``arm.time_warp`` normalised and dtw, K auto/3/4/5, PCA 2-D and 7-D; a Markdown table.

    OMP_NUM_THREADS=1 PYTHONPATH=. python docs/scripts/arm_learning_table.py
"""

from __future__ import annotations

import time

import numpy as np

from studio import examples, learn
from studio.pipeline.arm import ARM_K_CANDIDATES, arm_demo, arm_metrics, gesture_demos
from studio.robot.sawyer import load_sawyer

deg = np.degrees
HEADER = (
    "| gesture | method | PCA | K asked→used | RMS joint on its alignment, worst / mean ° "
    "| floor: demos' spread there, worst / mean ° | RMS on normalised time, worst / mean ° "
    "(floor) | flange cm (floor) | start / end, worst joint ° | learn s |"
)


def shipped(ds: list, K: object, pca: int | None, m: object) -> tuple:  # type: ignore[type-arg]
    """The code as shipped: normalised time, k-means start, K by held-out log-likelihood."""
    t0 = time.perf_counter()
    fit = learn.fit_trajectory_gmr(
        [d.q for d in ds],
        K,  # type: ignore[arg-type]
        times=[d.t for d in ds],
        pca=pca,
        normalise_time=True,
        candidates=ARM_K_CANDIDATES,
        seed=0,
    )
    t, mean, _ = fit.trajectory(200)
    q = m.limit_trajectory(mean, t)  # type: ignore[attr-defined]
    return t, q, int(fit.gmm.priors.shape[0]), time.perf_counter() - t0


def row(g: str, method: str, pca: int | None, K: object, k_used: int, own: dict, nm: dict,
        el: float) -> str:  # fmt: skip
    r, f = deg(own["rms_joint_error_rad"]), deg(own["rms_joint_spread_rad"])
    rn, fn = deg(nm["rms_joint_error_rad"]), deg(nm["rms_joint_spread_rad"])
    return (
        f"| {g} | {method} | {'7-D' if pca is None else f'{pca}-D'} | {K}→{k_used} | "
        f"{r.max():.1f} / {r.mean():.1f} | {f.max():.1f} / {f.mean():.1f} | "
        f"{rn.max():.1f} / {rn.mean():.1f} ({fn.max():.1f}) | "
        f"{own['ee_error_cm']:.1f} ({own['ee_spread_cm']:.1f}) | "
        f"{deg(own['start_error_rad']).max():.1f} / {deg(own['end_error_rad']).max():.1f} | "
        f"{el:.3f} |"
    )


def main() -> None:
    m = load_sawyer()
    s = examples.load_example("arm_gestures")
    pipe = s.pipeline
    for g in ("right", "forward", "up"):  # read and map the takes once (not part of a re-learn)
        s.update_params({"arm.gesture": g})
        s.learn()
    print(HEADER)
    print("|---" * 10 + "|")
    for g in ("right", "forward", "up"):
        ds = [arm_demo(pipe, r) for r in gesture_demos(pipe, g)]
        dt, dq = [d.t for d in ds], [d.q for d in ds]
        ph = [(t - t[0]) / (t[-1] - t[0]) for t in dt]
        for pca in (2, None):
            for K in ("auto", 3, 4, 5):
                t, q, k_used, el = shipped(ds, K, pca, m)
                nm = arm_metrics(t, q, dt, dq, ph, dq, model=m)
                print(row(g, "shipped", pca, K, k_used, nm, nm, el))
            for warp in ("normalised", "dtw"):
                for K in ("auto", 3, 4, 5):
                    s.update_params(
                        {"arm.gesture": g, "arm.n_components": K, "arm.pca": pca,
                         "arm.time_warp": warp}
                    )  # fmt: skip
                    t0 = time.perf_counter()
                    p = s.learn().plan
                    el = time.perf_counter() - t0
                    own = {
                        "rms_joint_error_rad": p.rms_joint_error_rad,
                        "rms_joint_spread_rad": p.rms_joint_spread_rad,
                        "ee_error_cm": p.ee_error_cm,
                        "ee_spread_cm": p.ee_spread_cm,
                        "start_error_rad": p.start_error_rad,
                        "end_error_rad": p.end_error_rad,
                    }
                    nm = arm_metrics(p.t, p.q, dt, dq, ph, dq, model=m)
                    print(row(g, warp, pca, K, p.n_components, own, nm, el))


if __name__ == "__main__":
    main()
