"""Hydraulic-leg episodes: geometry, episode arrays, drawing.

:func:`log_leg_episode` draws a hydraulic-leg episode (rig, thigh, shank, foot, both cylinders
coloured by force, obstacles, ground, planned reference and foot path; cylinder, pressure, valve,
flow and reward-term series) on the duration timeline ``sim_time``, from the arrays
:func:`leg_episode_arrays` takes out of a rollout: at the env's decision rate, or at the substep
rate that :mod:`.leg_substeps` samples between decisions.

Geometry comes from the logged hip position and joint angles through
:meth:`LegGeometry.points` (``kinematics.forward_kinematics``); nothing is exaggerated.
Entities (x forward, z up, the leg in the y = 0 plane):

* ``<prefix>/world``: ``ViewCoordinates.RIGHT_HAND_Z_UP`` (static);
  ``<prefix>/world/ground`` (box, top at z = 0, over the episode's x range) and
  ``<prefix>/world/obstacles`` (boxes), static; ``<prefix>/world/target``: the apex target
  height (line) and, for ``[h, d]``, the landing target on the ground (static).
* ``<prefix>/world/leg/rig``: the x carriage (at its fixed height) and the hip assembly
  (boxes), ``<prefix>/world/leg/slider``: the vertical slide between them;
  ``<prefix>/world/leg/thigh`` (hip -> knee) and ``<prefix>/world/leg/shank`` (knee -> foot):
  two-point line strips as thick as the links; ``<prefix>/world/leg/joints``: hip and knee
  points; ``<prefix>/world/leg/foot``: the foot sphere (a point of the foot's radius).
* ``<prefix>/world/leg/hip_cylinder``, ``<prefix>/world/leg/knee_cylinder``: line base ->
  rod eye between the MJCF sites (drawn ``cylinder_offset_y`` in front of the links),
  coloured by the cylinder force: red pushing (extending), blue pulling, grey near zero,
  full colour at supply pressure times the cap area.
* ``<prefix>/world/foot_reference``: the planned foot position, hip + ``reference_position``
  (the quintic's state at that time); ``<prefix>/world/reference_path`` and
  ``<prefix>/world/foot_path``: the planned and the actual foot paths up to that time.
* ``<prefix>/signals/...`` (``rr.Scalars``): ``foot/x``, ``foot/height`` and
  ``foot_reference/x``, ``foot_reference/height`` (x of the foot centre from the start,
  height of the foot's lowest point above the ground), ``joint_angle/{hip,knee}`` (rad),
  ``cylinder_length/{hip,knee}`` (m), ``cylinder_velocity/{hip,knee}`` (m/s),
  ``pressure/{hip,knee}_{a,b}`` (MPa), ``cylinder_force/{hip,knee}`` (kN),
  ``valve_command/{hip,knee}``, ``supply_flow/{hip,knee}`` (L/s),
  ``reward/{height,distance,flow,goal,total}`` (one value per decision, drawn as points
  too, after a NaN at the episode's start); each named and
  coloured as the layout's view names say (hip blue, knee orange; pA red, pB blue; the foot
  orange, its plan green).
* ``<prefix>/plane/...``: the jump in the x-z plane (a 2D view; 2D views point y down, so
  points are ``(x, -z)``): ``grid`` (every 0.1 m, heights labelled), ``ground``,
  ``obstacles``, ``target`` (the apex height, and the landing distance for ``[h, d]``),
  ``reference`` (the planned foot path, whole), ``foot_path`` (the foot's, up to each time),
  ``foot`` (now), ``apex`` and ``landing`` (marked and labelled). Heights are the foot's
  lowest point, x its centre's, as the target and ``foot/height`` measure them.
* ``<prefix>/summary``: ``rr.TextDocument`` (markdown, at the episode's start): apex and
  landing against the target, their errors, the return and hydraulic energy.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import rerun as rr

from hydraulic_hop.recording._util import _as_stream, _clean_path, _sim_time, _to_numpy
from hydraulic_hop.recording.blueprint import BLACK, BLUE, BROWN, GREEN, GREY, ORANGE, PURPLE, RED

#: Per-sample state keys of a leg episode (see :func:`leg_episode_arrays`): name -> columns.
LEG_STATE_KEYS: dict[str, int] = {
    "hip_position": 2,  # world (x, z) of the hip joint, m
    "joint_angles": 2,  # (q1, q2), rad
    "foot_position": 2,  # (x from the start, height of the sphere's lowest point), m
    "reference_position": 2,  # planned foot position relative to the hip, m
    "cylinder_length": 2,  # (hip, knee), m
    "cylinder_velocity": 2,  # m/s, positive extending
    "pressure_a": 2,  # cap-side chamber pressure, Pa
    "pressure_b": 2,  # rod-side chamber pressure, Pa
    "valve_command": 2,  # [-1, 1]
    "supply_flow": 2,  # L/s (decision rate: mean over the last decision period)
}
#: Per-decision keys (one value per step, at ``reward_time``): reward terms and their sum.
# rewards.LEG_REWARD_TERMS and their sum, spelled out: importing rewards.py would pull in torchrl.
LEG_REWARD_KEYS: tuple[str, ...] = ("reward_height", "reward_distance", "reward_flow",
                                    "reward_goal", "reward")
_JOINTS = ("hip", "knee")


@dataclass(frozen=True)
class LegGeometry:
    """The leg's drawing geometry, metres: the same numbers the MJCF of
    ``hydraulic_hop.physics.leg_model`` uses.

    Defaults are those of ``LegTaskConfig()`` (``leg.LegConfig`` links and cylinder mounting,
    the scaled 20/10 mm cylinders at 16 MPa); build it from a task's config with
    :meth:`from_config` so the drawing follows any override. ``obstacles`` are
    ``(x, height, width)`` boxes standing on the ground (z = 0) at world x.
    """

    thigh_length: float = 0.35
    shank_length: float = 0.35
    thigh_radius: float = 0.025
    shank_radius: float = 0.015
    foot_radius: float = 0.02
    hip_cylinder_a: float = 0.232  # joint -> cylinder base
    hip_cylinder_b: float = 0.036  # joint -> rod eye
    hip_cylinder_phi0: float = math.pi / 2
    hip_cylinder_mount: float = math.pi  # base direction, ccw from +x in the hip body
    knee_cylinder_a: float = 0.232
    knee_cylinder_b: float = 0.036
    knee_cylinder_phi0: float = math.radians(8.0)
    knee_cylinder_mount: float = math.pi / 2  # base direction in the thigh, from the knee
    area_a: float = 0.25 * math.pi * 0.020**2  # cap-side piston area, m^2
    area_b: float = 0.25 * math.pi * (0.020**2 - 0.010**2)  # rod-side annulus, m^2
    supply_pressure: float = 16.0e6  # Pa: the force colour scale is supply_pressure * area_a
    carriage_height: float = 0.5  # world z of the rig's x carriage (drawing)
    obstacles: tuple[tuple[float, float, float], ...] = ()
    # Drawing only.
    cylinder_radius: float = 0.008
    cylinder_offset_y: float = -0.045  # cylinders drawn in front of the links (towards -y)
    hip_half_size: tuple[float, float, float] = (0.05, 0.05, 0.05)
    carriage_half_size: tuple[float, float, float] = (0.08, 0.04, 0.02)

    @classmethod
    def from_config(cls, leg: Any, **overrides: Any) -> LegGeometry:
        """From a ``LegTaskConfig`` (``model``: ``LegConfig``, ``hydraulics``: ``HydraulicConfig``,
        ``obstacles``) or a bare ``LegConfig``."""
        model = getattr(leg, "model", leg)
        values: dict[str, Any] = {}
        for name in ("thigh_length", "shank_length", "thigh_radius", "shank_radius",
                     "foot_radius", "hip_cylinder_a", "hip_cylinder_b", "hip_cylinder_phi0",
                     "hip_cylinder_mount", "knee_cylinder_a", "knee_cylinder_b",
                     "knee_cylinder_phi0", "knee_cylinder_mount"):
            if hasattr(model, name):
                values[name] = float(getattr(model, name))
        if hasattr(model, "stance_hip_height"):
            values["carriage_height"] = float(model.stance_hip_height()) + 0.1  # as in leg_mjcf
        hydraulics = getattr(leg, "hydraulics", None)
        if hydraulics is not None:
            values.update(area_a=float(hydraulics.AA), area_b=float(hydraulics.AB),
                          supply_pressure=float(hydraulics.supply_pressure))
        if getattr(leg, "obstacles", None):
            values["obstacles"] = tuple(tuple(float(v) for v in box) for box in leg.obstacles)
        values.update(overrides)
        return cls(**values)

    def points(self, hip_position: Any, joint_angles: Any) -> dict[str, np.ndarray]:
        """World (x, z) points, each ``(n, 2)``, of ``hip_position`` (n, 2) and ``joint_angles``
        (n, 2).

        Keys: ``hip``, ``knee`` = hip + L1 (sin q1, -cos q1), ``foot`` = hip +
        ``kinematics.forward_kinematics(q1, q2)``, and the four cylinder sites of ``leg_mjcf``:
        ``hip_cylinder_base`` (on the hip body, which does not turn: a (cos m, sin m) from the
        hip), ``hip_cylinder_eye`` (on the thigh: b (cos(m + phi0), sin(m + phi0)) turned by q1),
        ``knee_cylinder_base`` (on the thigh: a (cos m, sin m) from the knee, turned by q1) and
        ``knee_cylinder_eye`` (on the shank: b (cos(m + phi0), sin(m + phi0)) from the knee,
        turned by q1 + q2). A positive angle turns counter-clockwise in (x, z), as in the MJCF
        (hinges about -y).
        """
        from hydraulic_hop.physics.kinematics import forward_kinematics

        hip = np.asarray(hip_position, dtype=np.float64).reshape(-1, 2)
        q = np.asarray(joint_angles, dtype=np.float64).reshape(-1, 2)
        q1, q2 = q[:, 0], q[:, 1]
        l1, l2 = self.thigh_length, self.shank_length

        def turned(angle: np.ndarray, px: float, pz: float) -> np.ndarray:
            c, s = np.cos(angle), np.sin(angle)
            return np.stack([px * c - pz * s, px * s + pz * c], axis=1)

        def polar(radius: float, angle: float) -> tuple[float, float]:
            return radius * math.cos(angle), radius * math.sin(angle)

        knee = hip + l1 * np.stack([np.sin(q1), -np.cos(q1)], axis=1)
        fx, fz = forward_kinematics(q1, q2, l1=l1, l2=l2)
        foot = hip + np.stack([fx, fz], axis=1)
        hip_base = hip + np.array(polar(self.hip_cylinder_a, self.hip_cylinder_mount))
        hx, hz = polar(self.hip_cylinder_b, self.hip_cylinder_mount + self.hip_cylinder_phi0)
        hip_eye = hip + turned(q1, hx, hz)
        kx, kz = polar(self.knee_cylinder_a, self.knee_cylinder_mount)
        knee_base = hip + turned(q1, kx, kz - l1)
        ex, ez = polar(self.knee_cylinder_b, self.knee_cylinder_mount + self.knee_cylinder_phi0)
        knee_eye = knee + turned(q1 + q2, ex, ez)
        return {"hip": hip, "knee": knee, "foot": foot,
                "hip_cylinder_base": hip_base, "hip_cylinder_eye": hip_eye,
                "knee_cylinder_base": knee_base, "knee_cylinder_eye": knee_eye}

    def cylinder_forces(self, pressure_a: Any, pressure_b: Any) -> np.ndarray:
        """Hydraulic forces pA AA - pB AB [N] (positive extending; seal friction left out)."""
        return (np.asarray(pressure_a, dtype=np.float64) * self.area_a
                - np.asarray(pressure_b, dtype=np.float64) * self.area_b)


def leg_episode_arrays(episode: Any, decision_period: float,
                       substeps: Mapping[str, np.ndarray] | None = None) -> dict[str, np.ndarray]:
    """The arrays :func:`log_leg_episode` draws, from a leg rollout tensordict (``run_episode``).

    Without ``substeps``: the states (:data:`LEG_STATE_KEYS`, ``(n + 1, 2)``) are the reset
    observation followed by the ``n`` step observations, at ``time = decision_period * [0, 1,
    ..., n]``: the env's own decision rate (the last step of an episode may really be shorter:
    episodes end at the substep where a rule fires). With ``substeps`` (a
    :meth:`.leg_substeps.LegSubstepRecorder.arrays` of the same episode) the states are its
    samples, at their own times. Either way the reward terms (:data:`LEG_REWARD_KEYS`, ``(n,)``)
    come from the rollout, one per decision, at ``reward_time``.
    """
    n = int(episode.shape[-1])
    nxt = episode["next"]

    def numpy(value: Any) -> np.ndarray:
        return _to_numpy(value).astype(np.float64)

    if substeps is None:
        arrays = {"time": float(decision_period) * np.arange(n + 1, dtype=np.float64)}
        for key, width in LEG_STATE_KEYS.items():
            first = numpy(episode[key][..., 0, :]).reshape(1, width)
            arrays[key] = np.concatenate([first, numpy(nxt[key]).reshape(n, width)])
        arrays["reward_time"] = arrays["time"][1:].copy()
    else:
        decisions = np.asarray(substeps["decision_time"], dtype=np.float64)
        if decisions.shape != (n,):
            raise ValueError(f"substeps hold {decisions.shape[0]} decisions, the rollout {n}: "
                             "record the same episode")
        arrays = {k: np.array(v, dtype=np.float64) for k, v in substeps.items()
                  if k != "decision_time"}
        arrays["reward_time"] = decisions
    for key in LEG_REWARD_KEYS:
        arrays[key] = numpy(nxt[key]).reshape(n)
    return arrays


def leg_view_eye(episodes: Mapping[str, Any] | Sequence[Mapping[str, Any]],
                 geometry: LegGeometry | None = None) -> tuple[np.ndarray, np.ndarray]:
    """A side-view camera ``(position, look_target)`` that frames a leg episode (or a list of
    them: hip, foot, obstacles, ground), for :func:`default_blueprint`'s ``eye``: from -y,
    slightly above, looking +y."""
    geo = LegGeometry() if geometry is None else geometry
    if isinstance(episodes, Mapping):
        episodes = [episodes]
    parts = []
    for episode in episodes:
        data = _validate_leg_episode(episode)
        pts = geo.points(data["hip_position"], data["joint_angles"])
        parts += [pts["hip"], pts["foot"], pts["hip_cylinder_base"], [[pts["hip"][0, 0], 0.0]]]
    if not parts:
        raise ValueError("leg_view_eye needs at least one episode")
    xz = np.concatenate(parts)
    for x, height, width in geo.obstacles:
        xz = np.concatenate([xz, [[x - width / 2, height], [x + width / 2, 0.0]]])
    lo, hi = xz.min(axis=0), xz.max(axis=0)
    center = 0.5 * (lo + hi)
    extent = max(float(hi[0] - lo[0]), float(hi[1] - lo[1]) * 1.6, 1.0)
    distance = 1.1 * extent + 0.4
    target = np.array([center[0], 0.0, center[1]])
    return target + np.array([0.0, -distance, 0.12 * distance]), target


def log_leg_episode(
    rec: rr.RecordingStream,
    episode: Mapping[str, Any],
    *,
    prefix: str = "eval",
    geometry: LegGeometry | None = None,
    target: Sequence[float] = (),
    time_offset: float = 0.0,
    path_period: float = 0.01,
    metrics: Mapping[str, float] | None = None,
) -> None:
    """Draw a hydraulic-leg episode in 3D and plot its signals, on the duration timeline
    ``sim_time``.

    ``episode`` is what :func:`leg_episode_arrays` returns: ``time`` ``(m,)`` seconds and the
    :data:`LEG_STATE_KEYS` arrays ``(m, 2)`` at those times (optionally ``cylinder_force``
    ``(m, 2)`` N; else pA AA - pB AB), ``reward_time`` ``(n,)`` and the :data:`LEG_REWARD_KEYS`
    arrays ``(n,)`` at those times. ``rec`` may be a :class:`RerunLogger`. ``target`` is the
    task's ``[h]`` or ``[h, d]`` (drawn as an apex line and a landing mark); ``time_offset`` (s)
    shifts the episode on ``sim_time`` (to play several back to back); the foot and reference
    paths are redrawn every ``path_period`` seconds (or every sample, if samples are further
    apart). ``metrics`` (the env's ``leg_episode_metrics``: ``apex``, ``landing_x``,
    ``return``, ``hydraulic_energy_j``, ``success``) go into the summary; without them it gives
    the highest sampled foot height and the sum of the rewards, and no landing. A missing key,
    a wrong shape or a non-finite value raises ``ValueError`` naming it.

    The entities it writes are listed in this module's docstring.

    Everything goes out with ``rec.send_columns``, so ``rec``'s time cursor is left untouched.
    """
    rec = _as_stream(rec)
    prefix = _clean_path(prefix, "prefix")
    geo = LegGeometry() if geometry is None else geometry
    data = _validate_leg_episode(episode)
    t = data["time"] + float(time_offset)
    states = [_sim_time(t)]
    world = f"{prefix}/world"
    pts = geo.points(data["hip_position"], data["joint_angles"])
    forces = data.get("cylinder_force")
    if forces is None:
        forces = geo.cylinder_forces(data["pressure_a"], data["pressure_b"])  # (m, 2)
    reference = pts["hip"] + data["reference_position"]

    _log_leg_scene(rec, world, pts, geo, target)
    _log_leg_links(rec, f"{world}/leg", pts, geo, states)
    _log_leg_cylinders(rec, f"{world}/leg", pts, geo, forces, states)
    rows = _path_rows(data["time"], path_period)
    _log_leg_paths(rec, world, reference, pts["foot"], states, rows, t)
    # The rewards, one a decision, also as points; with a NaN (a gap) at the episode's start:
    # their views' x ticks then read as the others' (blueprint.py)
    decisions = [_sim_time(np.concatenate([t[:1], data["reward_time"] + float(time_offset)]))]
    _log_leg_signals(rec, f"{prefix}/signals", _leg_signal_series(
        data, geo, pts["foot"], reference, forces, states, decisions), decisions)
    # the plane: foot centre x, lowest-point height (the target's and foot/height's measure)
    foot = np.stack([pts["foot"][:, 0], data["foot_position"][:, 1]], axis=1)
    plan = np.stack([reference[:, 0], reference[:, 1] - geo.foot_radius], axis=1)
    target = [float(v) for v in target]
    figures = _leg_figures(data, foot, metrics)
    _log_leg_plane(rec, f"{prefix}/plane", foot, plan, geo, target, figures, states,
                   [_sim_time(t[rows])], rows)
    rec.send_columns(f"{prefix}/summary", indexes=[_sim_time(t[:1])],
                     columns=rr.TextDocument.columns(text=[_leg_summary(target, figures)],
                                                     media_type=["text/markdown"]))


def _log_leg_signals(rec, root: str, series, decisions: list) -> None:
    """Each ``(path, label, colour, values, index)`` of ``series`` as a named line under
    ``root``; a per-decision series (``index is decisions``) also as points, after a NaN."""
    for path, label, color, values, index in series:
        entity = f"{root}/{path}"
        rec.log(entity, rr.SeriesLines(names=label, colors=[color]), static=True)
        if index is decisions:
            rec.log(entity, rr.SeriesPoints(names=label, colors=[color], markers=["circle"],
                                            marker_sizes=[3.0]), static=True)
            values = np.concatenate([[np.nan], values])
        rec.send_columns(entity, indexes=index, columns=rr.Scalars.columns(scalars=values))


def _leg_figures(data: dict[str, np.ndarray], foot: np.ndarray,
                 metrics: Mapping[str, float] | None) -> dict[str, Any]:
    """Apex (m, and where: its sample's foot x), landing distance (m from the start; None if
    unknown), return, hydraulic energy, success: the env's (``metrics``) where given."""
    m = dict(metrics or {})
    k = int(np.argmax(foot[:, 1]))
    x0 = float(foot[0, 0])
    landing = m.get("landing_x")
    landed = landing is not None and float(landing) != 0.0  # 0: the env saw no landing
    return {
        "apex": float(m.get("apex", foot[k, 1])),
        "apex_x": float(foot[k, 0]),
        "sampled": "apex" not in m,
        "start_x": x0,
        "landing": float(landing) if landed else None,
        "landing_known": landing is not None,
        "return": float(m.get("return", data["reward"].sum())),
        "energy": None if "hydraulic_energy_j" not in m else float(m["hydraulic_energy_j"]),
        "success": None if "success" not in m else bool(m["success"]),
        "duration": float(data["time"][-1] - data["time"][0]),
    }


