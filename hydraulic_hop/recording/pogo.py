"""Pogo-stick episodes: :func:`log_pogo_episode` and its :class:`PogoGeometry`.

:func:`log_pogo_episode` draws an episode under ``<prefix>/world/...`` (3D) and plots its signals
under ``<prefix>/signals/...``, all on the duration timeline ``sim_time``. Everything is sent
with ``send_columns``: the stream's own time cursor (``set_time``) is neither used nor changed,
so the ``step`` a training loop left set is not stamped on the episode and ``sim_time`` does not
leak into later training scalars.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import rerun as rr

from hydraulic_hop.recording._util import _as_stream, _clean_path, _sim_time, _to_numpy

#: Keys ``log_pogo_episode`` requires, in the order they are checked (``time`` first). Extra
#: keys (the env's ``cumulative_power``, a sum of per-step powers) are ignored.
EPISODE_KEYS: tuple[str, ...] = (
    "time",
    "height",
    "actuator_position",
    "actuator_velocity",
    "actuator_acceleration",
    "power",
    "reward",
)
#: Signals plotted under ``<prefix>/signals/<key>``, with the unit shown in the series name:
#: the episode's keys and ``energy``, the integral of ``power`` (:func:`pogo_energy`).
SIGNAL_UNITS: dict[str, str] = {
    "height": "m",
    "actuator_position": "m",
    "actuator_velocity": "m/s",
    "actuator_acceleration": "m/s²",
    "power": "W",
    "energy": "J",
    "reward": "",
}


def pogo_energy(time: Any, power: Any) -> np.ndarray:
    """The actuator energy [J] up to each sample: ``cumsum(power * dt)``.

    Each sample's ``power`` is the mean power of the control step that ends at its ``time``
    (the pogo env's ``power``), so ``dt`` is the time since the sample before; the first
    sample's step is as long as the second's (or ``time[0]`` for a single sample). The last
    value is the episode's energy, the env's ``cumulative_power`` times its control timestep.
    """
    t = np.asarray(time, dtype=np.float64).reshape(-1)
    p = np.asarray(power, dtype=np.float64).reshape(-1)
    first = t[1] - t[0] if t.size > 1 else t[0]
    return np.cumsum(p * np.diff(t, prepend=t[0] - first))


@dataclass(frozen=True)
class PogoGeometry:
    """Drawing sizes of the pogo stick, metres. Positions come from the episode, not from here.

    The model treats rod and actuator as point masses; only ``stroke`` enters the dynamics.
    ``from_config`` takes ``rod_length`` and ``stroke`` from a ``PogoConfig``-like object.
    """

    rod_length: float = 0.5
    rod_radius: float = 0.008
    mass_radius: float = 0.03  # half-width (x and y) of the actuator box
    mass_height: float = 0.04  # full height (z) of the actuator box
    spring_free_length: float = 0.1  # distance from the foot to the ground at height 0
    spring_radius: float = 0.015
    spring_coils: int = 8
    stroke: float = 0.025  # actuator travel; mid-stroke at the rod's middle
    ground_size: float = 0.4  # square side of the ground box
    ground_thickness: float = 0.01

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f"PogoGeometry.{f.name}={value!r} must be a positive number")
        if 2 * self.rod_radius >= self.rod_length:
            raise ValueError("PogoGeometry.rod_radius must be less than half of rod_length")

    @classmethod
    def from_config(cls, pogo: Any, **overrides: Any) -> PogoGeometry:
        """Geometry with ``rod_length`` and ``stroke`` read from ``pogo`` (e.g. ``PogoConfig``)."""
        values = {k: getattr(pogo, k) for k in ("rod_length", "stroke") if hasattr(pogo, k)}
        values.update(overrides)
        return cls(**values)


def log_pogo_episode(
    rec: rr.RecordingStream,
    episode: Mapping[str, Any],
    *,
    prefix: str = "eval",
    geometry: PogoGeometry | None = None,
    metrics: Mapping[str, float] | None = None,
) -> None:
    """Draw a pogo-stick episode in 3D and plot its signals, on the duration timeline ``sim_time``.

    ``episode`` maps each of :data:`EPISODE_KEYS` to a 1-D array, all of one length: ``time`` (s,
    the end of each control step), ``height`` (foot height x, m; negative = spring compressed),
    ``actuator_position`` (m from mid-stroke), ``actuator_velocity``, ``actuator_acceleration``,
    ``power`` (W, the step's mean), ``reward``. Extra keys are ignored. ``metrics`` (the env's
    ``pogo_episode_metrics``: ``apex``, ``return``) go into the summary; without them it
    gives the highest sampled foot height and the sum of the rewards. ``rec`` may also be a
    :class:`RerunLogger` (its ``experiment`` is used). A missing key, a non-numeric,
    non-1-D, non-finite or empty array, or a length that differs from ``time``'s raises
    ``ValueError`` naming the key.

    Entities (z up, metres, true geometry: nothing exaggerated):

    * ``<prefix>/world``: ``ViewCoordinates.RIGHT_HAND_Z_UP`` (static).
    * ``<prefix>/world/ground``: static box whose top face is the ground, at
      ``z = -spring_free_length`` (the spring just touches it when ``height == 0``).
    * ``<prefix>/world/pogo/rod``: capsule spanning ``z = height`` (foot) to
      ``height + rod_length``.
    * ``<prefix>/world/pogo/actuator``: box centred at the rod middle + ``actuator_position``.
    * ``<prefix>/world/pogo/stroke``: two ticks on the rod at mid-stroke +- ``stroke / 2``.
    * ``<prefix>/world/pogo/spring``: zigzag under the foot, drawn in every step. In flight
      (``height > 0``) it hangs at its free length below the foot (grey); in contact
      (``height <= 0``) it spans ground to foot, length ``free_length + height`` (orange).
    * ``<prefix>/world/ruler``: a millimetre ruler beside the foot, labelled every 10 mm, and
      the episode's apex (``<prefix>/world/ruler/apex``), static.
    * ``<prefix>/signals/<key>`` for the six non-time keys and ``energy`` (J, the running
      integral of the power: :func:`pogo_energy`): ``rr.Scalars``, one row per step.
    * ``<prefix>/summary``: ``rr.TextDocument`` (markdown): apex, energy, return, duration, at
      the episode's first time.

    All rows go out with ``rec.send_columns`` (one chunk per entity; shapes, sizes and colours that
    do not change are logged static), so ``rec``'s time cursor is left untouched. Times are
    rounded to whole nanoseconds. Logging two episodes under one prefix overlays them on
    ``sim_time``: give each its own prefix (and a matching :func:`default_blueprint`).
    """
    rec = _as_stream(rec)
    prefix = _clean_path(prefix, "prefix")
    geo = PogoGeometry() if geometry is None else geometry
    data = _validate_episode(episode)
    times = [_sim_time(data["time"])]
    world = f"{prefix}/world"
    height = data["height"]

    _log_scene(rec, world, geo)
    _log_rod_and_actuator(rec, f"{world}/pogo", height, data["actuator_position"], geo, times)
    _log_stroke_ticks(rec, f"{world}/pogo/stroke", height, geo, times)
    _log_spring(rec, f"{world}/pogo/spring", height, geo, times)
    apex = float(metrics["apex"]) if metrics is not None and "apex" in metrics else float(
        height.max())
    _log_ruler(rec, f"{world}/ruler", apex, geo)
    data["energy"] = pogo_energy(data["time"], data["power"])
    for key, unit in SIGNAL_UNITS.items():
        path = f"{prefix}/signals/{key}"
        label = key.replace("_", " ") + (f" [{unit}]" if unit else "")
        rec.log(path, rr.SeriesLines(names=label), static=True)
        rec.send_columns(path, indexes=times, columns=rr.Scalars.columns(scalars=data[key]))
    rec.send_columns(f"{prefix}/summary", indexes=[_sim_time(data["time"][:1])],
                     columns=rr.TextDocument.columns(text=[_pogo_summary(data, metrics)],
                                                     media_type=["text/markdown"]))


def _pogo_summary(data: dict[str, np.ndarray], metrics: Mapping[str, float] | None) -> str:
    """The episode's figures in markdown: a heading line, then where they come from."""
    if metrics is not None and "apex" in metrics:
        apex, how = float(metrics["apex"]), "measured every physics substep"
    else:
        apex, how = float(data["height"].max()), "the highest sample"
    ret = float(metrics["return"]) if metrics is not None and "return" in metrics else float(
        data["reward"].sum())
    t = data["time"]
    duration = float(t[-1] - t[0]) + (float(t[1] - t[0]) if t.size > 1 else float(t[0]))
    return (f"### apex {1e3 * apex:.1f} mm · actuator energy {float(data['energy'][-1]):.3f} J"
            f"\n\nreturn {ret:.3f} in {t.size} steps ({duration:.2f} s); apex {how}; "
            "energy: the actuator's power integrated over time\n")


def _log_scene(rec: rr.RecordingStream, world: str, geo: PogoGeometry) -> None:
    """The view coordinates and the ground, whose top face is at ``z = -spring_free_length``."""
    rec.log(world, rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    rec.log(
        f"{world}/ground",
        rr.Boxes3D(
            centers=[[0.0, 0.0, -geo.spring_free_length - geo.ground_thickness / 2]],
            sizes=[[geo.ground_size, geo.ground_size, geo.ground_thickness]],
            colors=[[110, 110, 110]],
            fill_mode="solid",
        ),
        static=True,
    )


def _log_rod_and_actuator(rec: rr.RecordingStream, pogo: str, height: np.ndarray,
                          actuator_position: np.ndarray, geo: PogoGeometry,
                          times: list[Any]) -> None:
    """The rod from the foot up and the actuator box at its middle + ``actuator_position``."""
    zeros = np.zeros(height.shape[0])
    # Rod: a capsule's length is between its cap centres, so it starts one radius above the foot.
    rod = f"{pogo}/rod"
    rec.log(
        rod,
        rr.Capsules3D.from_fields(
            lengths=[geo.rod_length - 2 * geo.rod_radius],
            radii=[geo.rod_radius],
            colors=[[70, 130, 200]],
        ),
        static=True,
    )
    rec.send_columns(
        rod,
        indexes=times,
        columns=rr.Capsules3D.columns(
            translations=np.stack([zeros, zeros, height + geo.rod_radius], axis=1)
        ),
    )

    mid = height + geo.rod_length / 2
    actuator = f"{pogo}/actuator"
    rec.log(
        actuator,
        rr.Boxes3D.from_fields(
            half_sizes=[[geo.mass_radius, geo.mass_radius, geo.mass_height / 2]],
            colors=[[200, 60, 60]],
            fill_mode="solid",
        ),
        static=True,
    )
    rec.send_columns(
        actuator,
        indexes=times,
        columns=rr.Boxes3D.columns(
            centers=np.stack([zeros, zeros, mid + actuator_position], axis=1)
        ),
    )


def _log_stroke_ticks(rec: rr.RecordingStream, stroke: str, height: np.ndarray,
                      geo: PogoGeometry, times: list[Any]) -> None:
    """Stroke limits: two horizontal ticks through the rod at mid-stroke +- ``stroke / 2``,
    moving with it."""
    n = height.shape[0]
    zeros = np.zeros(n)
    mid = height + geo.rod_length / 2
    tick = 1.5 * geo.mass_radius
    rec.log(stroke, rr.LineStrips3D.from_fields(radii=[0.001], colors=[[40, 40, 40]]), static=True)
    ticks = np.empty((n, 2, 2, 3))
    for j, sign in enumerate((-1.0, 1.0)):
        z = mid + sign * geo.stroke / 2
        ticks[:, j, 0] = np.stack([zeros - tick, zeros, z], axis=1)
        ticks[:, j, 1] = np.stack([zeros + tick, zeros, z], axis=1)
    rec.send_columns(
        stroke,
        indexes=times,
        columns=rr.LineStrips3D.columns(strips=ticks.reshape(2 * n, 2, 3)).partition(np.full(n, 2)),
    )


def _log_spring(rec: rr.RecordingStream, spring: str, height: np.ndarray, geo: PogoGeometry,
                times: list[Any]) -> None:
    """The spring under the foot: bottom on the ground in contact (orange), hanging at its free
    length in flight (grey)."""
    contact = height <= 0.0
    bottom = np.where(contact, -geo.spring_free_length, height - geo.spring_free_length)
    strips = _zigzag(bottom, height, geo.spring_radius, geo.spring_coils)
    rec.log(spring, rr.LineStrips3D.from_fields(radii=[0.0015]), static=True)
    colors = np.where(contact[:, None], [[240, 140, 20]], [[150, 150, 150]]).astype(np.uint8)
    rec.send_columns(
        spring,
        indexes=times,
        columns=rr.LineStrips3D.columns(strips=strips, colors=colors),
    )


def _validate_episode(episode: Mapping[str, Any]) -> dict[str, np.ndarray]:
    if not isinstance(episode, Mapping):
        raise ValueError(f"episode must be a mapping of arrays, got {type(episode).__name__}")
    data: dict[str, np.ndarray] = {}
    for key in EPISODE_KEYS:
        if key not in episode:
            raise ValueError(f"episode is missing key {key!r} (needs {list(EPISODE_KEYS)})")
        try:
            arr = _to_numpy(episode[key]).astype(np.float64)
        except (TypeError, ValueError) as err:
            raise ValueError(f"episode[{key!r}] is not numeric: {err}") from err
        if arr.ndim != 1:
            raise ValueError(f"episode[{key!r}] must be 1-D, got shape {arr.shape}")
        if not np.all(np.isfinite(arr)):
            raise ValueError(f"episode[{key!r}] has non-finite values")
        data[key] = arr
    n = data["time"].shape[0]
    if n == 0:
        raise ValueError("episode['time'] is empty")
    for key in EPISODE_KEYS[1:]:
        if data[key].shape[0] != n:
            raise ValueError(
                f"episode[{key!r}] has length {data[key].shape[0]}, but episode['time'] has {n}"
            )
    return data


def _zigzag(bottom: np.ndarray, top: np.ndarray, radius: float, coils: int) -> np.ndarray:
    """``(n, 2 * coils + 2, 3)`` zigzag strips on the z axis from ``bottom`` to ``top``."""
    # Axis end points, then 2 * coils apexes alternating +-radius in x at the segment middles.
    frac = np.concatenate([[0.0], (np.arange(2 * coils) + 0.5) / (2 * coils), [1.0]])
    x = np.concatenate([[0.0], np.tile([radius, -radius], coils), [0.0]])
    pts = np.zeros((bottom.shape[0], frac.shape[0], 3))
    pts[:, :, 0] = x
    pts[:, :, 2] = bottom[:, None] + (top - bottom)[:, None] * frac
    return pts


def _log_ruler(rec: rr.RecordingStream, path: str, apex: float, geo: PogoGeometry) -> None:
    """A millimetre ruler beside the rod's foot (z = 0: the foot's height at take-off) and a
    line at the episode's apex: a 20 mm hop on a 0.5 m rod is hard to see without one.

    The ticks point left, towards the rod; their labels stand clear of them on the right (a
    label is centred on its point: at 30 mm from the ruler, its text starts past the ticks in
    the default view), the apex's on the left of the rod, where no tick label is."""
    x = 2.5 * geo.mass_radius
    top = max(apex, 0.0) + 0.01
    marks = np.arange(0.0, top + 1e-9, 0.005)
    major = np.isclose(np.mod(marks + 1e-9, 0.01), 0.0, atol=1e-6)
    half = np.where(major, 0.012, 0.006)
    strips = [[[x, 0.0, 0.0], [x, 0.0, top]]]
    strips += [[[x - h, 0.0, z], [x, 0.0, z]] for z, h in zip(marks, half)]
    rec.log(path, rr.LineStrips3D(strips, radii=0.0006, colors=[[30, 30, 30]]), static=True)
    rec.log(f"{path}/labels", rr.Points3D([[x + 0.03, 0.0, z] for z in marks[major]],
                                          radii=0.0005, labels=[f"{1e3 * z:.0f} mm"
                                                                for z in marks[major]],
                                          colors=[[30, 30, 30]]), static=True)
    if apex > 0:
        rec.log(f"{path}/apex", rr.LineStrips3D([[[-x, 0.0, apex], [x, 0.0, apex]]],
                                                radii=0.0008, colors=[[200, 40, 40]]),
                static=True)
        rec.log(f"{path}/apex/label", rr.Points3D([[-x - 0.035, 0.0, apex]], radii=0.0005,
                                                  colors=[[200, 40, 40]],
                                                  labels=[f"apex {1e3 * apex:.1f} mm"]),
                static=True)
