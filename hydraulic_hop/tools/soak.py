"""``python -m hydraulic_hop.soak task=... steps=1000000``: hostile actions, counted failures.

Steps a task's batched envs (the training engine) with three kinds of actions, in turn:
  random      uniform in [-1, 1] each step
  bang_bang   +-1 per entry, each held for 1..hold_max steps (pumps resonances)
  extreme     +-1 per entry, drawn afresh every step (every actuator always at a bound)
and counts, per kind and in all: non-finite values anywhere in a step's output (must be 0);
cylinders past their end stops (must be 0);
divergence warnings and episodes ended by divergence, per million steps; for the leg, cylinder
lengths outside the stroke, chamber pressures outside [0, relief] and the foot's deepest
penetration into the ground (each beyond the configured tolerance); for the pogo, the actuator
outside its stroke and the deepest spring compression. The result goes to ``soak.json`` in the
run directory, and a table to the screen; the exit status is 1 when a must-be-zero count
(``MUST_BE_ZERO``) is not.
"""

from __future__ import annotations

import json
import math
import time
import warnings
from pathlib import Path
from typing import Any

import torch
from tqdm.auto import tqdm

from hydraulic_hop.config import SoakConfig
from hydraulic_hop.envs.make import make_env_from_config
from hydraulic_hop.files import atomic_write_text

# Gated: a NaN or a cylinder past its end stops is a defect. Reported only: pressures past the
# relief setting (its valves are proportional: 22.2 MPa seen at 21 MPa relief) and the leg's foot
# sinking into the soft ground contact under kN landing forces (11-32 mm seen with extreme
# actions), both physical consequences of the model's parameters, not numerical failures.
MUST_BE_ZERO = ("non_finite", "stroke_violations")


_COUNTS = ("steps", "non_finite", "diverged_episodes", "warnings", "stroke_violations",
           "pressure_violations", "penetration_violations")


class _Tally:
    """Running counts and extremes of one kind of action."""

    def __init__(self):
        self.steps = self.non_finite = self.diverged_episodes = self.warnings = 0
        self.stroke_violations = self.pressure_violations = self.penetration_violations = 0
        self.lows: dict[str, float] = {}
        self.highs: dict[str, float] = {}

    def low(self, key: str, value: float) -> None:
        self.lows[key] = min(self.lows.get(key, math.inf), value)

    def high(self, key: str, value: float) -> None:
        self.highs[key] = max(self.highs.get(key, -math.inf), value)

    def merge(self, other: _Tally) -> None:
        """Add ``other``'s counts and take the extremes of both."""
        for key in _COUNTS:
            setattr(self, key, getattr(self, key) + getattr(other, key))
        for key, value in other.lows.items():
            self.low(key, value)
        for key, value in other.highs.items():
            self.high(key, value)

    def as_dict(self) -> dict[str, Any]:
        per_million = 1e6 / max(self.steps, 1)
        return {"steps": self.steps, "non_finite": self.non_finite,
                "stroke_violations": self.stroke_violations,
                "pressure_violations": self.pressure_violations,
                "penetration_violations": self.penetration_violations,
                "divergence_warnings": self.warnings,
                "diverged_episodes": self.diverged_episodes,
                "diverged_episodes_per_million_steps": self.diverged_episodes * per_million,
                **self.lows, **self.highs}


class _Actions:
    """The three action kinds, one torch generator."""

    def __init__(self, shape: torch.Size, hold_max: int, seed: int):
        self.shape, self.hold_max = shape, hold_max
        self.g = torch.Generator().manual_seed(seed)
        self.held = torch.ones(shape)
        self.left = torch.zeros(shape, dtype=torch.long)

    def _signs(self) -> torch.Tensor:
        return torch.randint(0, 2, self.shape, generator=self.g).float() * 2 - 1

    def draw(self, kind: str) -> torch.Tensor:
        if kind == "random":
            return torch.rand(self.shape, generator=self.g) * 2 - 1
        if kind == "extreme":
            return self._signs()
        expired = self.left <= 0
        self.held = torch.where(expired, self._signs(), self.held)
        self.left = torch.where(expired, torch.randint(1, self.hold_max + 1, self.shape,
                                                       generator=self.g), self.left - 1)
        return self.held.clone()


