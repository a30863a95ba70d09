"""Tracking control of the BIT-6NAZA: reference, LTV-MPC, estimator, compensators, simulation.

Public surface::

    load_path_csv(path) -> (N, 2) array
    c_shape_path(...) -> (N, 2) array              the benchmark C-shape
    make_reference(path_xy, ...) -> Reference
    track(path_xy, *, scenario, compensator, offset_start, seed, ...) -> TrackResult

See ``docs/control.md`` for the formulation and the measured figures.
"""

from studio.control.compensator import COMPENSATORS, Compensator, CompObs, make_compensator
from studio.control.mpc import LagMPC, MPCConfig, Weights
from studio.control.pathio import load_path_csv
from studio.control.plant import SCENARIOS, Plant, Scenario, get_scenario
from studio.control.reference import Reference, c_shape_path, make_reference
from studio.control.track import TrackResult, track
from studio.control.tracker import MPCTracker, Schedule

__all__ = [
    "COMPENSATORS",
    "SCENARIOS",
    "CompObs",
    "Compensator",
    "LagMPC",
    "MPCConfig",
    "MPCTracker",
    "Plant",
    "Reference",
    "Scenario",
    "Schedule",
    "TrackResult",
    "Weights",
    "c_shape_path",
    "get_scenario",
    "load_path_csv",
    "make_compensator",
    "make_reference",
    "track",
]
