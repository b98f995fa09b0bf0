"""The Rerun viewer layouts: :func:`default_blueprint` for an episode recording (``sim_time``)
and :func:`training_blueprint` for a run's training recording (``step``).

Rerun 0.41 has one time panel per recording, shared by every tab of its layout, so a training
curve on ``step`` and an episode on ``sim_time`` cannot both open in view in one recording. A
run therefore writes two: ``<task>.rrd`` (the episode, application id ``hydraulic_hop``) and
``training.rrd`` (the scalars, application id :data:`TRAINING_APPLICATION_ID`). The viewer keeps
one layout per application id, so ``rerun <run>/*.rrd`` opens each on its own timeline.

The blueprint travels in the same ``.rrd`` file as the data but in a *separate store*:
``RrdReader(path).blueprints()`` lists it as a ``StoreEntry`` of kind ``"blueprint"`` with the
recording's ``application_id`` and a random recording id of its own, while
``RrdReader(path).recordings()`` lists the data. :func:`~hydraulic_hop.recording.read_recording`
reports both.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import rerun.blueprint as rrb

from hydraulic_hop.recording._util import SIM_TIMELINE, STEP_TIMELINE, _clean_path

#: The training recording's application id: its own layout, on its own timeline.
TRAINING_APPLICATION_ID = "hydraulic_hop_training"
#: Training scalars shown by :func:`training_blueprint`, by view.
#: One unit (and one scale) per view: the critic's loss and the actor's (-Q) differ by orders.
TRAINING_VIEWS: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("return (evaluation, training)", ("eval_return", "train_return")),
    ("apex [m]", ("eval_apex",)),
    ("evaluation power sum p [W] / hydraulic energy [J]", ("eval_cumulative_power",
                                                         "eval_hydraulic_energy_j")),
    ("critic loss", ("loss_critic",)),
    ("actor loss (-Q)", ("loss_actor",)),
)
#: Pogo episode views, one unit each: (view name, signal).
POGO_VIEWS: tuple[tuple[str, str], ...] = (
    ("foot height [m]", "height"),
    ("reward", "reward"),
    ("actuator position [m]", "actuator_position"),
    ("actuator velocity [m/s]", "actuator_velocity"),
    ("actuator acceleration [m/s²]", "actuator_acceleration"),
    ("power [W]", "power"),
    ("cumulative power sum p [W]", "cumulative_power"),
)
#: The pogo's 3D camera: a close side view of the foot's few centimetres of travel and the ruler
#: beside it (recording/pogo.py), not the whole rod.
POGO_EYE = ((0.22, -0.42, 0.12), (0.03, 0.0, 0.06))
#: Leg time-series views: (view name, entity paths under ``<prefix>/signals``). One unit and at
#: most two or three series a view, so that a legend fits beside the data.
LEG_VIEWS: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("foot height and reference [m]", ("foot/height", "foot_reference/height")),
    ("foot x and reference [m]", ("foot/x", "foot_reference/x")),
    ("joint angles [rad]", ("joint_angle/**",)),
    ("cylinder lengths [m]", ("cylinder_length/**",)),
    ("cylinder velocities [m/s]", ("cylinder_velocity/**",)),
    ("cylinder forces [kN]", ("cylinder_force/**",)),
    ("hip chamber pressures [MPa]", ("pressure/hip_a", "pressure/hip_b")),
    ("knee chamber pressures [MPa]", ("pressure/knee_a", "pressure/knee_b")),
    ("valve commands", ("valve_command/**",)),
    ("supply flows [L/s]", ("supply_flow/**",)),
    ("reward per decision", ("reward/total",)),
    ("reward terms: height, distance", ("reward/height", "reward/distance")),
    ("reward terms: oil, goal", ("reward/flow", "reward/goal")),
)


def default_blueprint(
    prefix: str = "eval",
    system: str = "pogo",
    *,
    eye: tuple[Sequence[float], Sequence[float]] | None = None,
) -> rrb.Blueprint:
    """The layout of an episode recording: its tab ``<prefix>``, on ``sim_time``.

    ``system="pogo"``, tab ``<prefix>``: a 3D view of ``<prefix>/world`` beside a vertical stack
    of time-series views of ``<prefix>/signals``: height; actuator position, velocity and
    acceleration; power and cumulative power; reward.

    ``system="leg"``, tab ``<prefix>``: a 3D view ``leg`` of ``<prefix>/world`` beside a two-column
    grid of the time-series views in :data:`LEG_VIEWS` (foot and planned reference, joint angles,
    cylinder lengths and velocities, chamber pressures, cylinder forces, valve commands, supply
    flows, reward terms). ``eye=(position, look_target)`` (world metres, z up) fixes the 3D
    camera (e.g. :func:`leg_view_eye` of an episode: a side view); ``None`` lets the viewer fit it.

    The blueprint and selection panels start collapsed, the time panel on ``sim_time``, paused
    at the start. The training scalars have a recording of their own (:func:`training_blueprint`).
    """
    prefix = _clean_path(prefix, "prefix")
    if system == "pogo":
        episode = _pogo_tab(prefix)
    elif system == "leg":
        episode = _leg_tab(prefix, eye)
    else:
        raise ValueError(f"system={system!r} must be 'pogo' or 'leg'")
    # Side panels collapsed (the top-right buttons open them): the views get the width.
    return rrb.Blueprint(episode, rrb.BlueprintPanel(state="collapsed"),
                         rrb.SelectionPanel(state="collapsed"),
                         rrb.TimePanel(state="expanded", timeline=SIM_TIMELINE,
                                       play_state="paused"))


def training_blueprint(total_frames: int) -> rrb.Blueprint:
    """The layout of a training recording: the views of :data:`TRAINING_VIEWS` (``/train``),
    one unit each, on the ``step`` timeline (environment frames), each showing frames 0 to
    ``total_frames``: the whole run in view (a view's own range otherwise follows the time
    cursor). The time panel follows the data, so the cursor opens at the last evaluation and
    each view's y range fits every value up to it (paused at the start, it fitted only the
    first few)."""
    whole_run = rrb.TimeAxis(
        link=rrb.components.LinkAxis.Independent,
        view_range=rrb.TimeRange(start=rrb.TimeRangeBoundary.absolute(seq=0),
                                 end=rrb.TimeRangeBoundary.absolute(seq=max(1, total_frames))))
    training = rrb.Grid(
        *(rrb.TimeSeriesView(name=name, origin="/train", contents=[f"$origin/{k}" for k in keys],
                             plot_legend=_legend(len(keys)), axis_x=whole_run)
          for name, keys in TRAINING_VIEWS),
        grid_columns=2,
        name="training",
    )
    return rrb.Blueprint(training, rrb.BlueprintPanel(state="collapsed"),
                         rrb.SelectionPanel(state="collapsed"),
                         rrb.TimePanel(state="expanded", timeline=STEP_TIMELINE,
                                       play_state="following"))


def _legend(series: int) -> rrb.PlotLegend:
    """A legend only where a view has several series (the view's name says the one), in the
    top-left corner, where a jump's curves start low."""
    return rrb.PlotLegend(corner=rrb.components.Corner2D.LeftTop, visible=series > 1)


def _pogo_tab(prefix: str) -> rrb.Container:
    signals = f"/{prefix}/signals"
    position, target = POGO_EYE
    eye = rrb.EyeControls3D(position=position, look_target=target, eye_up=(0.0, 0.0, 1.0))
    series = [rrb.TimeSeriesView(name=name, origin=signals, contents=f"$origin/{key}",
                                 plot_legend=_legend(1))
              for name, key in POGO_VIEWS]
    return rrb.Horizontal(
        rrb.Spatial3DView(name="pogo stick", origin=f"/{prefix}/world", eye_controls=eye),
        rrb.Grid(*series, grid_columns=2),
        column_shares=[2, 3],
        name=prefix,
    )


def _leg_tab(prefix: str, eye: tuple[Sequence[float], Sequence[float]] | None) -> rrb.Container:
    signals = f"/{prefix}/signals"
    controls = None
    if eye is not None:
        position, target = (np.asarray(v, dtype=np.float64).reshape(3) for v in eye)
        controls = rrb.EyeControls3D(position=position, look_target=target, eye_up=(0.0, 0.0, 1.0))
    view3d = rrb.Spatial3DView(name="leg", origin=f"/{prefix}/world", eye_controls=controls)
    series = [
        rrb.TimeSeriesView(name=name, origin=signals,
                           contents=[f"$origin/{path}" for path in paths],
                           plot_legend=_legend(len(paths) + any(p.endswith("**") for p in paths)))
        for name, paths in LEG_VIEWS
    ]
    return rrb.Horizontal(view3d, rrb.Grid(*series, grid_columns=2), column_shares=[1, 1],
                          name=prefix)