def _check(tally: _Tally, nxt, cfg: SoakConfig) -> None:
    """Count one step's output (``nxt``: the ``next`` tensordict of N envs)."""
    for value in nxt.values(True, True):
        if value.is_floating_point():
            tally.non_finite += int((~torch.isfinite(value)).sum())
    task = cfg.task
    if task.system == "leg":
        hyd = task.leg.hydraulics
        length = nxt["cylinder_length"]
        tally.low("cylinder_length_min_m", float(length.min()))
        tally.high("cylinder_length_max_m", float(length.max()))
        tol = cfg.stroke_tolerance
        tally.stroke_violations += int(((length < hyd.stroke_min - tol)
                                        | (length > hyd.stroke_max + tol)).sum())
        pressure = torch.cat([nxt["pressure_a"], nxt["pressure_b"]], -1)
        tally.low("pressure_min_mpa", float(pressure.min()) / 1e6)
        tally.high("pressure_max_mpa", float(pressure.max()) / 1e6)
        tol = cfg.pressure_tolerance
        tally.pressure_violations += int(((pressure < -tol)
                                          | (pressure > hyd.relief_pressure + tol)).sum())
        foot_z = nxt["foot_position"][..., 1]
        tally.high("deepest_penetration_mm", -1e3 * float(foot_z.min()))
        tally.penetration_violations += int((foot_z < -cfg.penetration_limit).sum())
        tally.low("foot_x_min_m", float(nxt["foot_position"][..., 0].min()))
    else:
        pogo = task.pogo
        position = nxt["actuator_position"]
        tally.high("actuator_excursion_mm", 1e3 * float(position.abs().max()))
        tally.stroke_violations += int((position.abs() > pogo.stroke / 2
                                        + cfg.stroke_tolerance).sum())
        tally.low("deepest_spring_compression_mm", 1e3 * float(nxt["height"].min()))
        tally.high("apex_max_mm", 1e3 * float(nxt["apex"].max()))


def run_soak(cfg: SoakConfig, out_dir: str | Path) -> dict[str, Any]:
    """Run the soak as configured; writes ``soak.json`` into ``out_dir`` and returns it."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    env = make_env_from_config(cfg.task, num_envs=cfg.num_envs, seed=cfg.seed, engine="batched")
    engine = env.base_env.engine
    actions = _Actions(env.action_spec.shape, cfg.hold_max, cfg.seed)
    per_kind = math.ceil(cfg.steps / len(cfg.kinds) / cfg.num_envs)  # batched steps per kind
    tallies = {kind: _Tally() for kind in cfg.kinds}
    start = time.perf_counter()
    bar = tqdm(total=per_kind * len(cfg.kinds) * cfg.num_envs, unit="step",
               desc=f"soak {cfg.task.name}", disable=not cfg.progress, dynamic_ncols=True)
    td = env.reset()
    with torch.no_grad():
        for kind in cfg.kinds:
            tally = tallies[kind]
            for _ in range(per_kind):
                td["action"] = actions.draw(kind)
                with warnings.catch_warnings(record=True) as caught:
                    warnings.simplefilter("always", RuntimeWarning)
                    out, td = env.step_and_maybe_reset(td)
                tally.warnings += sum("diverged" in str(w.message) for w in caught)
                nxt = out["next"]
                tally.diverged_episodes += int((torch.from_numpy(engine.diverged)
                                                & nxt["terminated"].reshape(-1)).sum())
                tally.steps += cfg.num_envs
                _check(tally, nxt, cfg)
                bar.update(cfg.num_envs)
    bar.close()
    total = _Tally()
    for tally in tallies.values():
        total.merge(tally)
    result = {"task": cfg.task.name, "num_envs": cfg.num_envs, "seed": cfg.seed,
              "wall_time_s": time.perf_counter() - start, "total": total.as_dict(),
              "kinds": {kind: t.as_dict() for kind, t in tallies.items()},
              "must_be_zero": list(MUST_BE_ZERO),
              "passed": all(total.as_dict()[k] == 0 for k in MUST_BE_ZERO)}
    path = out_dir / "soak.json"
    atomic_write_text(path, json.dumps(result, indent=2))
    result["json"] = str(path)
    return result


def format_table(result: dict[str, Any]) -> str:
    rows = {"all": result["total"], **result["kinds"]}
    keys = [k for k in result["total"] if k != "steps"]
    lines = [f"soak {result['task']}: {result['total']['steps']:,} steps, "
             f"{result['wall_time_s']:.0f} s, " + ("passed" if result["passed"] else "FAILED")]
    for name, row in rows.items():
        cells = ", ".join(f"{k}={row[k]:.4g}" if isinstance(row[k], float) else f"{k}={row[k]}"
                          for k in keys if k in row)
        lines.append(f"  {name} ({row['steps']:,} steps): {cells}")
    return "\n".join(lines)


def _main(cfg) -> int:
    from hydra.core.hydra_config import HydraConfig
    from omegaconf import OmegaConf

    from hydraulic_hop.validation import check_known_keys

    check_known_keys(cfg, SoakConfig)
    soak_cfg: SoakConfig = OmegaConf.to_object(cfg)
    result = run_soak(soak_cfg, HydraConfig.get().runtime.output_dir)
    print(format_table(result))
    print(f"wrote {result['json']}")
    if not result["passed"]:
        raise SystemExit(1)
    return 0


def main() -> None:
    import hydra

    from hydraulic_hop.config import CONF_DIR, register_configs
    from hydraulic_hop.validation import exit_on_bad_command_line, exit_on_user_error

    # task=pogo_jump, seed=abc: one line, before Hydra composes
    register_configs()
    exit_on_bad_command_line(CONF_DIR, "soak", SoakConfig)
    hydra.main(version_base="1.3", config_path=str(CONF_DIR),
               config_name="soak")(exit_on_user_error(_main))()


if __name__ == "__main__":
    main()
