"""Tests of hydraulic_hop.recording: files are written, read back with rerun.chunk.RrdReader."""

from __future__ import annotations

import dataclasses
import os
import signal
import subprocess
import sys
import textwrap
import warnings
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
import rerun as rr
import torch
from omegaconf import OmegaConf
from rerun.chunk import RrdReader
from rerun.error_utils import RerunWarning  # a Warning, not a UserWarning
from torchrl.record.loggers import Logger

from hydraulic_hop.recording import (
    EPISODE_KEYS,
    PogoGeometry,
    RerunLogger,
    default_blueprint,
    log_pogo_episode,
    read_recording,
)

REPO = Path(__file__).resolve().parent.parent


@pytest.fixture(autouse=True)
def strict_rerun():
    """Rerun only warns about bad data by default; make it raise so the tests see it."""
    previous = rr.strict_mode()
    rr.set_strict_mode(True)
    yield
    rr.set_strict_mode(previous)


def _reader(path) -> RrdReader:
    """RrdReader without the RerunWarning it gives for a file without footer."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return RrdReader(path)


def _chunks(path, entity: str) -> list:
    reader = _reader(path)
    return [c for c in reader.stream() if c.entity_path == "/" + entity]


def _episode(n: int = 200, dt: float = 0.01) -> dict[str, np.ndarray]:
    """A synthetic hop: parabolic flight after a compressed start, actuator on a sine."""
    t = np.arange(n) * dt
    height = -0.01 + 0.4 * t - 0.5 * 9.81 * t**2 * 0.1
    pos = 0.0125 * np.sin(2 * np.pi * 3 * t)
    vel = np.gradient(pos, dt)
    acc = np.gradient(vel, dt)
    power = np.abs(vel * acc)
    return {
        "time": t,
        "height": height,
        "actuator_position": pos,
        "actuator_velocity": vel,
        "actuator_acceleration": acc,
        "power": power,
        "cumulative_power": np.cumsum(power) * dt,
        "reward": np.clip(height / 0.05, 0.0, 1.0),
    }


# ----------------------------------------------------------------------------------------------
# RerunLogger


def test_scalars_round_trip(tmp_path):
    rng = np.random.default_rng(0)
    loss = rng.normal(size=17) * np.logspace(-300, 300, 17)  # exact float64 round trip
    steps = np.arange(17) * 100 + 3
    logger = RerunLogger("run", str(tmp_path), recording_id="rec-1")
    assert isinstance(logger, Logger)
    assert logger.path == tmp_path / "run.rrd"
    assert isinstance(logger.experiment, rr.RecordingStream)
    for s, v in zip(steps, loss):
        logger.log_scalar("loss", float(v), step=int(s))
    for i in range(5):
        logger.log_scalar("q/actor", torch.tensor(float(i) / 3.0))  # tensors, running step
    logger.log_metrics({"lr": torch.tensor(1e-3), "alpha": 0.5}, step=7)
    logger.close()

    rec = read_recording(logger.path, ["train/loss", "train/q/actor", "train/lr"])
    assert rec["has_footer"]
    assert rec["application_id"] == "hydraulic_hop" and rec["recording_id"] == "rec-1"
    for name in ("train/loss", "train/q/actor", "train/lr", "train/alpha"):
        assert name in rec["entity_paths"]
    assert "step" in rec["timelines"]
    t, v = rec["series"]["train/loss"]
    assert t.dtype == np.int64 and np.array_equal(t, steps)
    assert np.array_equal(v, loss)  # bit-exact
    t, v = rec["series"]["train/q/actor"]
    assert np.array_equal(t, np.arange(5))
    assert np.array_equal(v, np.arange(5, dtype=np.float32) / np.float32(3.0))  # float32 tensors
    assert rec["series"]["train/lr"][0].tolist() == [7]


def test_running_step_continues_after_explicit_steps(tmp_path):
    with RerunLogger("steps", tmp_path) as logger:
        logger.log_scalar("a", 1.0)
        logger.log_scalar("a", 2.0)
        logger.log_scalar("a", 3.0, step=10)
        logger.log_scalar("a", 4.0)
        logger.log_scalar("b", 5.0)  # its own counter
        state = logger.state_dict()
    assert state["local"]["last_step"] == {"train/a": 11, "train/b": 0}
    t, v = read_recording(logger.path, "train/a")["series"]["train/a"]
    assert t.tolist() == [0, 1, 10, 11] and v.tolist() == [1.0, 2.0, 3.0, 4.0]


def test_close_is_idempotent_and_logging_after_close_raises(tmp_path):
    logger = RerunLogger("c", tmp_path)
    assert "RerunLogger(" in repr(logger) and "'c'" in repr(logger)
    logger.log_scalar("x", 1.0)
    logger.close()
    logger.close()
    logger.shutdown()
    assert logger.closed and not logger.is_alive
    with pytest.raises(RuntimeError, match="closed"):
        logger.log_scalar("x", 2.0)
    with pytest.raises(ValueError, match="exp_name"):
        RerunLogger("a/b", tmp_path)


def test_hparams_histogram_text_and_video(tmp_path):
    with RerunLogger("misc", tmp_path) as logger:
        logger.log_hparams(OmegaConf.create({"algo": {"lr": 1e-3, "gamma": "${gamma}"},
                                             "gamma": 0.99}))
        data = np.random.default_rng(1).normal(size=1000)
        logger.log_histogram("weights", torch.as_tensor(data), step=4, bins=20)
        logger.log_str("note", "started")
        logger.log_video("rollout", torch.rand(1, 3, 3, 6, 8))  # (N, T, C, H, W), floats in [0, 1]
        with pytest.raises(ValueError, match="rollout"):
            logger.log_video("rollout", torch.zeros(3, 6, 8))
    rec = read_recording(logger.path)
    for name in ("config", "train/hist/weights", "train/text/note", "video/rollout"):
        assert name in rec["entity_paths"]
    assert {"step", "video_frame"} <= set(rec["timelines"])

    (config,) = _chunks(logger.path, "config")
    assert config.is_static
    text = config.to_record_batch().column("TextDocument:text").to_pylist()[0][0]
    assert "```yaml" in text and "gamma: 0.99" in text and "lr: 0.001" in text

    (hist,) = _chunks(logger.path, "train/hist/weights")
    (tensor,) = hist.to_record_batch().column("BarChart:values").to_pylist()[0]  # a TensorData
    assert tensor["shape"] == [20] and sum(tensor["buffer"]) == 1000

    frames = sum(c.num_rows for c in _chunks(logger.path, "video/rollout"))
    assert frames == 3


# ----------------------------------------------------------------------------------------------
# Pogo episode


def test_pogo_episode_round_trip(tmp_path):
    ep = _episode()
    n = ep["time"].size
    geo = PogoGeometry(rod_length=0.5, spring_free_length=0.08)
    with RerunLogger("ep", tmp_path) as logger:
        logger.log_scalar("loss", 1.0, step=123)  # leaves the stream's "step" cursor at 123
        log_pogo_episode(logger.experiment, ep, geometry=geo)
        logger.log_scalar("loss", 2.0, step=124)

    signals = [f"eval/signals/{k}" for k in EPISODE_KEYS[1:]]
    rec = read_recording(logger.path, [*signals, "eval/signals/energy"])
    expected = ["eval/world", "eval/world/ground", "eval/world/pogo/rod",
                "eval/world/pogo/actuator", "eval/world/pogo/spring", "eval/summary", *signals]
    assert set(expected) <= set(rec["entity_paths"])
    assert "eval/signals/cumulative_power" not in rec["entity_paths"]  # a sum of watts: gone
    assert "sim_time" in rec["timelines"]
    for key, entity in zip(EPISODE_KEYS[1:], signals):
        t, v = rec["series"][entity]
        assert t.size == n and v.size == n
        assert np.array_equal(v, ep[key])
        assert np.array_equal(np.rint(t * 1e9), np.rint(ep["time"] * 1e9))  # whole nanoseconds
    # The energy [J] is the power integrated over time: the sum of power * dt up to each step.
    _, energy = rec["series"]["eval/signals/energy"]
    np.testing.assert_allclose(energy, np.cumsum(ep["power"] * 0.01), rtol=1e-12)
    assert energy[-1] == pytest.approx(float(np.sum(ep["power"] * 0.01)))
    (summary,) = [c for c in _chunks(logger.path, "eval/summary") if not c.is_static]
    text = summary.to_record_batch().column("TextDocument:text").to_pylist()[0][0]
    assert f"actuator energy {energy[-1]:.3f} J" in text and "apex" in text

    # The episode carries only sim_time, and sim_time did not leak into later training scalars.
    for chunk in (_chunks(logger.path, "eval/world/pogo/rod")
                  + _chunks(logger.path, "eval/signals/height")):
        assert chunk.is_static or chunk.timeline_names == ["sim_time"]
    for chunk in _chunks(logger.path, "train/loss"):
        assert "sim_time" not in chunk.timeline_names

    # True geometry: the actuator sits at foot + rod_length / 2 + actuator_position.
    (act,) = [c for c in _chunks(logger.path, "eval/world/pogo/actuator") if not c.is_static]
    centers = np.array([row[0] for row in
                        act.to_record_batch().column("Boxes3D:centers").to_pylist()])
    np.testing.assert_allclose(centers[:, 2], ep["height"] + 0.25 + ep["actuator_position"],
                               atol=1e-6)
    # The spring ends at the foot; in contact it starts on the ground (z = -free length),
    # in flight it hangs at its free length.
    (spring,) = [c for c in _chunks(logger.path, "eval/world/pogo/spring") if not c.is_static]
    strips = spring.to_record_batch().column("LineStrips3D:strips").to_pylist()
    bottom = np.array([s[0][0][2] for s in strips])
    top = np.array([s[0][-1][2] for s in strips])
    h = ep["height"]
    assert (h <= 0).any() and (h > 0).any()
    np.testing.assert_allclose(top, h, atol=1e-6)
    np.testing.assert_allclose(bottom, np.where(h <= 0, -0.08, h - 0.08), atol=1e-6)
    # The ruler's ticks point left of its line, its labels stand 30 mm to the right of it (a
    # label is centred on its point: its text clears the ticks), labelled every 10 mm.
    (ruler,) = _chunks(logger.path, "eval/world/ruler")
    ruler_strips = ruler.to_record_batch().column("LineStrips3D:strips").to_pylist()[0]
    line_x = ruler_strips[0][0][0]
    assert max(p[0] for strip in ruler_strips for p in strip) == pytest.approx(line_x)
    (labels,) = _chunks(logger.path, "eval/world/ruler/labels")
    batch = labels.to_record_batch()
    xs = [p[0] for p in batch.column("Points3D:positions").to_pylist()[0]]
    assert min(xs) >= line_x + 0.025
    assert batch.column("Points3D:labels").to_pylist()[0][:2] == ["0 mm", "10 mm"]


def test_pogo_energy_integrates_the_power_of_each_step():
    from hydraulic_hop.recording import pogo_energy

    # Steps of 10 ms ending at the sample times (as pogo_episode_arrays stamps them).
    t = 0.01 * np.arange(1, 6)
    p = np.array([1.0, 2.0, 0.5, 0.0, 4.0])
    np.testing.assert_allclose(pogo_energy(t, p), np.cumsum(p) * 0.01)
    assert pogo_energy([0.02], [3.0]).tolist() == [pytest.approx(0.06)]


def test_pogo_episode_on_a_bare_stream(tmp_path):
    path = tmp_path / "bare.rrd"
    rec = rr.RecordingStream("hydraulic_hop_test", recording_id="bare")
    rec.save(path)
    log_pogo_episode(rec, _episode(n=30), prefix="rollout/3")
    rec.flush()
    rec.disconnect()
    out = read_recording(path, "rollout/3/signals/height")
    assert "rollout/3/world/pogo/spring" in out["entity_paths"]
    assert out["series"]["rollout/3/signals/height"][0].size == 30
    assert out["blueprints"] == []  # nothing sends a blueprint here


@pytest.mark.parametrize(
    ("mutate", "key"),
    [
        (lambda ep: ep.pop("reward"), "reward"),
        (lambda ep: ep.pop("time"), "time"),
        (lambda ep: ep.update(power=ep["power"][:-1]), "power"),
        (lambda ep: ep.update(height=ep["height"][:, None]), "height"),
        (lambda ep: ep.update(actuator_velocity=np.full_like(ep["time"], np.nan)),
         "actuator_velocity"),
        (lambda ep: ep.update(reward=["a"] * ep["time"].size), "reward"),
        (lambda ep: ep.update({k: v[:0] for k, v in ep.items()}), "time"),
    ],
)
def test_bad_episode_raises_value_error_naming_the_key(tmp_path, mutate, key):
    ep = _episode(n=10)
    mutate(ep)
    rec = rr.RecordingStream("hydraulic_hop_test")  # buffered sink, nothing written
    with pytest.raises(ValueError, match=f"'{key}'"):
        log_pogo_episode(rec, ep)


def test_geometry_validation_and_from_config():
    with pytest.raises(ValueError, match="rod_radius"):
        PogoGeometry(rod_radius=-1.0)
    pogo = SimpleNamespace(rod_length=0.4, stroke=0.02, rod_mass=0.175)  # a PogoConfig stand-in
    geo = PogoGeometry.from_config(pogo, spring_coils=5)
    assert (geo.rod_length, geo.stroke, geo.spring_coils) == (0.4, 0.02, 5)
    assert PogoGeometry.from_config(SimpleNamespace()) == PogoGeometry()


# ----------------------------------------------------------------------------------------------
# Blueprint


def test_blueprint_is_stored_as_a_separate_store(tmp_path):
    with RerunLogger("bp", tmp_path, recording_id="data-1") as logger:
        logger.log_scalar("loss", 0.5)
    reader = _reader(logger.path)
    (data,) = reader.recordings()
    (bp,) = reader.blueprints()
    # Same application id (that is what the viewer matches on), a recording id of its own.
    assert bp.kind == "blueprint" and bp.application_id == data.application_id == "hydraulic_hop"
    assert bp.recording_id != data.recording_id == "data-1"
    # The data store holds no blueprint entities and vice versa.
    bp_paths = {c.entity_path for c in reader.stream(store=bp)}
    assert "/viewport" in bp_paths
    assert not any(c.entity_path == "/viewport" for c in reader.stream())

    (summary,) = read_recording(logger.path)["blueprints"]
    views = {(v["class_identifier"], v["origin"], v["name"]) for v in summary["views"]}
    assert ("3D", "/eval/world", "pogo stick") in views
    assert not any(v[1] == "/train" for v in views)  # training has a recording of its own
    assert summary["timeline"] == "sim_time"
    assert ("TimeSeries", "/eval/signals", "foot height [m]") in views
    # one unit per view: position, velocity and acceleration of the actuator apart
    pogo = {v[2] for v in views if v[0] == "TimeSeries" and v[1] == "/eval/signals"}
    assert {"actuator position [m]", "actuator velocity [m/s]",
            "actuator acceleration [m/s²]"} <= pogo
    assert any("energy [J]" in name for name in pogo) and not any("power sum" in name
                                                                  for name in pogo)
    assert ("TextDocument", "/eval/summary", "episode") in views
    assert all(v["legend_visible"] is False for v in summary["views"]
               if v["class_identifier"] == "TimeSeries")


@pytest.mark.parametrize("system", ["pogo", "leg"])
def test_training_blueprint_shows_every_view_over_the_whole_run(tmp_path, system):
    from hydraulic_hop.recording import (
        FRAMES_TIMELINE,
        TRAINING_APPLICATION_ID,
        TRAINING_VIEWS,
        training_blueprint,
    )

    with RerunLogger("training", tmp_path, application_id=TRAINING_APPLICATION_ID,
                     blueprint=training_blueprint(3000, system),
                     timeline=FRAMES_TIMELINE) as logger:
        logger.log_scalar("eval_return", 1.0, step=0)
    rec = read_recording(logger.path, "train/eval_return")
    assert rec["timelines"] == ["frames", "log_time"]  # the x axis: environment frames
    (summary,) = rec["blueprints"]
    assert summary["application_id"] == TRAINING_APPLICATION_ID
    assert summary["timeline"] == "frames"
    views = {v["name"]: v for v in summary["views"]}
    assert set(views) == {name for row in TRAINING_VIEWS[system] for name, _ in row}
    assert "critic loss" in views and "actor loss (-Q)" in views  # one scale per view
    for view in views.values():
        assert view["origin"] == "/train" and view["class_identifier"] == "TimeSeries"
        # every view over the same frames, 0 to total_frames, whatever its data cover
        assert view["time_ranges"] == [{"timeline": "frames", "start": 0, "end": 3000}]
        assert view["x_range"] == (0, 3150)  # 5 % more: the last point and tick clear of the edge
        assert view["legend_visible"] is False  # names and colours are in the view's name
    contents = {c for v in views.values() for c in v["contents"]}
    # only the system's own figures
    own, other = (("eval_energy_j", "eval_hydraulic_energy_j") if system == "pogo"
                  else ("eval_hydraulic_energy_j", "eval_energy_j"))
    assert f"$origin/{own}" in contents and f"$origin/{other}" not in contents
    assert "$origin/result" in views[next(n for n in views if n.startswith("return"))][
        "contents"]


def test_blueprint_override(tmp_path):
    with RerunLogger("bp2", tmp_path, blueprint=default_blueprint(prefix="rollout")) as logger:
        pass
    (summary,) = read_recording(logger.path)["blueprints"]
    origins = {v["origin"] for v in summary["views"]}
    assert "/rollout/world" in origins and "/eval/world" not in origins


# ----------------------------------------------------------------------------------------------
# Interrupt safety


def test_flushed_but_unclosed_file_is_readable(tmp_path):
    logger = RerunLogger("live", tmp_path, flush_every=1000)
    for i in range(6):
        logger.log_scalar("loss", i * 0.25, step=i)
    logger.flush()

    # While the writer is still open the file has no footer: RrdReader warns, stream() reads all
    # chunks, store() (the manifest-based LazyStore) refuses it.
    with pytest.warns(RerunWarning, match="no footer"):
        reader = RrdReader(logger.path)
    with pytest.raises(RuntimeError, match="without footer"):
        reader.store()
    rec = read_recording(logger.path, "train/loss")
    assert not rec["has_footer"]
    assert rec["series"]["train/loss"][1].tolist() == [i * 0.25 for i in range(6)]
    assert len(rec["blueprints"]) == 1

    logger.close()
    rec = read_recording(logger.path, "train/loss")
    assert rec["has_footer"]
    assert len(_reader(logger.path).store()) > 0
    assert rec["series"]["train/loss"][0].tolist() == list(range(6))


def test_killed_process_keeps_flushed_scalars(tmp_path):
    # flush_every=5: log_scalar itself flushes after the 5th and the 10th value; then SIGKILL,
    # so neither close() nor Rerun's atexit handler runs.
    #
    # Importing torchrl takes ~4 s, so the child gets a stand-in for torchrl's Logger base (it only
    # stores exp_name/log_dir and calls _create_experiment); everything that writes the file is the
    # real RerunLogger code. The other tests use the real base class.
    script = textwrap.dedent(
        f"""
        import os, signal, sys, types

        class Logger:
            def __init__(self, exp_name, log_dir):
                self.exp_name, self.log_dir = exp_name, log_dir
                self._service_shutdown = False
                self.experiment = self._create_experiment()

        for name in ("torchrl", "torchrl.record", "torchrl.record.loggers"):
            sys.modules[name] = types.ModuleType(name)
        sys.modules["torchrl.record.loggers"].Logger = Logger

        from hydraulic_hop.recording import RerunLogger
        logger = RerunLogger("killed", {str(tmp_path)!r}, flush_every=5, flush_secs=1e9)
        for i in range(10):
            logger.log_scalar("reward", i / 7, step=i)
        os.kill(os.getpid(), signal.SIGKILL)
        """
    )
    env = dict(os.environ,
               PYTHONPATH=os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")]))
    proc = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True, timeout=60)
    assert proc.returncode == -signal.SIGKILL, proc.stderr.decode()
    rec = read_recording(tmp_path / "killed.rrd", "train/reward")
    assert not rec["has_footer"]
    assert len(rec["blueprints"]) == 1
    t, v = rec["series"]["train/reward"]
    assert t.tolist() == list(range(10))
    assert np.array_equal(v, np.arange(10) / 7)


# ----------------------------------------------------------------------------------------------
# Hydraulic leg


def _leg_scripted_episode():
    """Paper A's scripted jump on leg_jump (target 0.7 m: a whole jump, landing included)."""
    from hydraulic_hop.config import ScriptedJumpConfig, load_task_config
    from hydraulic_hop.envs.make import make_env_from_config
    from hydraulic_hop.learn.scripted import scripted_policy_for, scripted_task_config

    jump = ScriptedJumpConfig()
    task = scripted_task_config(load_task_config("leg_jump", {"target": [0.7]}), jump)
    env = make_env_from_config(task, seed=0)
    return env, scripted_policy_for(env, jump)


