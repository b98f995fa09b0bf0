"""Tests of hydraulic_hop.recording: files are written, read back with rerun.chunk.RrdReader."""

from __future__ import annotations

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
        logger.log_hparams(OmegaConf.create({"algo": {"lr": 1e-3, "gamma": "${gamma}"}, "gamma": 0.99}))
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
    rec = read_recording(logger.path, signals)
    expected = ["eval/world", "eval/world/ground", "eval/world/pogo/rod",
                "eval/world/pogo/actuator", "eval/world/pogo/spring", *signals]
    assert set(expected) <= set(rec["entity_paths"])
    assert "sim_time" in rec["timelines"]
    for key, entity in zip(EPISODE_KEYS[1:], signals):
        t, v = rec["series"][entity]
        assert t.size == n and v.size == n
        assert np.array_equal(v, ep[key])
        assert np.array_equal(np.rint(t * 1e9), np.rint(ep["time"] * 1e9))  # whole nanoseconds

    # The episode carries only sim_time, and sim_time did not leak into later training scalars.
    for chunk in _chunks(logger.path, "eval/world/pogo/rod") + _chunks(logger.path, "eval/signals/height"):
        assert chunk.is_static or chunk.timeline_names == ["sim_time"]
    for chunk in _chunks(logger.path, "train/loss"):
        assert "sim_time" not in chunk.timeline_names

    # True geometry: the actuator sits at foot + rod_length / 2 + actuator_position.
    (act,) = [c for c in _chunks(logger.path, "eval/world/pogo/actuator") if not c.is_static]
    centers = np.array([row[0] for row in act.to_record_batch().column("Boxes3D:centers").to_pylist()])
    np.testing.assert_allclose(centers[:, 2], ep["height"] + 0.25 + ep["actuator_position"], atol=1e-6)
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
        (lambda ep: ep.update(actuator_velocity=np.full_like(ep["time"], np.nan)), "actuator_velocity"),
        (lambda ep: ep.update(cumulative_power=["a"] * ep["time"].size), "cumulative_power"),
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
    assert ("TimeSeries", "/train", "training") in views
    assert ("TimeSeries", "/eval/signals", "height") in views
    assert sum(1 for v in views if v[0] == "TimeSeries" and v[1] == "/eval/signals") >= 3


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
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")]))
    proc = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True, timeout=60)
    assert proc.returncode == -signal.SIGKILL, proc.stderr.decode()
    rec = read_recording(tmp_path / "killed.rrd", "train/reward")
    assert not rec["has_footer"]
    assert len(rec["blueprints"]) == 1
    t, v = rec["series"]["train/reward"]
    assert t.tolist() == list(range(10))
    assert np.array_equal(v, np.arange(10) / 7)
