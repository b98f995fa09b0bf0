"""Rerun recording: a TorchRL logger that writes ``.rrd`` files, pogo and leg episodes, read-back.

Checked against rerun-sdk 0.41 and torchrl 0.15.

Modules
-------
* :mod:`.logger`: :class:`RerunLogger`, the ``torchrl.record.loggers.Logger`` that writes
  ``<log_dir>/<exp_name>.rrd`` (training scalars, histograms, text, video, hyperparameters);
* :mod:`.blueprint`: the viewer layouts, :func:`default_blueprint` (an episode) and
  :func:`training_blueprint` (a run's training scalars, a recording of their own, on
  ``frames``);
* :mod:`.pogo`: :func:`log_pogo_episode`, :func:`pogo_energy` and :class:`PogoGeometry`;
* :mod:`.leg`: :func:`log_leg_episode`, :class:`LegGeometry`, :func:`leg_episode_arrays`,
  :func:`leg_view_eye`;
* :mod:`.leg_substeps`: :class:`LegSubstepRecorder`, :func:`replay_leg_substeps`, the leg's
  physics sampled between decisions;
* :mod:`.reader`: :func:`read_recording`, which summarises an ``.rrd`` file;
* :mod:`._util`: timeline names and small helpers shared by the others.

Everything is importable from ``hydraulic_hop.recording`` itself.
"""

from __future__ import annotations

from hydraulic_hop.recording._util import (
    FRAMES_TIMELINE,
    SIM_TIMELINE,
    STEP_TIMELINE,
    VIDEO_FRAME_TIMELINE,
)
from hydraulic_hop.recording.blueprint import (
    LEG_VIEWS,
    TRAINING_APPLICATION_ID,
    TRAINING_VIEWS,
    default_blueprint,
    training_blueprint,
)
from hydraulic_hop.recording.leg import (
    LEG_REWARD_KEYS,
    LEG_STATE_KEYS,
    LegGeometry,
    force_colors,
    leg_episode_arrays,
    leg_view_eye,
    log_leg_episode,
)
from hydraulic_hop.recording.leg_substeps import LegSubstepRecorder, replay_leg_substeps
from hydraulic_hop.recording.logger import RerunLogger
from hydraulic_hop.recording.pogo import (
    EPISODE_KEYS,
    SIGNAL_UNITS,
    PogoGeometry,
    log_pogo_episode,
    pogo_energy,
)
from hydraulic_hop.recording.reader import read_recording

__all__ = [
    "EPISODE_KEYS",
    "FRAMES_TIMELINE",
    "LEG_REWARD_KEYS",
    "LEG_STATE_KEYS",
    "LEG_VIEWS",
    "SIGNAL_UNITS",
    "SIM_TIMELINE",
    "STEP_TIMELINE",
    "TRAINING_VIEWS",
    "VIDEO_FRAME_TIMELINE",
    "LegGeometry",
    "LegSubstepRecorder",
    "PogoGeometry",
    "RerunLogger",
    "TRAINING_APPLICATION_ID",
    "default_blueprint",
    "force_colors",
    "training_blueprint",
    "leg_episode_arrays",
    "leg_view_eye",
    "log_leg_episode",
    "log_pogo_episode",
    "pogo_energy",
    "read_recording",
    "replay_leg_substeps",
]