@pytest.fixture(scope="module")
def leg_episode():
    """One scripted leg episode, recorded with and without the substep recorder."""
    from hydraulic_hop.learn.rollouts import run_episode
    from hydraulic_hop.recording import LegSubstepRecorder

    env, policy = _leg_scripted_episode()
    plain = run_episode(env, policy)
    with LegSubstepRecorder(env, every=2) as recorder:
        recorded = run_episode(env, policy)
    return SimpleNamespace(env=env, policy=policy, plain=plain, recorded=recorded,
                           substeps=recorder.arrays(), recorder=recorder)


def _strip_points(path, entity: str) -> np.ndarray:
    """``(rows, points, 3)`` of a time-varying line-strip entity with one strip per row."""
    (chunk,) = [c for c in _chunks(path, entity) if not c.is_static]
    strips = chunk.to_record_batch().column("LineStrips3D:strips").to_pylist()
    return np.array([row[0] for row in strips])


def _chunk_times(path, entity: str) -> np.ndarray:
    (chunk,) = [c for c in _chunks(path, entity) if not c.is_static]
    import pyarrow as pa

    return chunk.to_record_batch().column("sim_time").cast(pa.int64()).to_numpy() / 1e9


def test_leg_geometry_matches_the_mujoco_model():
    from hydraulic_hop.config import LegTaskConfig
    from hydraulic_hop.physics.leg_model import LegPhysics
    from hydraulic_hop.recording import LegGeometry

    cfg = LegTaskConfig()
    geo = LegGeometry.from_config(cfg)
    # The defaults are LegTaskConfig()'s (the carriage's drawing height aside).
    assert dataclasses.replace(geo, carriage_height=0.5) == LegGeometry()
    physics = LegPhysics.from_config(cfg.model)
    site = {name: physics.model.name2id(name, "site") for name in (
        "hip", "foot", "hip_cylinder_base", "hip_cylinder_eye", "knee_cylinder_base",
        "knee_cylinder_eye")}
    shank = physics.model.name2id("shank", "body")
    for q1, q2, x, z in [(-1.0, 1.9, 0.0, 0.45), (-0.2, 0.6, 0.3, 0.9), (0.3, 1.2, -1.0, 1.2)]:
        physics.set_leg_state(q1, q2, hip_x=x, hip_z=z)
        pts = geo.points(physics.hip_position()[None], physics.joint_angles()[None])
        for name, i in site.items():
            np.testing.assert_allclose(pts[name][0], physics.data.site_xpos[i][[0, 2]],
                                       atol=1e-12, err_msg=name)
        np.testing.assert_allclose(pts["knee"][0], physics.data.xpos[shank][[0, 2]], atol=1e-12)
        lengths = [np.linalg.norm(pts[f"{j}_cylinder_base"][0] - pts[f"{j}_cylinder_eye"][0])
                   for j in ("hip", "knee")]
        np.testing.assert_allclose(lengths, physics.cylinder_lengths(), atol=1e-12)


