"""The Rerun viewer layouts: :func:`default_blueprint` for an episode recording (``sim_time``)
and :func:`training_blueprint` for a run's training recording (``frames``).

Rerun 0.41 has one time panel per recording, shared by every tab of its layout, so a training
curve on ``frames`` and an episode on ``sim_time`` cannot both open in view in one recording. A
run therefore writes two: ``<task>.rrd`` (the episode, application id ``hydraulic_hop``) and
``training.rrd`` (the scalars, application id :data:`TRAINING_APPLICATION_ID`). The viewer keeps
one layout per application id, so ``rerun <run>/*.rrd`` opens each on its own timeline.

The blueprint travels in the same ``.rrd`` file as the data but in a *separate store*:
``RrdReader(path).blueprints()`` lists it as a ``StoreEntry`` of kind ``"blueprint"`` with the
recording's ``application_id`` and a random recording id of its own, while
``RrdReader(path).recordings()`` lists the data. :func:`~hydraulic_hop.recording.read_recording`
reports both.

Legends are hidden: they cover the curves of a small view. A view's name says what its series
are, by colour where it holds several (the colours are logged with the series, ``SeriesLines``);
hovering a curve names it too. A time-series view labels its x axis relative to its first
sample, so views whose series start later than the others' (the losses, at the first update)
get a NaN sample at the start (``TrainingRecordings``): every view's ticks then read alike.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
import rerun.blueprint as rrb

from hydraulic_hop.recording._util import FRAMES_TIMELINE, SIM_TIMELINE, _clean_path

#: The training recording's application id: its own layout, on its own timeline.
TRAINING_APPLICATION_ID = "hydraulic_hop_training"

# Colours shared by the layouts' names and the logged series (SeriesLines / SeriesPoints).
GREEN = (44, 160, 44)
GREY = (140, 140, 140)
RED = (214, 39, 40)
BLUE = (31, 119, 180)
ORANGE = (255, 127, 14)
PURPLE = (148, 103, 189)
BROWN = (140, 86, 75)
BLACK = (40, 40, 40)

#: Training series (entities ``/train/<key>``): legend name and colour. ``result`` is the run's
#: result (``algo.eval.result``: the best or the last evaluation), one point on the return view.
TRAINING_SERIES: dict[str, tuple[str, tuple[int, int, int]]] = {
    "eval_return": ("evaluation return", GREEN),
    "train_return": ("training episodes' mean return", GREY),
    "result": ("the run's result", RED),
    "eval_apex": ("evaluation apex [m]", BLUE),
    "eval_apex_mm": ("evaluation apex [mm]", BLUE),
    "eval_energy_j": ("evaluation actuator energy [J]", ORANGE),
    "eval_hydraulic_energy_j": ("evaluation hydraulic energy [J]", ORANGE),
    "eval_sum_reward_height": ("height term R1", BLUE),
    "eval_sum_reward_distance": ("distance term R2", ORANGE),
    "eval_sum_reward_flow": ("flow term R3", PURPLE),
    "eval_sum_reward_goal": ("goal term", BROWN),
    "loss_critic": ("critic loss", PURPLE),
    "loss_actor": ("actor loss (-Q)", BROWN),
}


def design_views(axes: tuple[str, ...], physical: str) -> tuple[tuple[str, tuple[str, ...]], ...]:
    """The learned design's row (algo.design.learn): each axis's distribution, its mean and
    mean +- std, and the mean design's physical parameter ``physical``."""
    views = tuple((f"design: {axis} level, the distribution's mean (green) +- std (grey)",
                   (f"design_{axis}", f"design_{axis}_low", f"design_{axis}_high"))
                  for axis in axes)
    return views + ((f"design: {physical.replace('_', ' ')} of the mean",
                     (f"design_{physical}",)),)


def design_series(axes: tuple[str, ...], physical: str) -> dict[str, tuple[str, tuple]]:
    """Legend names and colours of :func:`design_views`' series."""
    series = {f"design_{physical}": (f"design {physical}", BLUE)}
    for axis in axes:
        series[f"design_{axis}"] = (f"design {axis} level: mean", GREEN)
        series[f"design_{axis}_low"] = (f"design {axis} level: mean - std", GREY)
        series[f"design_{axis}_high"] = (f"design {axis} level: mean + std", GREY)
    return series


