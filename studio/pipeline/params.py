"""Every parameter of every stage, declared once, namespaced by stage.

These pydantic models are the one source of validation, defaults, ranges, units and documentation
for every face: the command line's ``--set NAME=VALUE`` and ``--help``, the REST API (its OpenAPI
schema is generated from them) and the browser studio (slider ranges are read from them with
:func:`describe`). No range is written anywhere else.

A parameter's full name is ``namespace.field``: ``recording.body``, ``floor.sensor_height_m``,
``demos.boundaries``, ``skill.n_components``, ``skill.seed``, ``plan.goal_xy``, ``run.scenario``,
``run.seed``, ... Two fields of the same name in two namespaces are two parameters.

Changes are applied with :func:`apply_patch`: a partial, nested or dotted, validated as a whole;
a refused patch raises :class:`~studio.errors.ConfigError` naming the field and changes nothing.
"""

from __future__ import annotations

import json
import math
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

from studio import control
from studio.errors import ConfigError

#: The mixture size the skill may be given (the browser's slider spans this too).
N_COMPONENTS_MIN, N_COMPONENTS_MAX = 1, 15

Scenario = Literal[tuple(control.SCENARIOS)]  # type: ignore[valid-type]
CompensatorName = Literal[tuple(control.COMPENSATORS)]  # type: ignore[valid-type]
FiniteFloat = Annotated[float, Field(allow_inf_nan=False)]
Point = tuple[
    Annotated[float, Field(ge=-1000.0, le=1000.0, allow_inf_nan=False)],
    Annotated[float, Field(ge=-1000.0, le=1000.0, allow_inf_nan=False)],
]
Span = tuple[
    Annotated[float, Field(ge=0.0, le=1e6, allow_inf_nan=False)],
    Annotated[float, Field(ge=0.0, le=1e6, allow_inf_nan=False)],
]
Seed = Annotated[int, Field(ge=0, le=2**32 - 1, strict=True)]


class _Group(BaseModel):
    """A frozen, strict parameter group: unknown fields are refused, values are hashable."""

    model_config = ConfigDict(frozen=True, extra="forbid", validate_default=True)

    def key(self) -> str:
        """A canonical text of the group's values (cache keys)."""
        return self.model_dump_json()


class RecordingParams(_Group):
    """How the recordings are read and which body is the demonstrator (every recording)."""

    body: str | None = Field(
        None,
        min_length=1,
        max_length=64,
        description="the demonstrator's body id; null: the body that moves most (NTU's rule)",
    )
    bvh_unit: (
        Literal["auto", "m", "cm", "mm", "inch", "cmu"]
        | Annotated[float, Field(ge=1e-5, le=100.0, allow_inf_nan=False)]
    ) = Field(
        "auto",
        description="length unit of BVH files: a name (cmu: 1/0.45 inch), or metres per file "
        "unit (0.05644); auto: the unit giving the figure a human stature",
        json_schema_extra={"scale": "log"},
    )


class FloorParams(_Group):
    """Where the floor is: fitted through the planted feet, or the sensor pose given."""

    mode: Literal["auto", "fit", "given"] = Field(
        "auto",
        description="auto: fit, else fall back to the given (or default) pose; fit: fit or "
        "fail; given: use sensor_height_m and tilt_deg",
    )
    sensor_height_m: float | None = Field(
        None, ge=0.05, le=5.0, allow_inf_nan=False, description="sensor height above floor, m"
    )
    tilt_deg: float | None = Field(
        None, ge=-80.0, le=80.0, allow_inf_nan=False, description="sensor tilt, deg (+ down)"
    )