def test_substep_recorder_leaves_the_episode_unchanged(leg_episode):
    ep, sub = leg_episode, leg_episode.substeps
    # Bit-identical observations, rewards and flags: the recorder only watches.
    assert ep.recorded.shape == ep.plain.shape
    assert (ep.recorded == ep.plain).all()
    n = ep.plain.shape[-1]
    T = ep.env.task_config.leg.decision_period
    decisions = sub["decision_time"]
    assert decisions.shape == (n,) and np.all(np.diff(decisions) > 0)
    np.testing.assert_allclose(decisions[:-1], T * np.arange(1, n), atol=1e-9)
    assert decisions[-1] <= n * T + 1e-9  # the last decision ends where a rule fires
    # Samples every 2 substeps (1 ms), plus the reset state and each decision's end.
    assert sub["time"][0] == 0.0 and np.all(np.diff(sub["time"]) > 0)
    assert np.median(np.diff(sub["time"])) == pytest.approx(0.001)
    at = np.searchsorted(sub["time"], decisions)
    np.testing.assert_allclose(sub["time"][at], decisions)
    for key in ("foot_position", "joint_angles", "hip_position", "cylinder_length",
                "reference_position"):
        np.testing.assert_allclose(sub[key][at], ep.plain["next", key].double().numpy(),
                                   atol=2e-6, err_msg=key)
    for key in ("pressure_a", "pressure_b"):  # float32 observations of ~1e7 Pa
        np.testing.assert_allclose(sub[key][at], ep.plain["next", key].double().numpy(),
                                   rtol=1e-6, atol=1.0, err_msg=key)
    # Removed again: the env's own methods are back.
    assert "step" not in vars(ep.recorder.physics) and "step" not in vars(ep.recorder.environment)