CURRICULUM_VIEWS = (("course curriculum: the simulations' mean level (green) and share at the "
                     "top level (blue)", ("course_level_mean", "course_level_top")),)
CURRICULUM_SERIES = {"course_level_mean": ("mean curriculum level", GREEN),
                     "course_level_top": ("share at the top level", BLUE)}


def _training_views(system: str) -> tuple[tuple[tuple[str, tuple[str, ...]], ...], ...]:
    """Rows of (view name, keys): the return, the system's own evaluation figures, the losses."""
    ret = ("return against environment frames: evaluation (green), training episodes' mean "
           "(grey), the run's result (red point)", ("eval_return", "train_return", "result"))
    losses = (("critic loss", ("loss_critic",)), ("actor loss (-Q)", ("loss_actor",)))
    if system == "pogo":
        figures = (("evaluation apex [mm]", ("eval_apex_mm",)),
                   ("evaluation actuator energy [J]", ("eval_energy_j",)))
    elif system == "leg":
        figures = (("evaluation apex [m]", ("eval_apex",)),
                   ("evaluation hydraulic energy [J]", ("eval_hydraulic_energy_j",)),
                   ("reward terms, episode sums: height (blue), distance (orange), flow "
                    "(purple), goal (brown)",
                    ("eval_sum_reward_height", "eval_sum_reward_distance",
                     "eval_sum_reward_flow", "eval_sum_reward_goal")))
    else:
        raise ValueError(f"system={system!r} must be 'pogo' or 'leg'")
    return ((ret,), figures, losses)


#: Training views by system, row by row: ((view name, keys under ``/train``), ...) per row.
#: Only the system's own figures: the pogo's actuator energy, the leg's hydraulic energy.
TRAINING_VIEWS: dict[str, tuple[tuple[tuple[str, tuple[str, ...]], ...], ...]] = {
    system: _training_views(system) for system in ("pogo", "leg")}

#: Pogo episode views, row by row: (view name, signal under ``<prefix>/signals``).
POGO_VIEWS: tuple[tuple[tuple[str, str], ...], ...] = (
    (("foot height [m]", "height"), ("reward per step", "reward")),
    (("actuator position [m]", "actuator_position"),
     ("actuator velocity [m/s]", "actuator_velocity"),
     ("actuator acceleration [m/s²]", "actuator_acceleration")),
    (("actuator power [W], mean over each step", "power"),
     ("actuator energy [J]: power integrated over time", "energy")),
)
#: The pogo's 3D camera: a close side view of the foot's few centimetres of travel and the ruler
#: beside it (recording/pogo.py), not the whole rod.
POGO_EYE = ((0.22, -0.42, 0.12), (0.03, 0.0, 0.06))
#: Leg time-series views by tab: (view name, entity paths under ``<prefix>/signals``). Hip
#: blue, knee orange; cap-side pressure red, rod-side blue; the foot orange, its plan green:
#: a tab's name gives the key (:data:`LEG_TABS`), a view's name its unit. Two views a row,
#: two rows a tab (four a tab at most): a view of a quarter of the window labels its axes
#: (the viewer labels only powers of ten that stand far enough apart).
LEG_VIEWS: dict[str, tuple[tuple[str, tuple[str, ...]], ...]] = {
    "jump": (
        ("foot height (orange) and its plan (green) [m]",
         ("foot/height", "foot_reference/height")),
    ),
    "hydraulics": (
        ("hip chamber pressures [MPa]", ("pressure/hip_a", "pressure/hip_b")),
        ("knee chamber pressures [MPa]", ("pressure/knee_a", "pressure/knee_b")),
        ("supply flows [L/s]", ("supply_flow/**",)),
        ("valve commands [-1, 1]", ("valve_command/**",)),
    ),
    "cylinders": (
        ("cylinder forces [kN]", ("cylinder_force/**",)),
        ("cylinder velocities [m/s]", ("cylinder_velocity/**",)),
        ("cylinder lengths [m]", ("cylinder_length/**",)),
        ("joint angles [rad]", ("joint_angle/**",)),
    ),
    "reward terms": (
        ("reward per decision (the sum of the terms)", ("reward/total",)),
        ("height term R1 / R1*", ("reward/height",)),
        ("distance term R2", ("reward/distance",)),
        ("flow term R3", ("reward/flow",)),
        ("goal term (a miss, at the end)", ("reward/goal",)),
    ),
}