class DemosParams(_Group):
    """Which demonstrations the skill learns from, and how the floor maps to the workspace.

    ``boundaries`` maps a recording id to explicit ``[start_s, end_s]`` spans of its
    demonstrations (seconds on the recording's clock); a recording without an entry is split
    automatically. ``excluded`` lists demonstration ids (``"RECORDING_ID/INDEX"``) left out of
    learning; every other demonstration is selected.
    """

    boundaries: dict[
        Annotated[str, Field(max_length=64)], Annotated[tuple[Span, ...], Field(max_length=200)]
    ] = Field(default_factory=dict, description="recording id -> [[start_s, end_s], ...]")
    excluded: tuple[Annotated[str, Field(max_length=80)], ...] = Field(
        (), max_length=1000, description="demonstration ids left out of learning"
    )
    workspace_scale: float = Field(
        1.0, gt=0.0, le=100.0, allow_inf_nan=False, description="floor → workspace scale"
    )
    workspace_rotation_deg: float = Field(
        0.0, ge=-360.0, le=360.0, allow_inf_nan=False, description="floor → workspace rotation"
    )
    workspace_offset_xy: Point | None = Field(
        None, description="workspace offset, m; null: the demonstrations' mean start at 0"
    )
    trim: bool = Field(
        True,
        description="cut each walk to its onset and offset (CoG speed and heading rate): "
        "shifting, hopping and turning in place before and after it are left out; false: kept",
    )

    @field_validator("boundaries")
    @classmethod
    def _spans_increase(cls, v: dict[str, tuple[tuple[float, float], ...]]) -> Any:
        for rid, spans in v.items():
            for a, b in spans:
                if b <= a:
                    raise ValueError(f"{rid}: end_s must follow start_s, got [{a:g}, {b:g}]")
        return v


class SkillParams(_Group):
    """The DMP+GMR skill of the mobile-robot paper: GMM size, DMP gains, forcing-term scaling."""

    method: Literal["dmp_gmr", "dmp", "gmr_time"] = Field(
        "dmp_gmr",
        description="dmp_gmr: DMP with a GMR forcing term (the mobile-robot paper); dmp: classic "
        "DMP, skill.n_basis Gaussian basis functions (Ijspeert et al. 2013); gmr_time: GMM/GMR "
        "over time (the arm paper), K as skill.n_components",
    )
    n_basis: int = Field(30, ge=2, le=200, strict=True, description="basis functions of method dmp")
    n_components: (
        Annotated[int, Field(ge=N_COMPONENTS_MIN, le=N_COMPONENTS_MAX, strict=True)]
        | Literal["auto"]
    ) = Field(
        "auto",
        description=f"GMM components K ({N_COMPONENTS_MIN}..{N_COMPONENTS_MAX}), or auto: "
        "chosen by leave-one-demonstration-out held-out likelihood (one-SE rule)",
    )
    stiffness: float = Field(
        100.0, ge=1.0, le=2000.0, allow_inf_nan=False, description="DMP stiffness Gᵖ, 1/s²"
    )
    damping: float | None = Field(
        None,
        ge=0.1,
        le=200.0,
        allow_inf_nan=False,
        description="DMP damping Gᵛ, 1/s; null: critical, 2·sqrt(Gᵖ)",
    )
    phase_decay: float = Field(
        2.0,
        ge=0.1,
        le=20.0,
        allow_inf_nan=False,
        description="canonical-system decay α_v (gate exponential)",
    )
    gate: Literal["sigmoid", "exponential"] = Field(
        "sigmoid",
        description="canonical system gating the forcing term: sigmoid (Kulvicius et al. 2012, "
        "full authority to the end) or exponential exp(-α_v t/τ) (the paper's)",
    )
    scaling: Literal["invariant", "paper", "none"] = Field(
        "invariant", description="how the forcing term follows a moved goal"
    )
    covariance: Literal["exact", "paper"] = Field(
        "exact", description="GMR output covariance: exact moments, or the paper's Σh²Σ"
    )
    reg: float = Field(
        1e-6, ge=0.0, le=1.0, allow_inf_nan=False, description="EM covariance floor (variance)"
    )
    seed: Seed = Field(0, description="random seed of the EM initialisation")


class PlanParams(_Group):
    """Where the learned path goes (workspace metres) and how fast the robot drives it."""

    start_xy: Point | None = Field(None, description="start, m; null: the demos' mean start")
    goal_xy: Point | None = Field(None, description="goal, m; null: the demos' mean goal")
    speed_m_s: float = Field(
        0.4, ge=0.05, le=0.6, allow_inf_nan=False, description="cruise speed, m/s"
    )


def _weight(default: float, lo: float, hi: float, description: str) -> Any:
    """An MPC weight: a finite number in [lo, hi] that spans decades (its control moves log₁₀)."""
    return Field(
        default,
        ge=lo,
        le=hi,
        allow_inf_nan=False,
        json_schema_extra={"scale": "log"},
        description=description,
    )