def test_leg_episode_arrays_at_the_decision_rate(leg_episode):
    from hydraulic_hop.recording import LEG_REWARD_KEYS, LEG_STATE_KEYS, leg_episode_arrays

    ep = leg_episode.plain
    n = ep.shape[-1]
    arrays = leg_episode_arrays(ep, 0.05)
    np.testing.assert_allclose(arrays["time"], 0.05 * np.arange(n + 1))
    np.testing.assert_allclose(arrays["reward_time"], arrays["time"][1:])
    for key in LEG_STATE_KEYS:
        assert arrays[key].shape == (n + 1, 2), key
        np.testing.assert_array_equal(arrays[key][0], ep[key][0].double().numpy())
        np.testing.assert_array_equal(arrays[key][1:], ep["next", key].double().numpy())
    from hydraulic_hop.tasks.rewards import LEG_REWARD_TERMS
    assert LEG_REWARD_KEYS == (*LEG_REWARD_TERMS, "reward")  # every term the env writes
    for key in LEG_REWARD_KEYS:
        np.testing.assert_array_equal(arrays[key], ep["next", key].reshape(-1).double().numpy())
    with pytest.raises(ValueError, match="decisions"):
        leg_episode_arrays(ep, 0.05, substeps={**leg_episode.substeps,
                                               "decision_time": np.zeros(n + 3)})


