# python -m hydraulic_hop.soak task=leg_obstacles steps=1000000
# Drives a task's batched envs with random, bang-bang and extreme actions and counts NaNs,
# stroke and pressure excursions, ground penetration and divergences (hydraulic_hop/tools/soak.py).
# Schema (types and ranges): SoakConfig in hydraulic_hop/config/soak.py.
defaults:
  - soak_schema
  - task: pogo_single
  - _self_
  - override hydra/job_logging: stdout

steps: 100000
num_envs: 64
kinds: [random, bang_bang, extreme]
hold_max: 20            # bang_bang: each +-1 held for 1..hold_max steps
seed: 0
progress: true
debug: false            # true: user errors show their traceback (HYDRA_FULL_ERROR=1 too)
stroke_tolerance: 0.001     # m past the cylinder stroke 0.201-0.261 m (the end stops are soft)
pressure_tolerance: 1.0e6   # Pa past [0, relief] counted (reported, not gated: the relief valves are proportional)
penetration_limit: 0.005    # m: deeper foot penetrations are counted (reported, not gated)

hydra:
  run:
    dir: outputs/soak/${now:%Y-%m-%d}/${now:%H-%M-%S}_${task.name}_${run_id:}
  job:
    chdir: false