def _leg_summary(target: Sequence[float], f: dict[str, Any]) -> str:
    """The jump against its target, as a markdown table and a line of figures."""
    def row(what: str, goal: float | None, reached: float | None) -> str:
        if reached is None:
            seen = "no landing" if f["landing_known"] else "not given"
            return f"| {what} | {'—' if goal is None else f'{goal:.2f} m'} | {seen} | |"
        if goal is None:
            return f"| {what} | — | {reached:.3f} m | |"
        return (f"| {what} | {goal:.2f} m | {reached:.3f} m | "
                f"**{1e3 * (reached - goal):+.0f} mm** |")

    lines = ["| | target | reached | error |", "|:--|--:|--:|--:|",
             row("apex height" + (" (highest sample)" if f["sampled"] else ""),
                 target[0] if target else None, f["apex"])]
    if len(target) > 1 or f["landing"] is not None:
        lines.append(row("landing distance", target[1] if len(target) > 1 else None,
                         f["landing"]))
    extra = [f"return {f['return']:.3f}", f"{f['duration']:.2f} s"]
    if f["energy"] is not None:
        extra.append(f"hydraulic energy {f['energy']:.0f} J")
    if f["success"] is not None:
        extra.append("success" if f["success"] else "no success")
    return "\n".join(lines) + "\n\n" + " · ".join(extra) + "\n"