def test_leg_episode_round_trip(tmp_path, leg_episode):
    from hydraulic_hop.recording import (
        LegGeometry,
        leg_episode_arrays,
        leg_view_eye,
        log_leg_episode,
    )

    ep = leg_episode.recorded
    task = leg_episode.env.task_config
    geo = LegGeometry.from_config(task.leg)
    arrays = leg_episode_arrays(ep, task.leg.decision_period, substeps=leg_episode.substeps)
    blueprint = default_blueprint("eval", system="leg", eye=leg_view_eye(arrays, geo))
    from hydraulic_hop.learn.rollouts import leg_episode_metrics

    metrics = leg_episode_metrics(ep, task)
    with RerunLogger("leg", tmp_path, blueprint=blueprint) as logger:
        logger.log_scalar("loss", 1.0, step=7)
        log_leg_episode(logger, arrays, geometry=geo, target=task.target, metrics=metrics)
        logger.log_scalar("loss", 0.5, step=8)
    path = logger.path

    joints = ["eval/signals/joint_angle/hip", "eval/signals/joint_angle/knee"]
    rec = read_recording(path, [*joints, "eval/signals/reward/total",
                                "eval/signals/pressure/hip_a"])
    world = ["eval/world", "eval/world/ground", "eval/world/target", "eval/world/leg/rig",
             "eval/world/leg/thigh", "eval/world/leg/shank", "eval/world/leg/foot",
             "eval/world/leg/joints", "eval/world/leg/hip_cylinder",
             "eval/world/leg/knee_cylinder", "eval/world/foot_reference",
             "eval/world/reference_path", "eval/world/foot_path"]
    signals = [f"eval/signals/{k}/{j}" for k in ("joint_angle", "cylinder_length",
                                                   "cylinder_velocity", "cylinder_force",
                                                   "valve_command", "supply_flow")
               for j in ("hip", "knee")]
    signals += [f"eval/signals/pressure/{j}_{c}" for j in ("hip", "knee") for c in "ab"]
    signals += [f"eval/signals/reward/{k}" for k in ("height", "distance", "flow", "total")]
    signals += ["eval/signals/foot/x", "eval/signals/foot/height",
                "eval/signals/foot_reference/x", "eval/signals/foot_reference/height"]
    assert set(world + signals) <= set(rec["entity_paths"])
    assert {"sim_time", "step"} <= set(rec["timelines"]) and rec["has_footer"]
    for entity in ("eval/world/leg/thigh", "eval/signals/pressure/hip_a", "eval/world/foot_path"):
        for chunk in _chunks(path, entity):
            assert chunk.is_static or chunk.timeline_names == ["sim_time"], entity

    # The logged link end points are forward kinematics of the logged joint angles.
    from hydraulic_hop.physics.kinematics import forward_kinematics

    (t1, q1), (t2, q2) = rec["series"][joints[0]], rec["series"][joints[1]]
    m = arrays["time"].size
    assert q1.size == q2.size == m and np.allclose(t1, arrays["time"]) and np.allclose(t2, t1)
    thigh = _strip_points(path, "eval/world/leg/thigh")
    shank = _strip_points(path, "eval/world/leg/shank")
    assert thigh.shape == shank.shape == (m, 2, 3)
    np.testing.assert_allclose(_chunk_times(path, "eval/world/leg/thigh"), t1, atol=1e-9)
    hip, knee, foot = thigh[:, 0, [0, 2]], thigh[:, 1, [0, 2]], shank[:, 1, [0, 2]]
    np.testing.assert_array_equal(shank[:, 0], thigh[:, 1])  # the shank starts at the knee
    l1, l2 = geo.thigh_length, geo.shank_length
    np.testing.assert_allclose(knee, hip + l1 * np.stack([np.sin(q1), -np.cos(q1)], 1), atol=1e-6)
    fx, fz = forward_kinematics(q1, q2, l1=l1, l2=l2)
    np.testing.assert_allclose(foot, hip + np.stack([fx, fz], 1), atol=1e-6)
    np.testing.assert_allclose(hip, arrays["hip_position"], atol=1e-6)
    assert np.all(thigh[:, :, 1] == 0.0)  # the leg's plane
    # Cylinders between their MJCF sites, as long as the env says, coloured by force.
    pts = geo.points(hip, np.stack([q1, q2], 1))
    for j, joint in enumerate(("hip", "knee")):
        cyl = _strip_points(path, f"eval/world/leg/{joint}_cylinder")
        np.testing.assert_allclose(cyl[:, 0, [0, 2]], pts[f"{joint}_cylinder_base"], atol=1e-6)
        np.testing.assert_allclose(cyl[:, 1, [0, 2]], pts[f"{joint}_cylinder_eye"], atol=1e-6)
        # As long as the env reports, to its own lag: after mujoco.mj_step the tendon lengths
        # (and site positions) it reads belong to the state one 0.5 ms substep earlier than
        # the joint angles (measured: < 0.4 mm on this jump).
        np.testing.assert_allclose(np.linalg.norm(cyl[:, 0] - cyl[:, 1], axis=1),
                                   arrays["cylinder_length"][:, j], atol=1e-3)
    # Paths grow up to the current time; the reference is hip + reference_position.
    foot_path = _strip_points_ragged(path, "eval/world/foot_path")
    assert [len(s) for s in foot_path] == list(range(1, len(foot_path) + 1))
    np.testing.assert_allclose(np.array(foot_path[-1][-1])[[0, 2]], foot[-1], atol=1e-6)
    # Series: rewards once per decision at the decisions' end, pressures in MPa.
    # (after a NaN at the episode's start: the reward views' x ticks read as the others')
    t, reward = rec["series"]["eval/signals/reward/total"]
    assert t[0] == 0.0 and np.isnan(reward[0])
    np.testing.assert_allclose(t[1:], leg_episode.substeps["decision_time"], atol=1e-9)
    np.testing.assert_allclose(reward[1:], ep["next", "reward"].reshape(-1).double().numpy())
    _, p = rec["series"]["eval/signals/pressure/hip_a"]
    np.testing.assert_allclose(p, arrays["pressure_a"][:, 0] / 1e6)

    # The jump in the x-z plane (a 2D view: y down), heights of the foot's lowest point.
    for entity in ("grid", "ground", "target", "reference", "foot_path", "foot", "apex"):
        assert f"eval/plane/{entity}" in rec["entity_paths"], entity
    plane_path = _strip_points_ragged(path, "eval/plane/foot_path", "LineStrips2D:strips")
    np.testing.assert_allclose(np.array(plane_path[-1][-1]),
                               [foot[-1, 0], -arrays["foot_position"][-1, 1]], atol=1e-6)
    (apex,) = _chunks(path, "eval/plane/apex")
    assert apex.to_record_batch().column("Points2D:labels").to_pylist()[0] == [
        f"apex {metrics['apex']:.3f} m"]
    # The summary: apex against the target, its error in mm, the env's figures.
    (summary,) = [c for c in _chunks(path, "eval/summary") if not c.is_static]
    text = summary.to_record_batch().column("TextDocument:text").to_pylist()[0][0]
    error = 1e3 * (metrics["apex"] - task.target[0])
    assert f"| apex height | {task.target[0]:.2f} m | {metrics['apex']:.3f} m | " in text
    assert f"**{error:+.0f} mm**" in text and f"return {metrics['return']:.3f}" in text
    np.testing.assert_allclose(_chunk_times(path, "eval/summary"), [0.0])

    (bp,) = rec["blueprints"]
    views = {(v["class_identifier"], v["name"]): v for v in bp["views"]}
    assert views[("3D", "leg")]["origin"] == "/eval/world"
    assert next(v for (kind, _), v in views.items() if kind == "2D")["origin"] == "/eval/plane"
    assert views[("TextDocument", "jump: target and result")]["origin"] == "/eval/summary"
    from hydraulic_hop.recording import LEG_VIEWS
    from hydraulic_hop.recording.blueprint import LEG_TABS

    for tab_views in LEG_VIEWS.values():
        for name, _ in tab_views:
            view = views[("TimeSeries", name)]
            assert view["origin"] == "/eval/signals", name
            assert view["legend_visible"] is False, name  # no legend over the curves
    # The tabs: the jump at a glance, the hydraulics and the reward terms on their own.
    (tabs,) = [c for c in bp["containers"] if c["kind"] == "tabs"]
    named = {c["path"]: c["name"] for c in bp["containers"]}
    assert [named[p] for p in tabs["contents"]] == list(LEG_TABS.values())
    rows = {c["path"]: c["contents"] for c in bp["containers"]}
    in_tab = {v["path"]: v["name"] for v in bp["views"]}
    for key in ("hydraulics", "cylinders"):  # two rows of two views each
        (tab,) = [c for c in bp["containers"] if c["name"] == LEG_TABS[key]]
        assert [len(rows[row]) for row in tab["contents"]] == [2, 2]
        assert {in_tab[p] for row in tab["contents"] for p in rows[row]} == {
            name for name, _ in LEG_VIEWS[key]}
    assert not any(name.startswith("return") for _, name in views)  # training: its own file