class RunParams(_Group):
    """The simulated tracked run: scenario, compensator, offset start, noise seed, MPC."""

    scenario: Scenario = Field("field", description="the simulated disturbances")
    compensator: CompensatorName = Field("dob", description="the disturbance compensator")
    offset_start: bool = Field(
        False, strict=True, description="start 10 cm and 0.1 rad off the path"
    )
    seed: Seed = Field(0, description="random seed of the scenario's noise")
    # The MPC (Li et al. 2021, eq. 35-40): horizons in control steps of 10 ms, and the weights
    # on the path; the recovery weights the controller switches to far from the path are scaled
    # with them (so the defaults are exactly control.MPCConfig()'s).
    horizon: int = Field(
        25, ge=5, le=60, strict=True, description="MPC prediction horizon N, control steps"
    )
    control_horizon: int = Field(
        10, ge=1, le=30, strict=True, description="MPC control horizon N_c (≤ N), control steps"
    )
    q_y: float = _weight(2.0e5, 1e2, 1e8, "MPC weight on the cross-track error, 1/m²")
    q_psi: float = _weight(2.0e4, 1e1, 1e7, "MPC weight on the heading error, 1/rad²")
    q_s: float = _weight(2.0e4, 1e1, 1e7, "MPC weight on the along-track error, 1/m²")
    r_dv: float = _weight(1.0e2, 1e-1, 1e5, "MPC weight on the speed increment, s²/m²")
    r_dk: float = _weight(1.0e1, 1e-2, 1e4, "MPC weight on the curvature increment, m²")
    # The reference (issue 11 §3): what of the steering it leaves for the feedback and for the
    # disturbance; and when a run counts as failed (issue 11 §4).
    curvature_reserve: float = Field(
        0.1, ge=0.0, le=0.5, allow_inf_nan=False,
        description="share of the tightest turn (each way) the reference leaves for the feedback",
    )  # fmt: skip
    disturbance_rad_s: float | None = Field(
        None, ge=0.0, le=1.0, allow_inf_nan=False,
        description="heading-rate disturbance (either way) the reference leaves steering for, "
        "rad/s; null: the scenario's",
    )  # fmt: skip
    widen: bool = Field(
        False, strict=True,
        description="bend corners and U-turns far tighter than the robot into drivable turns, "
        "however far from the path (else they are smoothed and cut)",
    )  # fmt: skip
    miss_lateral_m: float = Field(
        0.05, gt=0.0, le=1.0, allow_inf_nan=False,
        description="a run farther than this from its reference (lateral, m) has failed",
    )  # fmt: skip
    miss_heading_deg: float = Field(
        5.0, gt=0.0, le=90.0, allow_inf_nan=False,
        description="a run more than this off its reference's heading (after 2 s, deg) has failed",
    )  # fmt: skip

    @field_validator("control_horizon")
    @classmethod
    def _control_within_prediction(cls, value: int, info: Any) -> int:
        horizon = info.data.get("horizon")
        if horizon is not None and value > horizon:
            raise ValueError(f"must be at most run.horizon ({horizon}), got {value}")
        return value


#: A gesture's name (an arm session's demonstrations are grouped by it): 1-64 letters, digits,
#: spaces, ``_``, ``.`` or ``-``, starting with a letter or digit.
GestureName = Annotated[
    str, Field(min_length=1, max_length=64, pattern=r"^[A-Za-z0-9][A-Za-z0-9 _.-]{0,63}$")
]


class ArmParams(_Group):
    """The arm chain of an arm session (the arm paper's system): human angles onto Sawyer, then
    GMM/GMR over time."""

    mapping: Literal["direct", "ik"] = Field(
        "direct",
        description="human arm onto Sawyer: direct (each anatomical angle drives its joint) or "
        "ik (the hand's place, scaled, by inverse kinematics with the elbow's swivel)",
    )
    n_components: (
        Annotated[int, Field(ge=N_COMPONENTS_MIN, le=N_COMPONENTS_MAX, strict=True)]
        | Literal["auto"]
    ) = Field("auto", description="GMM components K, or auto: chosen among 3..5 (the arm paper's)")
    pca: Annotated[int, Field(ge=1, le=7, strict=True)] | None = Field(
        2,
        description="PCA components of the joint angles before the GMM (the arm paper: 2); "
        "null: 7-D",
    )
    seed: Seed = Field(
        0,
        description="random seed; unused by arm learning today (its EM starts from consecutive "
        "phase bins, deterministic), kept so that files which set it load",
    )
    time_warp: Literal["dtw", "normalised"] = Field(
        "dtw",
        description="how the demonstrations share one time axis before learning: dtw (each "
        "warped onto a reference by dynamic time warping) or normalised (t / duration)",
    )
    gesture: GestureName | None = Field(
        None,
        description="the gesture learned and shown; null: the first gesture in source order",
    )
    groups: dict[Annotated[str, Field(max_length=64)], GestureName] = Field(
        default_factory=dict,
        max_length=1000,
        description="recording id -> gesture name (override); a recording without an entry "
        "belongs to its id without the take number (right_1 -> right)",
    )


