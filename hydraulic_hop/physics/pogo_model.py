"""The pogo stick of paper B (docs/design.md, 1b) as MJCF: a rod on a vertical slide joint
(``height``) and the actuator mass sliding along it (``actuator``). The spring, damper and actuator
law are applied by physics/pogo_kernel.py; tasks/pogo.py is the dm_control task."""

from __future__ import annotations

from hydraulic_hop.config import PogoConfig

# Drawing sizes only; the physics uses point masses along one axis.
_ROD_RADIUS = 0.01
_ACTUATOR_HALF_SIZE = 0.03


def pogo_mjcf(cfg: PogoConfig) -> str:
    """MJCF of the pogo stick: rod on a vertical slide joint, actuator sliding along the rod."""
    return f"""
<mujoco model="pogo_stick">
  <option timestep="{cfg.physics_timestep}" gravity="0 0 {-cfg.gravity}" integrator="Euler"/>
  <default><geom contype="0" conaffinity="0"/></default>
  <worldbody>
    <geom name="ground" type="plane" size="0.5 0.5 0.01" rgba="0.4 0.4 0.4 1"/>
    <body name="rod">
      <joint name="height" type="slide" axis="0 0 1"/>
      <geom name="rod" type="capsule" fromto="0 0 0 0 0 {cfg.rod_length}" size="{_ROD_RADIUS}"
            mass="{cfg.rod_mass}"/>
      <body name="actuator" pos="0 0 {cfg.rod_length / 2}">
        <joint name="actuator" type="slide" axis="0 0 1"/>
        <geom name="actuator" type="box" size="{_ACTUATOR_HALF_SIZE} {_ACTUATOR_HALF_SIZE} 0.01"
              mass="{cfg.actuator_mass}"/>
      </body>
    </body>
  </worldbody>
</mujoco>
"""


def start_state(cfg: PogoConfig) -> tuple[float, float, float, float]:
    """An episode's first (height, height velocity, actuator position, actuator velocity):
    paper B's rest on the static deflection with the actuator at mid-stroke, moved by the
    config's start offsets (all 0 by default). The dm task and the batched engine both start
    from it."""
    return (-cfg.static_deflection + cfg.start_height, cfg.start_velocity,
            cfg.start_actuator_position, 0.0)