def _strip_points_ragged(path, entity: str, column: str = "LineStrips3D:strips") -> list:
    (chunk,) = [c for c in _chunks(path, entity) if not c.is_static]
    return [row[0] for row in chunk.to_record_batch().column(column).to_pylist()]


def test_leg_episode_on_a_bare_stream_with_obstacles_and_offset(tmp_path, leg_episode):
    from hydraulic_hop.recording import LegGeometry, leg_episode_arrays, log_leg_episode

    arrays = leg_episode_arrays(leg_episode.plain, 0.05)  # decision rate, float32 sources
    geo = LegGeometry(obstacles=((0.4, 0.35, 0.1), (1.6, 0.45, 0.1)))
    path = tmp_path / "bare.rrd"
    rec = rr.RecordingStream("hydraulic_hop_test", recording_id="bare-leg")
    rec.save(path)
    log_leg_episode(rec, arrays, prefix="rollout/2", geometry=geo, target=[0.6, 1.2],
                    time_offset=3.0)
    rec.flush()
    rec.disconnect()
    out = read_recording(path, "rollout/2/signals/foot/height")
    assert "rollout/2/world/obstacles" in out["entity_paths"]
    t, height = out["series"]["rollout/2/signals/foot/height"]
    np.testing.assert_allclose(t, 3.0 + arrays["time"], atol=1e-9)
    np.testing.assert_allclose(height, arrays["foot_position"][:, 1])
    (boxes,) = [c for c in _chunks(path, "rollout/2/world/obstacles")]
    centers = boxes.to_record_batch().column("Boxes3D:centers").to_pylist()[0]
    np.testing.assert_allclose(centers, [[0.4, 0.0, 0.175], [1.6, 0.0, 0.225]])
    assert out["blueprints"] == []


