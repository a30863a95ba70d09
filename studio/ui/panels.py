"""The studio's panels: every control, its label, and its range from the parameter types.

:func:`build_panels` adds the controls to a viser GUI (shared by every browser tab) and returns
their handles; it wires nothing (``studio.ui.app`` does). Labels are the ones of issue 8, so that
operators' notes and scripts find them: panels ``Session``, ``Recording``, ``Video``, ``Demos``,
``Learning``, ``Tracking``, ``Plots``; controls ``Frame``, ``Play``, ``Pause``, ``GMM
components``, ``Auto``, ``Stiffness``, ``Damping``, ``Phase decay``, ``Basis functions``, ``Run
tracking``, ``Stop``, ``Playback speed``, ...

Slider ranges, steps and defaults come from :func:`studio.pipeline.params.describe` (no range
or step is written here). A parameter on a ``"log"`` scale (the MPC weights, which span decades)
gets a slider over its exponent, log₁₀ of the value (:func:`to_slider`, :func:`from_slider`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import viser

from studio.pipeline.params import describe
from studio.ui import plots

#: Panel titles, in order (folders of the control panel).
PANELS: tuple[str, ...] = (
    "Session",
    "Recording",
    "Video",
    "Demos",
    "Learning",
    "Tracking",
    "Plots",
)
#: The tabs that hold the panels.
TABS: dict[str, tuple[str, ...]] = {
    "Teach": ("Session", "Recording", "Video", "Demos"),
    "Learn": ("Learning",),
    "Drive": ("Tracking", "Plots"),
}
#: Replay speeds of a recording and playback speeds of a run (× real time).
SPEEDS: tuple[str, ...] = ("0.25x", "0.5x", "1x", "2x", "4x", "8x")
#: Labels of the learning methods ``skill.method`` may take (others show as their name).
METHOD_LABELS: dict[str, str] = {
    "dmp_gmr": "DMP + GMR (mobile-robot paper)",
    "dmp": "classic DMP (basis functions)",
    "gmr_time": "GMM/GMR over time",
}
#: The MPC's parameters and their sliders' labels (the weights' sliders move log₁₀).
MPC_CONTROLS: dict[str, str] = {
    "run.horizon": "Prediction horizon",
    "run.control_horizon": "Control horizon",
    "run.q_y": "Lateral weight (log₁₀)",
    "run.q_psi": "Heading weight (log₁₀)",
    "run.q_s": "Along-track weight (log₁₀)",
    "run.r_dv": "Speed-change weight (log₁₀)",
    "run.r_dk": "Steering-change weight (log₁₀)",
}
#: The tab of the Arm mode (``studio.ui.arm`` builds its panels), after ``TABS``.
ARM_TAB = "Arm"
#: What the Learn and Drive tabs say in Arm mode.
ARM_NOTE = (
    "This is an arm session: its learning, reproduction, correction and stream to the robot "
    "are in the **Arm** tab."
)
AUTO_BODY = "auto (the body that moves most)"
VIDEO_SIZE = (180, 320)  # placeholder image, pixels (h, w)


def speed_factor(label: str) -> float:
    """``"2x"`` → 2.0."""
    return float(label.rstrip("x"))


@dataclass(frozen=True)
class SliderSpec:
    """A parameter's slider: range, step and default from ``describe()``, in slider units
    (log₁₀ of the value when ``log``)."""

    name: str
    minimum: float
    maximum: float
    step: float
    default: float | None
    log: bool = False


def slider_spec(name: str, schema: dict[str, dict[str, Any]] | None = None) -> SliderSpec:
    info = (schema or describe())[name]
    lo, hi, default, step = info["minimum"], info["maximum"], info["default"], info["step"]
    if lo is None or hi is None or step is None:
        raise KeyError(f"{name} has no numeric range in studio.pipeline.params")
    d = default if isinstance(default, (int, float)) and not isinstance(default, bool) else None
    if info["scale"] == "log":
        d10 = None if d is None else round(math.log10(d), 1)
        return SliderSpec(name, math.log10(lo), math.log10(hi), step, d10, log=True)
    return SliderSpec(name, float(lo), float(hi), float(step), None if d is None else float(d))


def to_slider(spec: SliderSpec, value: float) -> float:
    """A parameter's value as its slider's position (clamped; log₁₀ on a log scale)."""
    return clamp(spec, round(math.log10(value), 1) if spec.log else value)


def from_slider(spec: SliderSpec, position: float) -> float:
    """A slider's position as the parameter's value (three significant digits on a log scale,
    so 10^5.3 is 2e5 and not 199526.23)."""
    return float(f"{10.0**position:.3g}") if spec.log else float(position)


def clamp(spec: SliderSpec, value: float) -> float:
    return float(min(spec.maximum, max(spec.minimum, value)))


@dataclass
class Panels:
    """Handles of every control (built by :func:`build_panels`)."""

    tabs: Any
    folders: dict[str, Any]
    reset_view: Any
    shadows: Any
    # Session
    session_name: Any
    session_status: Any
    example: Any
    open_example: Any
    new_session: Any
    upload_recording: Any
    upload_session: Any
    save: Any
    download: Any
    # Recording
    recording: Any
    frame: Any
    play: Any
    pause: Any
    replay_speed: Any
    time: Any
    body: Any
    demonstrator: Any
    cleaning: Any
    # Video
    video: Any
    video_note: Any
    upload_video: Any
    # Demos
    demos_folder: Any
    demos_note: Any
    mark_start: Any
    mark_end: Any
    auto_segment: Any
    # Learning
    method: Any
    method_note: Any
    n_components: Any
    auto_k: Any
    k_note: Any
    selection_plot: Any
    stiffness: Any
    critical: Any
    damping: Any
    phase_decay: Any
    basis_functions: Any
    learn_status: Any
    # Tracking
    scenario: Any
    compensator: Any
    mpc: dict[str, Any]
    mpc_note: Any
    speed: Any
    offset_start: Any
    run: Any
    stop: Any
    playback_speed: Any
    progress: Any
    run_status: Any
    # Plots
    paper_bounds: Any
    plots: dict[str, Any]
    specs: dict[str, SliderSpec] = field(default_factory=dict)
    demo_boxes: dict[str, Any] = field(default_factory=dict)
    #: tab label -> its handle (``TABS`` and ``ARM_TAB``, which ``studio.ui.arm`` fills)
    tab_handles: dict[str, Any] = field(default_factory=dict)
    #: notes shown in the Learn and Drive tabs in Arm mode (their panels are hidden then)
    arm_notes: list[Any] = field(default_factory=list)


def _choices(schema: dict[str, dict[str, Any]], name: str) -> tuple[str, ...]:
    return tuple(str(c) for c in schema[name]["choices"] or ())


def placeholder_image() -> np.ndarray:
    """A grey frame for the Video panel when the recording has no colour video."""
    h, w = VIDEO_SIZE
    img = np.full((h, w, 3), 48, dtype=np.uint8)
    img[::20, :, :] = 60
    img[:, ::20, :] = 60
    return img


def build_panels(server: viser.ViserServer, examples: tuple[str, ...]) -> Panels:
    """Every panel and control on ``server.gui`` (shared by all tabs); see the module docstring."""
    gui = server.gui
    schema = describe()
    specs = {
        n: slider_spec(n, schema)
        for n in (
            "skill.n_components",
            "skill.stiffness",
            "skill.damping",
            "skill.phase_decay",
            "skill.n_basis",
            "plan.speed_m_s",
            *MPC_CONTROLS,
        )
    }

    def param_slider(label: str, spec: SliderSpec, initial: float | None = None) -> Any:
        """A slider over a parameter's range, at ``initial`` (default: its default or minimum)."""
        return gui.add_slider(
            label,
            min=spec.minimum,
            max=spec.maximum,
            step=spec.step,
            initial_value=(spec.default or spec.minimum) if initial is None else initial,
            hint=schema[spec.name]["description"],
        )

    def param_dropdown(label: str, name: str) -> Any:
        """A dropdown over a parameter's choices, at its default."""
        return gui.add_dropdown(
            label,
            options=_choices(schema, name),
            initial_value=str(schema[name]["default"]),
            hint=schema[name]["description"],
        )

    folders: dict[str, Any] = {}
    reset_view = gui.add_button(
        "Reset view",
        icon=viser.Icon.FOCUS_CENTERED,
        color="gray",
        hint="this tab's camera back to the first view of the demonstrations and the Kinect",
    )
    shadows = gui.add_checkbox(
        "Shadows",
        initial_value=False,
        hint="shadows on the floor (every tab); off, a frame costs half as much in a browser "
        "without a GPU",
    )
    tabs = gui.add_tab_group()
    tab_handles: dict[str, Any] = {}
    arm_notes: list[Any] = []

    with tabs.add_tab("Teach", viser.Icon.USER) as tab_handles["Teach"]:
        with gui.add_folder("Session") as f:
            folders["Session"] = f
            session_name = gui.add_text("Name", initial_value="", hint="the session's name")
            session_status = gui.add_markdown("")
            example = gui.add_dropdown(
                "Example", options=examples or ("(none)",), initial_value=examples[0]
            )
            open_example = gui.add_button("Open example", icon=viser.Icon.FOLDER_OPEN)
            new_session = gui.add_button("New", icon=viser.Icon.FILE_PLUS)
            upload_recording = gui.add_upload_button(
                "Upload recording",
                icon=viser.Icon.UPLOAD,
                hint="a recording (NTU .skeleton, Kinectron JSON, k4abt, BVH, .gz too) or a "
                "demonstration table (CSV x,y[,t])",
            )
            upload_session = gui.add_upload_button(
                "Upload session file", icon=viser.Icon.FILE_UPLOAD, mime_type=".zip"
            )
            save = gui.add_button("Save", icon=viser.Icon.DEVICE_FLOPPY)
            download = gui.add_button("Download", icon=viser.Icon.DOWNLOAD)
        with gui.add_folder("Recording") as f:
            folders["Recording"] = f
            recording = gui.add_dropdown("Recording", options=("(none)",))
            frame = gui.add_slider("Frame", min=0, max=1, step=1, initial_value=0)
            play = gui.add_button("Play", icon=viser.Icon.PLAYER_PLAY)
            pause = gui.add_button("Pause", icon=viser.Icon.PLAYER_PAUSE, visible=False)
            replay_speed = gui.add_dropdown("Replay speed", options=SPEEDS, initial_value="1x")
            time = gui.add_markdown("Time: –")
            body = gui.add_markdown("Body shown: –")
            demonstrator = gui.add_dropdown(
                "Demonstrator",
                options=(AUTO_BODY,),
                initial_value=AUTO_BODY,
                hint=schema["recording.body"]["description"],
            )
            cleaning = gui.add_markdown("")
        with gui.add_folder("Video", expand_by_default=False) as f:
            folders["Video"] = f
            video = gui.add_image(placeholder_image(), label="Colour video", format="jpeg")
            video_note = gui.add_markdown("No colour video for this recording.")
            upload_video = gui.add_upload_button(
                "Upload video",
                icon=viser.Icon.MOVIE,
                mime_type="video/*,.avi,.mp4,.mkv",
                hint="the current recording's colour video (.avi, .mp4, .mkv): it starts at the "
                "recording's first time stamp",
            )
        with gui.add_folder("Demos") as f:
            folders["Demos"] = f
            demos_folder = f
            demos_note = gui.add_markdown("")
            mark_start = gui.add_button(
                "Mark start", hint="start a demonstration at the current frame"
            )
            mark_end = gui.add_button(
                "Mark end",
                hint="end the demonstration begun with Mark start at the current frame; the "
                "recording's boundaries are then the ones marked",
            )
            auto_segment = gui.add_button(
                "Auto-segment",
                hint="forget this recording's marked boundaries: split it automatically",
            )

    with tabs.add_tab("Learn", viser.Icon.BRAIN) as tab_handles["Learn"]:
        arm_notes.append(gui.add_markdown(ARM_NOTE, visible=False))
    with tab_handles["Learn"], gui.add_folder("Learning") as f:
        folders["Learning"] = f
        methods = _choices(schema, "skill.method")
        method = gui.add_dropdown(
            "Method",
            options=tuple(METHOD_LABELS.get(m, m) for m in methods),
            initial_value=METHOD_LABELS.get(methods[0], methods[0]),
            hint=schema["skill.method"]["description"],
        )
        method_note = gui.add_markdown(
            ""
            if len(methods) > 1
            else "Only DMP + GMR is available in this version (`skill.method` has one "
            "choice): the classic DMP and GMM/GMR over time are not."
        )
        k = specs["skill.n_components"]
        n_components = gui.add_slider(
            "GMM components",
            min=int(k.minimum),
            max=int(k.maximum),
            step=1,
            initial_value=int(k.minimum),
            hint=schema["skill.n_components"]["description"],
        )
        auto_k = gui.add_button(
            "Auto", hint="choose K by held-out likelihood (skill.n_components = auto)"
        )
        k_note = gui.add_markdown("")
        selection_plot = plots.selection_plot(gui)
        st = specs["skill.stiffness"]
        stiffness = param_slider("Stiffness", st)
        critical = gui.add_checkbox(
            "Critical damping",
            initial_value=schema["skill.damping"]["default"] is None,
            hint="damping follows stiffness: Gᵛ = 2·sqrt(Gᵖ)",
        )
        dm = specs["skill.damping"]
        damping = param_slider("Damping", dm, clamp(dm, 2.0 * math.sqrt(st.default or st.minimum)))
        phase_decay = param_slider("Phase decay", specs["skill.phase_decay"])
        basis_functions = param_slider("Basis functions", specs["skill.n_basis"])
        basis_functions.disabled = schema["skill.method"]["default"] != "dmp"
        learn_status = gui.add_markdown("")

    with tabs.add_tab("Drive", viser.Icon.CAR) as tab_handles["Drive"]:
        arm_notes.append(gui.add_markdown(ARM_NOTE, visible=False))
        with gui.add_folder("Tracking") as f:
            folders["Tracking"] = f
            scenario = param_dropdown("Scenario", "run.scenario")
            compensator = param_dropdown("Compensator", "run.compensator")
            with gui.add_folder("MPC", expand_by_default=False):
                mpc_note = gui.add_markdown(
                    "Horizons in control steps of 10 ms; weights on the path as log₁₀ (the "
                    "recovery weights, used far from the path, scale with them)."
                )
                mpc = {
                    name: param_slider(label, specs[name]) for name, label in MPC_CONTROLS.items()
                }
            speed = param_slider("Speed", specs["plan.speed_m_s"])
            offset_start = gui.add_checkbox(
                "Offset start",
                initial_value=bool(schema["run.offset_start"]["default"]),
                hint=schema["run.offset_start"]["description"],
            )
            run = gui.add_button("Run tracking", icon=viser.Icon.PLAYER_PLAY, color="green")
            stop = gui.add_button("Stop", icon=viser.Icon.PLAYER_STOP, color="red")
            playback_speed = gui.add_dropdown(
                "Playback speed",
                options=SPEEDS,
                initial_value="1x",
                hint="how fast the robot drives on screen (× simulated time)",
            )
            progress = gui.add_progress_bar(0.0, animated=False)
            run_status = gui.add_markdown("No run yet.")
        with gui.add_folder("Plots") as f:
            folders["Plots"] = f
            paper_bounds = gui.add_dropdown(
                "Paper bounds",
                options=tuple(plots.PAPER_BOUNDS),
                initial_value="off",
                hint="draw the mobile-robot paper's real-robot error bounds (Fig. 4b, 5b) on the "
                "x, y and heading error plots; they set the plots' scale",
            )
            run_plots = plots.run_plots(gui)
    tab_handles[ARM_TAB] = tabs.add_tab(ARM_TAB, viser.Icon.ROBOT)

    return Panels(
        tabs=tabs,
        folders=folders,
        reset_view=reset_view,
        shadows=shadows,
        session_name=session_name,
        session_status=session_status,
        example=example,
        open_example=open_example,
        new_session=new_session,
        upload_recording=upload_recording,
        upload_session=upload_session,
        save=save,
        download=download,
        recording=recording,
        frame=frame,
        play=play,
        pause=pause,
        replay_speed=replay_speed,
        time=time,
        body=body,
        demonstrator=demonstrator,
        cleaning=cleaning,
        video=video,
        video_note=video_note,
        upload_video=upload_video,
        demos_folder=demos_folder,
        demos_note=demos_note,
        mark_start=mark_start,
        mark_end=mark_end,
        auto_segment=auto_segment,
        method=method,
        method_note=method_note,
        n_components=n_components,
        auto_k=auto_k,
        k_note=k_note,
        selection_plot=selection_plot,
        stiffness=stiffness,
        critical=critical,
        damping=damping,
        phase_decay=phase_decay,
        basis_functions=basis_functions,
        learn_status=learn_status,
        scenario=scenario,
        compensator=compensator,
        mpc=mpc,
        mpc_note=mpc_note,
        speed=speed,
        offset_start=offset_start,
        run=run,
        stop=stop,
        playback_speed=playback_speed,
        progress=progress,
        run_status=run_status,
        paper_bounds=paper_bounds,
        plots=run_plots,
        specs=specs,
        tab_handles=tab_handles,
        arm_notes=arm_notes,
    )


def method_value(label: str) -> str:
    """The ``skill.method`` value of a Method dropdown label."""
    for k, v in METHOD_LABELS.items():
        if v == label:
            return k
    return label
