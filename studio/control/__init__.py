"""Tracking control of a mobile robot: reference, LTV-MPC, estimator, compensators, simulation.

The robot is a :class:`studio.robot.contract.MobileRobot` (``track(..., robot=...)``); the
BIT-6NAZA of the paper below when none is given (``default_robot()``, the one place here that
names it).

The controller follows the mobile-robot paper: J. Li, J. Wang, S. Wang and C. Yang,
"Human–robot skill transmission for mobile robot via learning by demonstration", Neural
Computing and Applications (2021), doi:10.1007/s00521-021-06449-x ("Li et al. 2021"; its
equation numbers are cited in the modules).

Public surface::

    load_path_csv(path) -> (N, 2) array
    c_shape_path(...) -> (N, 2) array              the benchmark C-shape
    make_reference(path_xy, ...) -> Reference      Reference.departures: where and why it
                                                   leaves the path (Departure)
    find_cusps(path_xy) -> [(s, x, y)]             where a path reverses on itself
    track(path_xy, *, scenario, compensator, offset_start, seed, ...) -> TrackResult
    track_steps(path_xy, *, ..., chunk_steps=50, cancel=None) -> Iterator[TrackProgress]
    default_robot() -> MobileRobot                 the robot driven when none is given
    compensator_names(), make_compensator(name, **opts)      the compensators/ registry
    scenario_names(), get_scenario(name)                     the scenario registry

``SCENARIOS`` and ``COMPENSATORS`` are the tuples of names registered at import.
See ``docs/control.md`` for the formulation and the measured figures.
"""

from studio.control.compensators import (
    Compensator,
    CompObs,
    TrainingRun,
    compensator_names,
    make_compensator,
)
from studio.control.mpc import LagMPC, MPCConfig, Weights
from studio.control.pathio import load_path_csv
from studio.control.plant import DEFAULT_ROBOT, Plant, default_robot
from studio.control.reference import (
    Departure,
    Reference,
    c_shape_path,
    curvature_limits,
    find_cusps,
    make_reference,
)
from studio.control.scenarios import Scenario, get_scenario, register_scenario, scenario_names
from studio.control.track import (
    PROGRESS_KEYS,
    TrackProgress,
    TrackResult,
    track,
    track_steps,
    train_compensator,
)
from studio.control.tracker import MPCTracker, Schedule

#: Scenario names, in order (``nominal``, ``drift``, ``field``).
SCENARIOS: tuple[str, ...] = scenario_names()
#: Compensator names, in order (``none``, ``dob``, ``rbf``, ``gru``).
COMPENSATORS: tuple[str, ...] = compensator_names()

__all__ = [
    "COMPENSATORS",
    "DEFAULT_ROBOT",
    "PROGRESS_KEYS",
    "SCENARIOS",
    "CompObs",
    "Compensator",
    "Departure",
    "LagMPC",
    "MPCConfig",
    "MPCTracker",
    "Plant",
    "Reference",
    "Scenario",
    "Schedule",
    "TrackProgress",
    "TrackResult",
    "TrainingRun",
    "Weights",
    "c_shape_path",
    "compensator_names",
    "curvature_limits",
    "default_robot",
    "find_cusps",
    "get_scenario",
    "load_path_csv",
    "make_compensator",
    "make_reference",
    "register_scenario",
    "scenario_names",
    "track",
    "track_steps",
    "train_compensator",
]