@pytest.mark.parametrize(
    ("mutate", "key"),
    [
        (lambda ep: ep.pop("joint_angles"), "joint_angles"),
        (lambda ep: ep.pop("reward_time"), "reward_time"),
        (lambda ep: ep.update(pressure_a=ep["pressure_a"][:-1]), "pressure_a"),
        (lambda ep: ep.update(reward=ep["reward"][:-1]), "reward"),
        (lambda ep: ep.update(hip_position=np.full_like(ep["hip_position"], np.nan)),
         "hip_position"),
        (lambda ep: ep.update(time=ep["time"][:, None]), "time"),
    ],
)
def test_bad_leg_episode_raises_value_error_naming_the_key(leg_episode, mutate, key):
    from hydraulic_hop.recording import leg_episode_arrays, log_leg_episode

    arrays = leg_episode_arrays(leg_episode.plain, 0.05)
    mutate(arrays)
    with pytest.raises(ValueError, match=f"'{key}'"):
        log_leg_episode(rr.RecordingStream("hydraulic_hop_test"), arrays)


def test_leg_blueprint_and_force_colours():
    from hydraulic_hop.recording import force_colors

    with pytest.raises(ValueError, match="system"):
        default_blueprint(system="hexapod")
    colours = force_colors(np.array([-10.0, -5.0, 0.0, 5.0, 10.0]), 5.0)
    assert colours[2].tolist() == [170, 170, 170]
    assert colours[3].tolist() == colours[4].tolist() == [220, 30, 30]  # pushing: red, clipped
    assert colours[0].tolist() == [30, 80, 220]  # pulling: blue


def test_recorder_rejects_a_pogo_env():
    from hydraulic_hop import make_env
    from hydraulic_hop.recording import LegSubstepRecorder

    with pytest.raises(TypeError, match="leg"):
        LegSubstepRecorder(make_env("pogo_single"))
    with pytest.raises(TypeError, match="dm_control"):
        LegSubstepRecorder(object())