def _plane(xz: np.ndarray) -> np.ndarray:
    """2D view points of (x, z) points: y points down in a 2D view."""
    xz = np.asarray(xz, dtype=np.float64).reshape(-1, 2)
    return np.stack([xz[:, 0], -xz[:, 1]], axis=1)


def _log_leg_plane(rec: rr.RecordingStream, plane: str, foot: np.ndarray, plan: np.ndarray,
                   geo: LegGeometry, target: Sequence[float], f: dict[str, Any],
                   states: list[Any], path_times: list[Any], rows: np.ndarray) -> None:
    """The jump in the x-z plane (see :func:`log_leg_episode`)."""
    x0 = f["start_x"]
    xs = [foot[:, 0], plan[:, 0], [x + s * w / 2 for x, _, w in geo.obstacles for s in (-1, 1)]]
    if len(target) > 1:
        xs.append([x0 + target[1]])
    xs = np.concatenate([np.asarray(v, dtype=np.float64).ravel() for v in xs])
    x_lo = 0.1 * math.floor(10 * (float(xs.min()) - 0.15))
    x_hi = 0.1 * math.ceil(10 * (float(xs.max()) + 0.15))
    top = max([float(foot[:, 1].max()), float(plan[:, 1].max()), *target[:1],
               *(h for _, h, _ in geo.obstacles)])
    z_hi = 0.1 * math.ceil(10 * top + 1.0)
    heights = np.arange(0.0, z_hi + 1e-9, 0.1)
    xs_grid = np.arange(x_lo, x_hi + 1e-9, 0.1)
    grid = [[[x_lo, -z], [x_hi, -z]] for z in heights[1:]]
    grid += [[[x, 0.0], [x, -z_hi]] for x in xs_grid]
    rec.log(f"{plane}/grid", rr.LineStrips2D(grid, radii=0.0015, colors=[[215, 215, 215]]),
            static=True)
    # heights labelled in a margin left of the grid (a label hangs below its point), which an
    # invisible point keeps in the view's fitted bounds
    rec.log(f"{plane}/grid/heights", rr.Points2D(
        [[x_lo - 0.09, -z - 0.015] for z in heights[1:]], radii=0.001, colors=[list(GREY)],
        labels=[f"{z:.1f} m" for z in heights[1:]]), static=True)
    rec.log(f"{plane}/grid/margin", rr.Points2D([[x_lo - 0.18, 0.0]], radii=0.001,
                                                colors=[[0, 0, 0, 0]]), static=True)
    # the ground: a band 6 cm deep under z = 0 (room for the labels of what is on it)
    rec.log(f"{plane}/ground", rr.LineStrips2D([[[x_lo, 0.03], [x_hi, 0.03]]], radii=0.03,
                                               colors=[[150, 150, 150]]), static=True)
    if geo.obstacles:
        rec.log(f"{plane}/obstacles", rr.Boxes2D(
            mins=[[x - w / 2, -h] for x, h, w in geo.obstacles],
            sizes=[[w, h] for _, h, w in geo.obstacles], radii=0.005,
            colors=[[205, 130, 50]], labels=[f"box {h:.2f} m" for _, h, _ in geo.obstacles]),
            static=True)
    if target:
        strips = [[[x_lo, -target[0]], [x_hi, -target[0]]]]
        where = [[x_hi - 0.25, -target[0] - 0.075]]  # labels above the line's right end
        labels = [f"apex target {target[0]:.2f} m"]
        if len(target) > 1:
            xd = x0 + target[1]
            strips.append([[xd, 0.06], [xd, -0.08]])
            where.append([xd, 0.12])
            labels.append(f"landing target {target[1]:.2f} m")
        rec.log(f"{plane}/target", rr.LineStrips2D(strips, radii=0.004, colors=[list(GREEN)]),
                static=True)
        rec.log(f"{plane}/target/labels", rr.Points2D(where, radii=0.001, colors=[list(GREEN)],
                                                      labels=labels), static=True)
    rec.log(f"{plane}/reference", rr.LineStrips2D([_plane(plan)], radii=0.003,
                                                  colors=[list(GREEN)]), static=True)
    path = _plane(foot)
    # the whole path, faint; the bold one grows with the time cursor
    rec.log(f"{plane}/foot_path/whole", rr.LineStrips2D([path], radii=0.002,
                                                        colors=[[255, 200, 150]]), static=True)
    rec.log(f"{plane}/foot_path", rr.LineStrips2D.from_fields(radii=[0.005],
                                                              colors=[list(ORANGE)]),
            static=True)
    rec.send_columns(f"{plane}/foot_path", indexes=path_times, columns=rr.LineStrips2D.columns(
        strips=[path[rows[: k + 1]] for k in range(rows.size)]))
    rec.log(f"{plane}/foot", rr.Points2D.from_fields(radii=[geo.foot_radius / 2],
                                                     colors=[list(BLACK)]), static=True)
    rec.send_columns(f"{plane}/foot", indexes=states, columns=rr.Points2D.columns(
        positions=path))
    rec.log(f"{plane}/apex", rr.Points2D([[f["apex_x"], -f["apex"]]], radii=0.012,
                                         colors=[list(RED)],
                                         labels=[f"apex {f['apex']:.3f} m"]), static=True)
    if f["landing"] is not None:
        rec.log(f"{plane}/landing", rr.Points2D([[x0 + f["landing"], 0.0]], radii=0.012,
                                                colors=[list(RED)],
                                                labels=[f"landing {f['landing']:.3f} m"]),
                static=True)