#: The leg's tabs' names, by :data:`LEG_VIEWS` key: with the colour key of their views.
LEG_TABS: dict[str, str] = {
    "jump": "jump",
    "hydraulics": "hydraulics: hip blue, knee orange; pressures pA (cap side) red, pB (rod side)"
                  " blue",
    "cylinders": "cylinders and joints: hip blue, knee orange",
    "reward terms": "reward terms",
}


def default_blueprint(
    prefix: str = "eval",
    system: str = "pogo",
    *,
    eye: tuple[Sequence[float], Sequence[float]] | None = None,
) -> rrb.Blueprint:
    """The layout of an episode recording, on ``sim_time``.

    ``system="pogo"``, one tab ``<prefix>``: a 3D view of ``<prefix>/world`` above the episode's
    figures (``<prefix>/summary``: apex, energy, return), beside three rows of time series of
    ``<prefix>/signals`` (:data:`POGO_VIEWS`): foot height and reward; actuator position,
    velocity and acceleration; power and energy.

    ``system="leg"``, four tabs (:data:`LEG_VIEWS`, :data:`LEG_TABS`): ``jump``: the 3D view
    ``leg`` of ``<prefix>/world`` above the jump's figures (``<prefix>/summary``: apex and
    landing against the target, errors, return), beside the foot's path in the x-z plane
    (``<prefix>/plane``: the path, its plan, the target, the obstacles, a 0.1 m grid) above the
    foot height against its plan; ``hydraulics``: chamber pressures, supply flows, valve
    commands; ``cylinders``: cylinder forces, velocities and lengths, joint angles; ``reward
    terms``: the reward per decision and each of its terms. ``eye=(position, look_target)``
    (world metres, z up) fixes the 3D camera (e.g. :func:`leg_view_eye` of an episode: a side
    view); ``None`` lets the viewer fit it.

    The blueprint and selection panels start collapsed, the time panel on ``sim_time``, paused
    at the start. The training scalars have a recording of their own (:func:`training_blueprint`).
    """
    prefix = _clean_path(prefix, "prefix")
    if system == "pogo":
        episode = _pogo_tab(prefix)
    elif system == "leg":
        episode = _leg_tabs(prefix, eye)
    else:
        raise ValueError(f"system={system!r} must be 'pogo' or 'leg'")
    # Side panels collapsed (the top-right buttons open them): the views get the width.
    return rrb.Blueprint(episode, rrb.BlueprintPanel(state="collapsed"),
                         rrb.SelectionPanel(state="collapsed"),
                         rrb.TimePanel(state="collapsed", timeline=SIM_TIMELINE,
                                       play_state="paused"))