def test_a_later_episode_of_an_env_replays_at_the_substep_rate():
    """An env's first episode starts from the MuJoCo data its settling left, its later ones
    (every episode of a seeded env: seeding resets it) from the reset data: on this hop sequence
    (a trained course policy's) the foot ends about 5e-10 m apart. The replay must match both."""
    from hydraulic_hop import make_env
    from hydraulic_hop.config import load_task_config
    from hydraulic_hop.learn.rollouts import run_episode
    from hydraulic_hop.recording import replay_leg_substeps

    actions = torch.tensor([
        [-0.5358, -0.1775, 0.1953, 0.4218], [0.7887, 0.0435, 0.9997, -0.9830],
        [0.1621, 0.9138, -0.5386, -0.0076], [0.1358, 0.9163, -0.2545, -0.3627],
        [-0.6280, 0.9055, 0.5551, 0.9963], [0.9800, 0.0294, -0.9978, -0.8989],
        [-0.1243, 0.6913, 0.3443, 0.1836], [0.0899, 0.9005, -0.4695, -0.6736],
        [-0.8774, 0.9831, 0.2282, 0.9998], [0.8893, 0.4159, 0.6064, -0.6779],
        [0.9935, -0.0243, 0.1742, -0.6920], [-0.2408, -0.7588, 0.4525, -0.0318]])

    def policy(td):
        return td.set("action", actions[min(int(td["step_count"].reshape(-1)[0]), 11)])

    first = run_episode(make_env("leg_obstacles"), policy)
    later = run_episode(make_env("leg_obstacles", seed=0), policy)
    assert not torch.equal(first["next", "foot_position"], later["next", "foot_position"])
    for episode in (first, later):
        with warnings.catch_warnings():
            warnings.simplefilter("error", RuntimeWarning)  # no fall back to the decision rate
            substeps = replay_leg_substeps(load_task_config("leg_obstacles"), episode)
        at = np.searchsorted(substeps["time"], substeps["decision_time"])
        np.testing.assert_allclose(substeps["foot_position"][at],
                                   episode["next", "foot_position"].double().numpy(), atol=2e-6)


# ----------------------------------------------------------------------------------------------
# A run's training recording (learn/recordings.py)


def _training_rows(system: str) -> list[dict[str, float]]:
    """Three evaluations' metrics rows, as train.py writes them: the best at 1000 frames."""
    nan = float("nan")
    rows = []
    for frames, ret, loss in ((0, 0.1, nan), (1000, 2.0, 0.02), (2000, 1.5, 0.01)):
        row = {"frames": frames, "eval_return": ret, "eval_apex": 0.005 + frames * 1e-6,
               "train_return": nan if frames == 0 else ret / 2, "loss_critic": loss,
               "loss_actor": -loss}
        if system == "pogo":
            row.update(eval_cumulative_power=10.0 + frames / 100)
        else:
            row.update(eval_hydraulic_energy_j=100.0 + frames / 10, eval_sum_reward_height=ret,
                       eval_sum_reward_distance=0.0, eval_sum_reward_flow=-0.1,
                       eval_sum_reward_goal=0.0)
        rows.append(row)
    return rows


@pytest.mark.parametrize(("task", "result", "marked"),
                         [("pogo_single", "best", 1000), ("leg_jump", "last", 2000)])
def test_training_recording_marks_the_result_and_keeps_to_the_system(tmp_path, task, result,
                                                                     marked):
    from hydraulic_hop.config import AlgoConfig, EvalConfig, TrainConfig, load_task_config
    from hydraulic_hop.learn.recordings import TrainingRecordings
    from hydraulic_hop.learn.resume import RunState

    cfg = TrainConfig(task=load_task_config(task), algo=AlgoConfig(eval=EvalConfig(result=result)))
    system = cfg.task.system
    recordings = TrainingRecordings(cfg, tmp_path, RunState(), resumed=False)
    seen: list[dict] = []
    for row in _training_rows(system):
        best = all(row["eval_return"] > r["eval_return"] for r in seen)  # as train.py picks
        recordings.log_scalars(row, result=result == "last" or best)
        seen.append(row)
    recordings.close()

    names = ["train/eval_return", "train/loss_critic", "train/result"]
    names += (["train/eval_energy_j", "train/eval_apex_mm"] if system == "pogo"
              else ["train/eval_hydraulic_energy_j", "train/eval_apex"])
    rec = read_recording(tmp_path / "training.rrd", names)
    assert rec["timelines"] == ["frames", "log_time"]
    # the result's evaluation: one point at its frame, on the return view
    t, v = rec["series"]["train/result"]
    assert t.tolist() == [marked]
    assert v.tolist() == [next(r["eval_return"] for r in seen if r["frames"] == marked)]
    (style,) = [c for c in _chunks(tmp_path / "training.rrd", "train/result") if c.is_static]
    assert style.to_record_batch().column("SeriesPoints:names").to_pylist()[0] == [
        f"the run's result: the {result} evaluation"]
    # every series starts at frame 0: a loss not computed yet is a NaN there, a gap
    t, loss = rec["series"]["train/loss_critic"]
    assert t.tolist() == [0, 1000, 2000] and np.isnan(loss[0]) and loss[1] == 0.02
    paths = set(rec["entity_paths"])
    if system == "pogo":  # only the system's own figures: no hydraulics on a pogo run
        assert not {"train/eval_hydraulic_energy_j", "train/eval_cumulative_power"} & paths
        _, energy = rec["series"]["train/eval_energy_j"]
        np.testing.assert_allclose(energy, [r["eval_cumulative_power"] * 0.01 for r in seen])
        _, apex = rec["series"]["train/eval_apex_mm"]
        np.testing.assert_allclose(apex, [1e3 * r["eval_apex"] for r in seen])
    else:
        assert not {"train/eval_energy_j", "train/eval_apex_mm"} & paths
        _, energy = rec["series"]["train/eval_hydraulic_energy_j"]
        assert energy.tolist() == [r["eval_hydraulic_energy_j"] for r in seen]
