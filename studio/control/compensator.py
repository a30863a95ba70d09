"""One interface for the disturbance compensators, and the trivial one.

A compensator sees, every step, what the controller knows (:class:`CompObs`) and returns its
estimate of the heading-rate disturbance ``d̂`` [rad/s] and its rate ``d̂'`` [rad/s²]. The MPC
puts ``d̂ + d̂' t`` into its prediction (the ``w₂`` term), so a compensator corrects the plan,
not the command after the fact: the input limits still hold. Each compensator lives in its own
module (``none`` here, ``dob``, ``rbf``, ``gru``); :func:`make_compensator` picks one by name.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol


@dataclass
class CompObs:
    """What a compensator may use at step k.

    Attributes
    ----------
    k, t
        Step index and time [s].
    dt
        Period T [s].
    residual
        Heading-rate residual [rad/s]: the filtered heading's change over the last step divided
        by T, minus the yaw rate the model expects from the actuator states (ĝ v_a κ_a).
    d_filter, dd_filter
        The state estimator's own disturbance states d [rad/s] and d' [rad/s²].
    e_s, e_y, e_psi
        Tracking errors of the estimated pose in the reference frame [m, m, rad].
    v_ref
        Reference speed [m/s].
    """

    k: int
    t: float
    dt: float
    residual: float
    d_filter: float
    dd_filter: float
    e_s: float
    e_y: float
    e_psi: float
    v_ref: float


class Compensator(Protocol):
    """The compensator interface."""

    name: str

    def reset(self) -> None:
        """Forget everything learned in the run (not what was trained before it)."""

    def update(self, obs: CompObs) -> tuple[float, float]:
        """Return ``(d̂ [rad/s], d̂' [rad/s²])`` for this step."""


class NoCompensator:
    """``none``: d̂ = 0. The estimator still models d (so its pose does not lag), unused here."""

    name = "none"

    def reset(self) -> None:
        """Nothing to forget."""

    def update(self, obs: CompObs) -> tuple[float, float]:
        """Always (0, 0)."""
        return 0.0, 0.0


COMPENSATORS = ("none", "dob", "rbf", "gru")


def make_compensator(name: str, **kwargs: object) -> Compensator:
    """A compensator by name (``none``, ``dob``, ``rbf``, ``gru``) with its keyword options."""
    from studio.errors import ConfigError

    if name == "none":
        return NoCompensator()
    if name == "dob":
        from studio.control.dob import DisturbanceObserver

        return DisturbanceObserver(**kwargs)  # type: ignore[arg-type]
    if name == "rbf":
        from studio.control.rbf import RBFCompensator

        return RBFCompensator(**kwargs)  # type: ignore[arg-type]
    if name == "gru":
        from studio.control.gru import GRUCompensator

        return GRUCompensator(**kwargs)  # type: ignore[arg-type]
    raise ConfigError(f"unknown compensator {name!r}; choose one of {', '.join(COMPENSATORS)}")