def training_blueprint(total_frames: int, system: str = "pogo",
                       design: tuple[tuple[str, tuple[str, ...]], ...] = ()) -> rrb.Blueprint:
    """The layout of a training recording on the ``frames`` timeline (environment frames): the
    return (evaluation, training episodes, and the run's result evaluation as a point) on
    top, the system's own evaluation figures below (:data:`TRAINING_VIEWS`; the pogo's apex
    and actuator energy, the leg's apex, hydraulic energy and reward terms), the losses at the
    bottom; ``design``, a row of views between them: the learned design's
    (:func:`design_views`) and the course curriculum's (:data:`CURRICULUM_VIEWS`).

    Every view shows frames 0 to ``total_frames``, the whole run, whatever its data cover: its
    visible time range is that, its x axis that and 5 % more (the last evaluation's point clear
    of the edge). The time panel opens paused: a view shows its whole range whatever the
    cursor (following the data, the viewer opened with its cursor, and the curves, stopped
    partway through a long run's file)."""
    frames = max(1, int(total_frames))
    start = rrb.TimeRangeBoundary.absolute(seq=0)
    end = rrb.TimeRangeBoundary.absolute(seq=frames)
    whole_run = rrb.TimeAxis(link=rrb.components.LinkAxis.Independent, view_range=rrb.TimeRange(
        start=start, end=rrb.TimeRangeBoundary.absolute(seq=frames + frames // 20)))
    visible = rrb.VisibleTimeRange(FRAMES_TIMELINE, start=start, end=end)
    rows = [rrb.Horizontal(*(rrb.TimeSeriesView(
        name=name, origin="/train", contents=[f"$origin/{k}" for k in keys],
        plot_legend=rrb.PlotLegend(visible=False), axis_x=whole_run, time_ranges=[visible])
        for name, keys in row)) for row in _rows(system, design)]
    training = rrb.Vertical(*rows, row_shares=[4, 3] + [3] * (len(rows) - 2), name="training")
    return rrb.Blueprint(training, rrb.BlueprintPanel(state="collapsed"),
                         rrb.SelectionPanel(state="collapsed"),
                         rrb.TimePanel(state="collapsed", timeline=FRAMES_TIMELINE,
                                       play_state="paused"))


def _rows(system: str, design: tuple) -> tuple:
    ret, figures, losses = _training_views(system)
    return (ret, figures, design, losses) if design else (ret, figures, losses)


def _series_view(name: str, origin: str, paths: Sequence[str]) -> rrb.TimeSeriesView:
    return rrb.TimeSeriesView(name=name, origin=origin,
                              contents=[f"$origin/{path}" for path in paths],
                              plot_legend=rrb.PlotLegend(visible=False))


def _pogo_tab(prefix: str) -> rrb.Container:
    signals = f"/{prefix}/signals"
    position, target = POGO_EYE
    eye = rrb.EyeControls3D(position=position, look_target=target, eye_up=(0.0, 0.0, 1.0))
    rows = [rrb.Horizontal(*(_series_view(name, signals, [key]) for name, key in row))
            for row in POGO_VIEWS]
    left = rrb.Vertical(
        rrb.Spatial3DView(name="pogo stick", origin=f"/{prefix}/world", eye_controls=eye),
        rrb.TextDocumentView(name="episode", origin=f"/{prefix}/summary"),
        row_shares=[5, 1])
    return rrb.Horizontal(left, rrb.Vertical(*rows), column_shares=[2, 3], name=prefix)


def _leg_tabs(prefix: str, eye: tuple[Sequence[float], Sequence[float]] | None) -> rrb.Container:
    signals = f"/{prefix}/signals"
    controls = None
    if eye is not None:
        position, target = (np.asarray(v, dtype=np.float64).reshape(3) for v in eye)
        controls = rrb.EyeControls3D(position=position, look_target=target, eye_up=(0.0, 0.0, 1.0))
    views: Mapping[str, list[rrb.TimeSeriesView]] = {
        tab: [_series_view(name, signals, paths) for name, paths in tab_views]
        for tab, tab_views in LEG_VIEWS.items()}
    jump = rrb.Horizontal(
        rrb.Vertical(rrb.Spatial3DView(name="leg", origin=f"/{prefix}/world",
                                       eye_controls=controls),
                     rrb.TextDocumentView(name="jump: target and result",
                                          origin=f"/{prefix}/summary"),
                     row_shares=[3, 1]),
        rrb.Vertical(rrb.Spatial2DView(name="foot path in x-z (orange), its plan (green), "
                                            "target, obstacles; grid 0.1 m",
                                       origin=f"/{prefix}/plane"),
                     *views["jump"], row_shares=[3, 2]),
        column_shares=[1, 1], name=LEG_TABS["jump"])
    quads = [rrb.Vertical(rrb.Horizontal(*views[tab][:2]), rrb.Horizontal(*views[tab][2:]),
                          name=LEG_TABS[tab]) for tab in ("hydraulics", "cylinders")]
    total, *terms = views["reward terms"]
    rewards = rrb.Vertical(total, rrb.Horizontal(*terms[:2]), rrb.Horizontal(*terms[2:]),
                           name=LEG_TABS["reward terms"])
    return rrb.Tabs(jump, *quads, rewards, active_tab=0, name=prefix)