class Params(BaseModel):
    """Every parameter of a session, one group per stage."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    recording: RecordingParams = Field(default_factory=RecordingParams)
    floor: FloorParams = Field(default_factory=FloorParams)
    demos: DemosParams = Field(default_factory=DemosParams)
    skill: SkillParams = Field(default_factory=SkillParams)
    plan: PlanParams = Field(default_factory=PlanParams)
    run: RunParams = Field(default_factory=RunParams)
    arm: ArmParams = Field(default_factory=ArmParams)


NAMESPACES: tuple[str, ...] = tuple(Params.model_fields)


def _group_model(namespace: str) -> type[_Group]:
    return Params.model_fields[namespace].annotation  # type: ignore[return-value]


def parameter_names() -> tuple[str, ...]:
    """Every full parameter name, ``namespace.field``, in declaration order."""
    return tuple(f"{ns}.{f}" for ns in NAMESPACES for f in _group_model(ns).model_fields)


def _nest(patch: dict[str, Any]) -> dict[str, dict[str, Any]]:
    """``{"skill.n_components": 4, "run": {"seed": 1}}`` → ``{"skill": {...}, "run": {...}}``."""
    if not isinstance(patch, dict):
        raise ConfigError(f"a parameter patch must be an object, got {type(patch).__name__}")
    nested: dict[str, dict[str, Any]] = {}
    for name, value in patch.items():
        if not isinstance(name, str):
            raise ConfigError(f"parameter names are strings, got {name!r}")
        ns, dot, field = name.partition(".")
        if ns not in NAMESPACES:
            raise ConfigError(
                f"{name}: unknown parameter namespace {ns!r}; expected one of "
                f"{', '.join(NAMESPACES)}",
                field=name,
            )
        if dot:
            if field not in _group_model(ns).model_fields:
                raise ConfigError(
                    f"{name}: unknown parameter; {ns} has "
                    f"{', '.join(_group_model(ns).model_fields)}",
                    field=name,
                )
            nested.setdefault(ns, {})[field] = value
        elif isinstance(value, dict):
            for k, v in value.items():
                if k not in _group_model(ns).model_fields:
                    raise ConfigError(
                        f"{ns}.{k}: unknown parameter; {ns} has "
                        f"{', '.join(_group_model(ns).model_fields)}",
                        field=f"{ns}.{k}",
                    )
                nested.setdefault(ns, {})[k] = v
        else:
            raise ConfigError(f"{name}: expected an object of {ns} parameters", field=name)
    return nested


def apply_patch(params: Params, patch: dict[str, Any]) -> Params:
    """``params`` with ``patch`` applied (nested ``{"skill": {...}}`` or dotted names).

    The result is validated as a whole; on any error nothing is applied and a
    :class:`ConfigError` names the first bad field (``skill.n_components: ...``).
    """
    nested = _nest(patch)
    merged = params.model_dump()
    for ns, changes in nested.items():
        merged[ns] = {**merged[ns], **changes}
    return validate_params(merged)


def validate_params(data: Any) -> Params:
    """A :class:`Params` from plain data (JSON), or :class:`ConfigError` naming the field."""
    try:
        return Params.model_validate(data)
    except ValidationError as exc:
        raise config_error(exc) from None


def config_error(exc: ValidationError, prefix: str = "") -> ConfigError:
    """The first error of a pydantic validation as one :class:`ConfigError` line.

    ``field`` is the parameter's full name (``plan.goal_xy``); where inside it the error is
    (an element, a recording id) follows in brackets in the message.
    """
    err = exc.errors(include_url=False)[0]
    # pydantic names union branches in the location ("constrained-int", "literal['auto']"):
    # they are not places in the data, so they go.
    loc = [p for p in err["loc"] if not (isinstance(p, str) and ("-" in p or "[" in p))]
    names = [str(p) for p in loc[:2]]
    inside = "".join(f"[{p}]" for p in loc[2:])
    field = prefix + ".".join(names)
    value = err.get("input")
    if err["type"] == "value_error":  # our own validators say what they found
        return ConfigError(f"{field}: {err['msg'].removeprefix('Value error, ')}", field=field)
    shown = json.dumps(value, default=str) if _small(value) else type(value).__name__
    msg = err["msg"]
    if field == "skill.n_components" and not inside:
        msg = f'expected an integer from {N_COMPONENTS_MIN} to {N_COMPONENTS_MAX} or "auto"'
    return ConfigError(f"{field}{inside}: {msg}, got {shown}", field=field or None)


def _small(value: Any) -> bool:
    try:
        return len(json.dumps(value, default=str)) <= 80
    except (TypeError, ValueError):
        return False


def parse_assignment(text: str) -> tuple[str, Any]:
    """``"skill.n_components=4"`` → ``("skill.n_components", 4)`` for the CLI's ``--set``.

    The value is JSON where it parses as JSON (numbers, ``true``, ``null``, lists, objects) and
    a plain string otherwise, so ``run.scenario=drift`` and ``skill.n_components=auto`` work
    unquoted.
    """
    name, eq, raw = text.partition("=")
    name = name.strip()
    if not eq or not name:
        raise ConfigError(f"--set {text!r}: expected NAME=VALUE, e.g. skill.n_components=4")
    raw = raw.strip()
    try:
        value = json.loads(raw)
    except ValueError:
        value = raw
    if isinstance(value, float) and not math.isfinite(value):
        raise ConfigError(f"--set {name}: expected a finite number, got {raw}")
    return name, value


def describe() -> dict[str, dict[str, Any]]:
    """Each parameter's schema: type, default, range, choices, description (UI and ``--help``).

    ``{"skill.n_components": {"default": "auto", "minimum": 1, "maximum": 15, "choices": None,
    "description": "...", "type": "integer|auto", "scale": "linear", "step": 1.0}, ...}``;
    ``scale`` is ``"log"`` for a parameter spanning decades (its control moves the exponent).
    """
    out: dict[str, dict[str, Any]] = {}
    defaults = Params().model_dump(mode="json")
    for ns in NAMESPACES:
        schema = _group_model(ns).model_json_schema()
        for fname, prop in schema["properties"].items():
            info: dict[str, Any] = {
                "default": defaults[ns][fname],
                "description": prop.get("description", ""),
                "minimum": None,
                "maximum": None,
                "choices": None,
            }
            branches = prop.get("anyOf", [prop])
            kinds = []
            for b in branches:
                if "enum" in b or "const" in b:
                    info["choices"] = [*(info["choices"] or []), *b.get("enum", [b.get("const")])]
                    kinds.append("choice")
                elif b.get("type") in ("integer", "number"):
                    info["minimum"] = b.get("minimum", b.get("exclusiveMinimum"))
                    info["maximum"] = b.get("maximum", b.get("exclusiveMaximum"))
                    kinds.append(b["type"])
                elif "type" in b:
                    kinds.append(b["type"])
            info["type"] = "|".join(kinds)
            info["scale"] = prop.get("scale", "linear")
            info["step"] = _step(info)
            out[f"{ns}.{fname}"] = info
    return out


def _step(info: dict[str, Any]) -> float | None:
    """A control's step for a numeric parameter: 1 for integers; else the coarsest of 1, 0.5,
    0.1, 0.05, ... giving at least 50 stops with the minimum and the default on the grid (of the
    exponent, for a ``"log"`` scale: 0.1 decade). None for a parameter without a range."""
    lo, hi, default = info["minimum"], info["maximum"], info["default"]
    if lo is None or hi is None:
        return None
    if "integer" in info["type"]:
        return 1.0
    if info["scale"] == "log":
        return 0.1
    d = default if isinstance(default, (int, float)) and not isinstance(default, bool) else None
    for step in (1.0, 0.5, 0.1, 0.05, 0.01, 0.005, 0.001):
        on_grid = all(v is None or abs(v / step - round(v / step)) < 1e-9 for v in (lo, d))
        if (hi - lo) / step >= 50 and on_grid:
            return step
    return 0.001


def help_text() -> str:
    """Every parameter with its default and range, one per line (``studio run --help``)."""
    lines = []
    for name, info in describe().items():
        rng = ""
        if info["minimum"] is not None or info["maximum"] is not None:
            rng = f" [{info['minimum']}..{info['maximum']}]"
        if info["choices"]:
            rng += " {" + ", ".join(str(c) for c in info["choices"]) + "}"
        default = json.dumps(info["default"])
        lines.append(f"  {name}={default}{rng}  {info['description']}")
    return "\n".join(lines)