def _xyz(xz: np.ndarray, y: float = 0.0) -> np.ndarray:
    """World (x, y, z) of (x, z) points in the plane at ``y``."""
    return np.stack([xz[:, 0], np.full(xz.shape[0], y), xz[:, 1]], axis=1)


def _log_leg_scene(rec: rr.RecordingStream, world: str, pts: dict[str, np.ndarray],
                   geo: LegGeometry, target: Sequence[float]) -> None:
    """The static scene: the view coordinates, the ground over the episode's x range, the
    obstacles and the target (an apex line; for ``[h, d]`` also a landing mark)."""
    rec.log(world, rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    xs = np.concatenate([pts["foot"][:, 0], pts["hip_cylinder_base"][:, 0],
                         [x + s * w / 2 for x, _, w in geo.obstacles for s in (-1, 1)]])
    x_lo, x_hi = float(xs.min()) - 0.4, float(xs.max()) + 0.4
    rec.log(f"{world}/ground", rr.Boxes3D(
        centers=[[(x_lo + x_hi) / 2, 0.0, -0.005]], sizes=[[x_hi - x_lo, 0.6, 0.01]],
        colors=[[110, 110, 110]], fill_mode="solid"), static=True)
    if geo.obstacles:
        rec.log(f"{world}/obstacles", rr.Boxes3D(
            centers=[[x, 0.0, h / 2] for x, h, _ in geo.obstacles],
            sizes=[[w, 0.6, h] for _, h, w in geo.obstacles],
            colors=[[205, 130, 50]], fill_mode="solid"), static=True)
    target = [float(v) for v in target]
    if target:
        x0 = float(pts["foot"][0, 0])
        strips = [[[x0 - 0.3, 0.0, target[0]], [x0 + 0.3, 0.0, target[0]]]]
        labels = [f"apex target {target[0]:.2f} m"]
        if len(target) > 1:
            xd = x0 + target[1]
            strips.append([[xd, -0.15, 0.002], [xd, 0.15, 0.002]])
            labels.append(f"landing target {target[1]:.2f} m")
        rec.log(f"{world}/target", rr.LineStrips3D(strips, radii=0.004, colors=[[40, 170, 70]],
                                                   labels=labels), static=True)


def _log_leg_links(rec: rr.RecordingStream, leg: str, pts: dict[str, np.ndarray],
                   geo: LegGeometry, states: list[Any]) -> None:
    """The rig (carriage and hip boxes, the slide between them), thigh, shank, joints and foot."""
    hip, knee, foot = pts["hip"], pts["knee"], pts["foot"]
    n = hip.shape[0]
    carriage = np.stack([hip[:, 0], np.full(n, geo.carriage_height)], axis=1)
    rec.log(f"{leg}/rig", rr.Boxes3D.from_fields(
        half_sizes=[geo.carriage_half_size, geo.hip_half_size],
        colors=[[150, 150, 165], [75, 75, 130]], fill_mode="solid"), static=True)
    rec.send_columns(f"{leg}/rig", indexes=states, columns=rr.Boxes3D.columns(
        centers=np.stack([_xyz(carriage), _xyz(hip)], axis=1).reshape(2 * n, 3)).partition(
        np.full(n, 2)))
    rec.log(f"{leg}/slider", rr.LineStrips3D.from_fields(radii=[0.006],
                                                         colors=[[150, 150, 165]]),
            static=True)
    rec.send_columns(f"{leg}/slider", indexes=states, columns=rr.LineStrips3D.columns(
        strips=np.stack([_xyz(carriage), _xyz(hip)], axis=1)))
    for name, a, b, radius, color in (("thigh", hip, knee, geo.thigh_radius, [150, 155, 180]),
                                      ("shank", knee, foot, geo.shank_radius, [120, 125, 150])):
        rec.log(f"{leg}/{name}", rr.LineStrips3D.from_fields(radii=[radius], colors=[color]),
                static=True)
        rec.send_columns(f"{leg}/{name}", indexes=states, columns=rr.LineStrips3D.columns(
            strips=np.stack([_xyz(a), _xyz(b)], axis=1)))
    rec.log(f"{leg}/joints", rr.Points3D.from_fields(radii=[0.012], colors=[[40, 40, 40]]),
            static=True)
    rec.send_columns(f"{leg}/joints", indexes=states, columns=rr.Points3D.columns(
        positions=np.stack([_xyz(hip, -0.03), _xyz(knee, -0.03)], axis=1).reshape(2 * n, 3)
    ).partition(np.full(n, 2)))
    rec.log(f"{leg}/foot", rr.Points3D.from_fields(radii=[geo.foot_radius],
                                                   colors=[[25, 25, 25]]), static=True)
    rec.send_columns(f"{leg}/foot", indexes=states,
                     columns=rr.Points3D.columns(positions=_xyz(foot)))


def _log_leg_cylinders(rec: rr.RecordingStream, leg: str, pts: dict[str, np.ndarray],
                       geo: LegGeometry, forces: np.ndarray, states: list[Any]) -> None:
    """Both cylinders, base -> rod eye in front of the links, coloured by their force (m, 2)."""
    scale = geo.supply_pressure * geo.area_a
    for j, joint in enumerate(_JOINTS):
        entity = f"{leg}/{joint}_cylinder"
        base = _xyz(pts[f"{joint}_cylinder_base"], geo.cylinder_offset_y)
        eye = _xyz(pts[f"{joint}_cylinder_eye"], geo.cylinder_offset_y)
        rec.log(entity, rr.LineStrips3D.from_fields(radii=[geo.cylinder_radius]), static=True)
        rec.send_columns(entity, indexes=states, columns=rr.LineStrips3D.columns(
            strips=np.stack([base, eye], axis=1), colors=force_colors(forces[:, j], scale)))


def _log_leg_paths(rec: rr.RecordingStream, world: str, reference: np.ndarray, foot: np.ndarray,
                   states: list[Any], rows: np.ndarray, t: np.ndarray) -> None:
    """The planned foot position, and the planned and actual foot paths up to each time,
    redrawn at the sample ``rows`` (``t``: the samples' times on ``sim_time``)."""
    rec.log(f"{world}/foot_reference", rr.Points3D.from_fields(radii=[0.012],
                                                               colors=[[40, 170, 70]]), static=True)
    rec.send_columns(f"{world}/foot_reference", indexes=states,
                     columns=rr.Points3D.columns(positions=_xyz(reference, -0.01)))
    path_times = [_sim_time(t[rows])]
    for name, path, color in (("reference_path", reference, [40, 170, 70]),
                              ("foot_path", foot, [230, 150, 30])):
        points = _xyz(path, -0.01)[rows]
        rec.log(f"{world}/{name}", rr.LineStrips3D.from_fields(radii=[0.004], colors=[color]),
                static=True)
        rec.send_columns(f"{world}/{name}", indexes=path_times, columns=rr.LineStrips3D.columns(
            strips=[points[: k + 1] for k in range(rows.size)]))


def _leg_signal_series(data: dict[str, np.ndarray], geo: LegGeometry, foot: np.ndarray,
                       reference: np.ndarray, forces: np.ndarray, states: list[Any],
                       decisions: list[Any]
                       ) -> list[tuple[str, str, tuple[int, int, int], np.ndarray, list[Any]]]:
    """The plotted signals: ``(path under signals/, series name, colour, values, time index)``
    each."""
    x0 = float(foot[0, 0]) - float(data["foot_position"][0, 0])  # the env's start x
    reference_height = reference[:, 1] - geo.foot_radius
    series: list[tuple[str, str, tuple[int, int, int], np.ndarray, list[Any]]] = [
        ("foot/x", "foot x [m]", ORANGE, data["foot_position"][:, 0], states),
        ("foot/height", "foot height [m]", ORANGE, data["foot_position"][:, 1], states),
        ("foot_reference/x", "planned x [m]", GREEN, reference[:, 0] - x0, states),
        ("foot_reference/height", "planned height [m]", GREEN, reference_height, states),
    ]
    for j, (joint, color) in enumerate(zip(_JOINTS, (BLUE, ORANGE))):
        series += [
            (f"joint_angle/{joint}", f"{joint} angle [rad]", color, data["joint_angles"][:, j],
             states),
            (f"cylinder_length/{joint}", f"{joint} length [m]", color,
             data["cylinder_length"][:, j], states),
            (f"cylinder_velocity/{joint}", f"{joint} velocity [m/s]", color,
             data["cylinder_velocity"][:, j], states),
            (f"pressure/{joint}_a", f"{joint} pA, cap side [MPa]", RED,
             data["pressure_a"][:, j] / 1e6, states),
            (f"pressure/{joint}_b", f"{joint} pB, rod side [MPa]", BLUE,
             data["pressure_b"][:, j] / 1e6, states),
            (f"cylinder_force/{joint}", f"{joint} force [kN]", color, forces[:, j] / 1e3,
             states),
            (f"valve_command/{joint}", f"{joint} valve", color, data["valve_command"][:, j],
             states),
            (f"supply_flow/{joint}", f"{joint} supply flow [L/s]", color,
             data["supply_flow"][:, j], states),
        ]
    colors = {"reward_height": BLUE, "reward_distance": ORANGE, "reward_flow": PURPLE,
              "reward_goal": BROWN, "reward": BLACK}
    for key in LEG_REWARD_KEYS:
        name = "total" if key == "reward" else key.removeprefix("reward_")
        series.append((f"reward/{name}", f"reward {name}", colors[key], data[key], decisions))
    return series


def force_colors(force: Any, scale: float) -> np.ndarray:
    """RGB ``uint8`` per force: grey at 0, red towards +scale (pushing), blue towards -scale."""
    f = np.clip(np.asarray(force, dtype=np.float64) / float(scale), -1.0, 1.0)[:, None]
    grey = np.array([170.0, 170.0, 170.0])
    red = np.array([220.0, 30.0, 30.0])
    blue = np.array([30.0, 80.0, 220.0])
    mix = np.where(f >= 0, grey + f * (red - grey), grey - f * (blue - grey))
    return np.rint(mix).astype(np.uint8)


def _path_rows(time: np.ndarray, period: float) -> np.ndarray:
    """Indices of the samples at which the paths are redrawn: about every ``period`` s, and the
    last."""
    if time.size < 2:
        return np.arange(time.size)
    step = max(1, int(round(period / max(float(np.median(np.diff(time))), 1e-12))))
    rows = np.arange(0, time.size, step)
    return rows if rows[-1] == time.size - 1 else np.append(rows, time.size - 1)


def _validate_leg_episode(episode: Mapping[str, Any]) -> dict[str, np.ndarray]:
    if not isinstance(episode, Mapping):
        raise ValueError(f"episode must be a mapping of arrays, got {type(episode).__name__}")
    needed = ("time", *LEG_STATE_KEYS, "reward_time", *LEG_REWARD_KEYS)
    optional = ("cylinder_force",)
    data: dict[str, np.ndarray] = {}
    for key in (*needed, *optional):
        if key not in episode:
            if key in optional:
                continue
            raise ValueError(f"episode is missing key {key!r} (needs {list(needed)})")
        try:
            arr = _to_numpy(episode[key]).astype(np.float64)
        except (TypeError, ValueError) as err:
            raise ValueError(f"episode[{key!r}] is not numeric: {err}") from err
        if not np.all(np.isfinite(arr)):
            raise ValueError(f"episode[{key!r}] has non-finite values")
        data[key] = arr
    for key in ("time", "reward_time"):
        if data[key].ndim != 1:
            raise ValueError(f"episode[{key!r}] must be 1-D, got shape {data[key].shape}")
    m, n = data["time"].shape[0], data["reward_time"].shape[0]
    if m < 1:
        raise ValueError("episode['time'] is empty")
    for key in (*LEG_STATE_KEYS, *(k for k in optional if k in data)):
        if data[key].shape != (m, 2):
            raise ValueError(f"episode[{key!r}] has shape {data[key].shape}, expected ({m}, 2)"
                             " (one row per entry of episode['time'])")
    for key in LEG_REWARD_KEYS:
        if data[key].shape != (n,):
            raise ValueError(f"episode[{key!r}] has shape {data[key].shape}, expected ({n},)"
                             " (one value per entry of episode['reward_time'])")
    return data
