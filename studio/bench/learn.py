"""Benchmark of the learning core against scikit-learn, gmr and movement_primitives.

All rows run in one process on the same data: five noisy C-shaped floor demonstrations × 200
samples (dt = 0.01 s) whose start and end share an x, as [t, x, y] rows for EM and GMR (K = 6).
Peers that fail to import are reported as such. Run::

    python -c "from studio.bench import learn, format_table; print(format_table(learn.run()))"
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from studio.bench.table import BenchRow, time_call
from studio.learn import fit_dmp, fit_dmp_gmr, fit_gmm, gmr

DT = 0.01
K = 6


def c_shape_demos(
    n_demos: int = 5,
    n_samples: int = 200,
    *,
    noise: float = 0.005,
    seed: int = 0,
) -> list[np.ndarray]:
    """Noisy C-shaped floor paths (metres), each (n_samples, 2), starting and ending at rest.

    Start (0, 0), goal (0, 2): x = A sin(π σ), y = 2σ with σ a minimum-jerk time profile,
    A ≈ 1 m (±5 % per demo), a mild per-demo time warp and white noise of ``noise`` metres.
    Meant for a clock of ``DT`` = 0.01 s (2 s per demo at 200 samples).
    """
    rng = np.random.default_rng(seed)
    s = np.linspace(0.0, 1.0, n_samples)
    out = []
    for _ in range(n_demos):
        warp = s + 0.05 * rng.standard_normal() * s * (1.0 - s)
        sig = 10 * warp**3 - 15 * warp**4 + 6 * warp**5
        amp = 1.0 + 0.05 * rng.standard_normal()
        xy = np.column_stack([amp * np.sin(np.pi * sig), 2.0 * sig])
        out.append(xy + noise * rng.standard_normal(xy.shape))
    return out


def _demo_rows(
    shape_fn: Callable[[np.ndarray, np.random.Generator], np.ndarray],
    rng: np.random.Generator,
    *,
    n_demos: int = 5,
    n_samples: int = 200,
    noise: float = 0.01,
) -> np.ndarray:
    """[t, y(t)] rows of ``n_demos`` time-warped noisy demonstrations of ``shape_fn``."""
    s = np.linspace(0.0, 1.0, n_samples)
    rows = []
    for _ in range(n_demos):
        warp = s + 0.1 * rng.standard_normal() * s * (1.0 - s)
        y = shape_fn(10 * warp**3 - 15 * warp**4 + 6 * warp**5, rng)
        rows.append(np.column_stack([2.0 * s, y + noise * rng.standard_normal(y.shape)]))
    return np.concatenate(rows)


def _blobs(D: int, rng: np.random.Generator, k_true: int = 6) -> np.ndarray:
    """``k_true`` anisotropic Gaussian clusters of unequal size (60–300 points), overlapping."""
    parts = []
    for _ in range(k_true):
        A = rng.standard_normal((D, D)) * rng.uniform(0.2, 1.0, D)
        n = int(rng.integers(60, 300))
        parts.append(rng.standard_normal((n, D)) @ A.T + 3.0 * rng.standard_normal(D))
    return np.concatenate(parts)


def _arm(n_joints: int) -> Callable[[np.ndarray, np.random.Generator], np.ndarray]:
    """Smooth joint-angle gestures (radians): each joint a sum of two harmonics of the phase."""

    def shape(sig: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        a = 0.6 * rng.standard_normal((2, n_joints)) * (1.0 + 0.05 * rng.standard_normal())
        return np.sin(np.pi * sig)[:, None] * a[0] + np.sin(2 * np.pi * sig)[:, None] * a[1]

    return shape


def em_family(seeds: tuple[int, ...] = (0, 1, 2)) -> list[tuple[str, int, np.ndarray]]:
    """The EM comparison family: ``(name, seed, X)`` for eight shapes × ``seeds``, D from 2 to 8.

    Trajectory data as the skills see it ([t, path] rows of five warped noisy demonstrations,
    1 cm noise): a straight walk [t, x] (D = 2), the C-shape and a figure-eight [t, x, y]
    (D = 3), a 4-joint and a 7-joint arm gesture [t, q] (D = 5, 8); and generic data: six
    anisotropic overlapping Gaussian clusters of unequal size in D = 2, 5, 8.
    """
    straight = lambda sig, rng: (2.0 + 0.1 * rng.standard_normal()) * sig[:, None]  # noqa: E731

    def c_shape(sig: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        amp = 1.0 + 0.05 * rng.standard_normal()
        return np.column_stack([amp * np.sin(np.pi * sig), 2.0 * sig])

    def eight(sig: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        amp = 1.0 + 0.05 * rng.standard_normal()
        th = 2 * np.pi * sig
        return amp * np.column_stack([np.sin(th), np.sin(th) * np.cos(th)])

    out = []
    for seed in seeds:
        rng = np.random.default_rng(1000 + seed)
        out += [
            ("straight [t,x]", seed, _demo_rows(straight, rng)),
            ("C-shape [t,x,y]", seed, _demo_rows(c_shape, rng)),
            ("figure-eight [t,x,y]", seed, _demo_rows(eight, rng)),
            ("arm 4 joints [t,q]", seed, _demo_rows(_arm(4), rng)),
            ("arm 7 joints [t,q]", seed, _demo_rows(_arm(7), rng)),
        ]
        out += [(f"6 clusters D={D}", seed, _blobs(D, rng)) for D in (2, 5, 8)]
    return out


def _txy(demos: list[np.ndarray], dt: float) -> np.ndarray:
    return np.concatenate([np.column_stack([np.arange(d.shape[0]) * dt, d]) for d in demos])


def _missing(
    section: str, what: str, ours: float, peer: str, exc: Exception, target: str
) -> BenchRow:
    return BenchRow(section, what, ours, peer, None, target, f"peer not available: {exc}")


def _bench_em(X: np.ndarray, timer: Callable[..., float]) -> list[BenchRow]:
    rows = []
    model = fit_gmm(X, K, tol=1e-4, reg=1e-6)
    ours = timer(lambda: fit_gmm(X, K, tol=1e-4, reg=1e-6))
    ll = model.log_likelihood(X)
    what = f"EM fit K={K}, {X.shape[0]}x{X.shape[1]} [t,x,y], tol 1e-4, reg 1e-6"
    target = ">= 3x faster, |dLL| <= 1e-4"
    try:
        from sklearn.mixture import GaussianMixture as SkMixture
    except Exception as exc:
        return [_missing("EM", what, ours, "scikit-learn", exc, target)]
    init = fit_gmm(X, K, max_iter=0)

    def sk_same() -> SkMixture:
        return SkMixture(
            K,
            covariance_type="full",
            tol=1e-4,
            reg_covar=1e-6,
            max_iter=200,
            weights_init=init.priors,
            means_init=init.means,
            precisions_init=np.linalg.inv(init.covariances),
        ).fit(X)

    sk = sk_same()
    peer = timer(sk_same)
    rows.append(
        BenchRow(
            "EM",
            what,
            ours,
            "sklearn GaussianMixture, our init given",
            peer,
            target,
            f"LL ours {ll:.6f} / peer {sk.score(X):.6f} (|d| {abs(ll - sk.score(X)):.1e}); "
            f"M-steps ours {model.n_iter} / peer {sk.n_iter_}; ours includes its k-means init",
        )
    )

    def sk_own() -> SkMixture:
        return SkMixture(K, covariance_type="full", tol=1e-4, reg_covar=1e-6, random_state=0).fit(X)

    sk2 = sk_own()
    rows.append(
        BenchRow(
            "EM",
            what,
            ours,
            "sklearn GaussianMixture, own k-means init",
            timer(sk_own),
            "",
            f"peer LL {sk2.score(X):.6f} ({sk2.n_iter_} iter)",
        )
    )
    try:
        from gmr import GMM as GMM_GMR
    except Exception as exc:
        rows.append(_missing("EM", what, ours, "gmr", exc, ""))
        return rows

    def gmr_fit() -> GMM_GMR:
        return GMM_GMR(K, random_state=0).from_samples(X, init_params="kmeans++")

    g = gmr_fit()
    ll_g = float(np.mean(np.log(np.maximum(g.to_probability_density(X), 1e-300))))
    rows.append(
        BenchRow(
            "EM",
            what,
            ours,
            "gmr GMM.from_samples (kmeans++, 100 iter)",
            timer(gmr_fit, repeat=3),
            "",
            f"peer LL {ll_g:.6f}",
        )
    )
    return rows


FAMILY_K: tuple[int, ...] = (3, 6, 10)


def em_family_cases(
    *, seeds: tuple[int, ...] = (0, 1, 2), repeat: int = 3, retime: int = 8, retime_repeat: int = 15
) -> list[dict]:
    """Our EM against scikit-learn's with its own default initialisation, over :func:`em_family`.

    Each case (shape, seed, K in ``FAMILY_K``): both fits with tol 1e-4 on the mean
    log-likelihood, reg 1e-6, max_iter 200 and the same ``seed``; ours with its default
    initialisation (3 k-means++ starts, Lloyd to convergence, lowest inertia), scikit-learn's
    GaussianMixture with its default (one k-means start, ``init_params="kmeans"``). Times are the
    fastest of ``repeat`` calls, the two interleaved, with BLAS and OpenMP held to one thread for
    both (on a shared machine scikit-learn's spinning OpenMP threads otherwise cost it 10–100×,
    which would flatter us); the ``retime`` cases of lowest ratio are then timed again with
    ``retime_repeat`` calls each, so that a worst case is not a burst of load on a shared machine.
    Returns one dict per case: name, seed, K, N, D, ours_s, peer_s, ratio (peer / ours, from the
    fastest calls), ratio_median (from the median calls: noisier under load), retimed (one of the
    ``retime`` cases), dll (our mean log-likelihood per sample
    minus the peer's, nats; negative means the peer found a better optimum), iterations of each
    (M-steps after the initial one; scikit-learn's ``n_iter_`` counts one more M-step for the same
    path, it stops one step later), and the initialisation alone: ``init_s`` ours (k-means++,
    Lloyd, the first M-step and E-step: ``max_iter=0``), ``peer_init_s`` the k-means that
    scikit-learn's GaussianMixture runs (``KMeans(K, n_init=1, random_state=seed)``).
    """
    import time
    import warnings

    from sklearn.cluster import KMeans
    from sklearn.exceptions import ConvergenceWarning
    from sklearn.mixture import GaussianMixture as SkMixture
    from threadpoolctl import threadpool_limits

    def timed(
        ours: Callable[[], object], peer: Callable[[], object], n: int
    ) -> tuple[float, float, float]:
        """Fastest time of each over ``n`` interleaved calls, and the ratio of the medians."""
        t_o, t_p = [], []
        for _ in range(n):
            t0 = time.perf_counter()
            ours()
            t1 = time.perf_counter()
            peer()
            t2 = time.perf_counter()
            t_o.append(t1 - t0)
            t_p.append(t2 - t1)
        return min(t_o), min(t_p), float(np.median(t_p) / np.median(t_o))

    cases, calls = [], []
    with threadpool_limits(1), warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)
        for name, seed, X in em_family(seeds):
            for k in FAMILY_K:

                def ours(X: np.ndarray = X, k: int = k, seed: int = seed) -> object:
                    return fit_gmm(X, k, tol=1e-4, reg=1e-6, max_iter=200, seed=seed)

                def peer(X: np.ndarray = X, k: int = k, seed: int = seed) -> object:
                    return SkMixture(
                        k,
                        covariance_type="full",
                        tol=1e-4,
                        reg_covar=1e-6,
                        max_iter=200,
                        random_state=seed,
                    ).fit(X)

                def ours_init(X: np.ndarray = X, k: int = k, seed: int = seed) -> object:
                    return fit_gmm(X, k, tol=1e-4, reg=1e-6, max_iter=0, seed=seed)

                def peer_init(X: np.ndarray = X, k: int = k, seed: int = seed) -> object:
                    return KMeans(k, n_init=1, random_state=seed).fit(X)

                m, sk = ours(), peer()
                t_o, t_p, r_med = timed(ours, peer, repeat)
                i_o, i_p, _ = timed(ours_init, peer_init, repeat)
                calls.append((ours, peer))
                cases.append(
                    {
                        "name": name,
                        "seed": seed,
                        "K": k,
                        "N": X.shape[0],
                        "D": X.shape[1],
                        "ours_s": t_o,
                        "peer_s": t_p,
                        "ratio": t_p / t_o,
                        "ratio_median": r_med,
                        "retimed": False,
                        "init_s": i_o,
                        "peer_init_s": i_p,
                        "dll": m.log_likelihood(X) - float(sk.score(X)),  # type: ignore[attr-defined]
                        "iter_ours": m.n_iter,  # type: ignore[attr-defined]
                        "iter_peer": int(sk.n_iter_),  # type: ignore[attr-defined]
                    }
                )
        for i in sorted(range(len(cases)), key=lambda i: cases[i]["ratio"])[:retime]:
            t_o, t_p, r_med = timed(*calls[i], retime_repeat)
            cases[i].update(
                ours_s=t_o, peer_s=t_p, ratio=t_p / t_o, ratio_median=r_med, retimed=True
            )
    return cases


def _bench_em_family(quick: bool) -> list[BenchRow]:
    what = "EM family: 8 shapes, K 3/6/10, D 2-8"
    target = ">= 3x faster in the worst case"
    try:
        cases = em_family_cases(seeds=(0,) if quick else (0, 1, 2), repeat=1 if quick else 3)
    except Exception as exc:  # scikit-learn missing
        return [
            BenchRow("EM", what, 0.0, "scikit-learn", None, target, f"peer not available: {exc}")
        ]
    n = len(cases)
    ratios = np.array([c["ratio"] for c in cases])
    dll = np.array([c["dll"] for c in cases])
    worst = cases[int(np.argmin(ratios))]
    worst_ll = cases[int(np.argmin(dll))]
    retimed = [c for c in cases if c["retimed"]] or cases

    def label(c: dict) -> str:
        return f"{c['name']} seed {c['seed']} K={c['K']}"

    peer = "sklearn GaussianMixture, own default init (1 k-means start)"
    return [
        BenchRow(
            "EM",
            f"{what}: worst ratio of {n} ({label(worst)})",
            worst["ours_s"],
            peer,
            worst["peer_s"],
            target,
            f"M-steps ours {worst['iter_ours']} / peer {worst['iter_peer']}, init ours "
            f"{worst['init_s'] * 1e3:.2f} ms / peer k-means {worst['peer_init_s'] * 1e3:.2f} ms; "
            f"median ratio {np.median(ratios):.1f}x, {np.mean(ratios >= 3):.0%} of cases >= 3x; "
            f"of the {len(retimed)} retimed (15 calls each) the worst ratio of "
            f"median times {min(c['ratio_median'] for c in retimed):.1f}x; fastest of interleaved "
            f"calls, one thread each",
        ),
        BenchRow(
            "EM",
            f"{what}: worst dLL of {n} ({label(worst_ll)})",
            worst_ll["ours_s"],
            peer,
            worst_ll["peer_s"],
            "",
            f"LL ours - peer: worst {dll.min():+.3f}, median {np.median(dll):+.1e}, mean "
            f"{dll.mean():+.3f}, best {dll.max():+.3f} nats/sample; ours >= peer - 1e-3 in "
            f"{np.mean(dll >= -1e-3):.0%} of cases (local optima: each finds better ones)",
        ),
    ]


def _bench_gmr(X: np.ndarray, timer: Callable[..., float], quick: bool) -> list[BenchRow]:
    model = fit_gmm(X, K)
    q = np.linspace(X[:, 0].min(), X[:, 0].max(), 1000)[:, None]
    ours = timer(lambda: gmr(model, q, in_dims=[0], out_dims=[1, 2]))
    mean, cov = gmr(model, q, in_dims=[0], out_dims=[1, 2])
    what = "GMR mean+cov, 1000 queries t -> (x, y), K=6"
    target = "< 0.5 ms and >= 100x faster"
    try:
        from gmr import GMM as GMM_GMR
    except Exception as exc:
        return [_missing("GMR", what, ours, "gmr", exc, target)]
    g = GMM_GMR(K, priors=model.priors, means=model.means, covariances=model.covariances)
    n_peer = 100 if quick else 1000

    def peer_cov() -> np.ndarray:
        out = np.empty((n_peer, 2, 2))
        for i in range(n_peer):
            out[i] = g.condition([0], q[i]).to_mvn().covariance
        return out

    err = float(np.max(np.abs(peer_cov() - cov[:n_peer])))
    peer = timer(peer_cov, repeat=3, min_time_s=0.0) * (1000 / n_peer)
    note = f"max |cov ours - gmr| {err:.1e}"
    if quick:
        note += "; peer timed on 100 queries, scaled x10"
    rows = [BenchRow("GMR", what, ours, "gmr condition().to_mvn() per query", peer, target, note)]
    peer_mean = timer(lambda: g.predict([0], q))
    err_m = float(np.max(np.abs(g.predict([0], q) - mean)))
    rows.append(
        BenchRow(
            "GMR",
            "GMR mean (+ our cov), 1000 queries",
            ours,
            "gmr GMM.predict (means only)",
            peer_mean,
            "",
            f"max |mean ours - gmr| {err_m:.1e}",
        )
    )
    return rows


def _bench_dmp(demo: np.ndarray, timer: Callable[..., float]) -> list[BenchRow]:
    t = np.arange(demo.shape[0]) * DT
    dmp = fit_dmp(demo, dt=DT, n_basis=10)
    fit_s = timer(lambda: fit_dmp(demo, dt=DT, n_basis=10))
    roll_s = timer(lambda: dmp.rollout())
    err = float(np.max(np.abs(dmp.rollout().path - demo)))
    what_fit = "DMP fit, one 200x2 demo, 10 basis functions"
    what_roll = "DMP rollout, 200 samples (exact FOH discretisation)"
    try:
        from movement_primitives.dmp import DMP as DMP_MP
    except Exception as exc:
        return [
            _missing("DMP", what_fit, fit_s, "movement_primitives", exc, "faster"),
            _missing("DMP", what_roll, roll_s, "movement_primitives", exc, "faster"),
        ]

    def mp_fit() -> DMP_MP:
        m = DMP_MP(n_dims=2, execution_time=float(t[-1]), dt=DT, n_weights_per_dim=10)
        m.imitate(t, demo)
        return m

    mp = mp_fit()
    mp_err = float(np.max(np.abs(mp.open_loop()[1] - demo)))
    return [
        BenchRow("DMP", what_fit, fit_s, "movement_primitives imitate", timer(mp_fit), "faster"),
        BenchRow(
            "DMP",
            what_roll,
            roll_s,
            "movement_primitives open_loop (RK4, int_dt 1 ms)",
            timer(lambda: mp.open_loop(), repeat=3),
            "faster",
            f"max |path - noisy demo| ours {err * 1e3:.1f} mm / peer {mp_err * 1e3:.1f} mm",
        ),
    ]


def _straightforward_dmp_gmr(demos: list[np.ndarray]) -> np.ndarray:
    """A Calinon-style DMP+GMR from peer parts: sklearn EM, gmr GMR, explicit Euler loop."""
    from gmr import GMM as GMM_GMR
    from sklearn.mixture import GaussianMixture as SkMixture

    kp, kv, alpha = 100.0, 20.0, 2.0
    rows = []
    for d in demos:
        n = d.shape[0]
        s = np.linspace(0.0, 1.0, n)
        v = np.exp(-alpha * s)
        dx = np.gradient(d, s, axis=0)
        ddx = np.gradient(dx, s, axis=0)
        f = (ddx - kp * (d[-1] - d) + kv * dx) / v[:, None]
        rows.append(np.column_stack([s, f]))
    data = np.concatenate(rows)
    sk = SkMixture(K, covariance_type="full", tol=1e-4, random_state=0).fit(data)
    g = GMM_GMR(K, priors=sk.weights_, means=sk.means_, covariances=sk.covariances_)
    n = demos[0].shape[0]
    s = np.linspace(0.0, 1.0, n)
    f = g.predict([0], s[:, None])
    x = demos[0][0].copy()
    xd = np.zeros(2)
    goal = np.mean([d[-1] for d in demos], axis=0)
    h = 1.0 / (n - 1)
    path = np.empty((n, 2))
    for i in range(n):
        path[i] = x
        xdd = kp * (goal - x) - kv * xd + f[i] * math.exp(-alpha * s[i])
        xd = xd + h * xdd
        x = x + h * xd
    return path


def _bench_skill(demos: list[np.ndarray], timer: Callable[..., float]) -> list[BenchRow]:
    start, goal = np.zeros(2), np.array([0.0, 2.0])

    def ours_fn() -> object:
        skill = fit_dmp_gmr(demos, K, dt=DT)
        return skill.rollout(start=start, goal=goal, tau=(demos[0].shape[0] - 1) * DT, dt=DT)

    ours = timer(ours_fn)
    r = ours_fn()
    mean_demo = np.mean(demos, axis=0)
    err = float(np.max(np.abs(r.path - mean_demo)))  # type: ignore[attr-defined]
    band = float(np.max(r.std()))  # type: ignore[attr-defined]
    spread = float(np.max(np.std(demos, axis=0)))
    end = float(np.linalg.norm(r.path[-1] - goal))  # type: ignore[attr-defined]
    what = "DMP+GMR skill: 5 demos, K=6, fit + rollout with band"
    target = "< 10 ms (straightforward: 41 ms)"
    note = (
        f"max |path - mean demo| {err * 1e3:.1f} mm, max band std {band * 1e3:.0f} mm "
        f"(demos' max std {spread * 1e3:.0f} mm), |end - goal| {end:.0e} m"
    )
    try:
        _straightforward_dmp_gmr(demos)
    except Exception as exc:
        return [_missing("DMP+GMR", what, ours, "sklearn+gmr+Euler", exc, target)]
    peer = timer(lambda: _straightforward_dmp_gmr(demos), repeat=3)
    return [
        BenchRow(
            "DMP+GMR",
            what,
            ours,
            "sklearn EM + gmr predict + Euler loop (no band)",
            peer,
            target,
            note,
        )
    ]


def run(*, quick: bool = False) -> list[BenchRow]:
    """Time our learning core against the peers on the same data; see the module docstring.

    ``quick`` uses fewer repeats (and 100 instead of 1,000 queries for gmr's slow path).
    """
    repeat, min_time = (3, 0.01) if quick else (7, 0.05)

    def timer(
        fn: Callable[[], object], *, repeat: int = repeat, min_time_s: float = min_time
    ) -> float:
        return time_call(fn, repeat=repeat, min_time_s=min_time_s)

    demos = c_shape_demos()
    X = _txy(demos, DT)
    rows: list[BenchRow] = []
    rows += _bench_em(X, timer)
    rows += _bench_em_family(quick)
    rows += _bench_gmr(X, timer, quick)
    rows += _bench_dmp(demos[0], timer)
    rows += _bench_skill(demos, timer)
    return rows
