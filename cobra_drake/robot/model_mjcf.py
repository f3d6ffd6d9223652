"""The same COBRA model as MJCF, for the MuJoCo benchmark peer (benchmarks/).

Generated from the same ModelConfig and scenario values as the SDF: module frames at
the module centres with z along the chain, joints at the interfaces, J01 yaw about x,
the latch as a weld equality at the same plug/socket pose, the same inclined plane,
friction and PD gains (position actuators clamped at the effort limit). MuJoCo is not a
dependency of the package; this module only writes XML.

The gearmotor (`model.actuator`, docs/actuators.md) by MuJoCo's own means, as the Drake
model has it by Drake's: the rotor's inertia reflected through the gear (J N^2) as the
joint's `armature` (added to the joint's diagonal of the mass matrix, as
`drake:rotor_inertia` with `drake:gear_ratio` is), the back EMF and any viscous friction
as joint `damping` (ModelConfig.damping(), the plant's), the gear's Coulomb friction as
`frictionloss` (MuJoCo's dry friction, a constraint, where the drive has the smooth
c tanh(w / friction_velocity)), and the voltage limit as the position servo's
`forcerange` at the stall torque. The "current" drive (a speed-dependent torque band)
has no MuJoCo counterpart: it is refused.
"""

from __future__ import annotations

import math

from cobra_drake.config import ScenarioConfig
from cobra_drake.errors import ConfigError
from cobra_drake.robot.model import JOINT_NAMES, joint_is_yaw, modules


def _f(x: float) -> str:
    return f"{x:.9g}"


def generate_mjcf(
    config: ScenarioConfig, timestep: float = 1e-3, contact_timeconst: float = 0.005
) -> str:
    """MJCF of the paper's scenario: robot, latch, slope, gravity, friction, PD gains.

    `contact_timeconst` (s) sets MuJoCo's contact softness (solref); MuJoCo needs it
    at least twice the time step, so it is raised to that when smaller."""
    config.validate()
    m = config.model
    a = m.actuator
    if a.drive == "current":
        raise ConfigError("model.actuator.drive: 'current' has no MJCF counterpart (use voltage)")
    armature = a.rotor_inertia * a.gear_ratio**2
    mods = modules(m)
    tc = max(contact_timeconst, 2 * timestep)
    weld_tc = 2 * timestep
    limit = math.radians(m.joint_limit_deg)
    lines = [
        '<mujoco model="cobra">',
        '  <compiler angle="radian"/>',
        f'  <option timestep="{_f(timestep)}" gravity="0 0 {_f(-config.environment.gravity)}" '
        f'integrator="implicitfast" cone="elliptic"/>',
        "  <default>",
        f'    <geom condim="3" friction="{_f(config.contact.mu_dynamic)} 0 0" '
        f'solref="{_f(tc)} 1" contype="1" conaffinity="0"/>',
        "  </default>",
        "  <worldbody>",
        f'    <geom name="ground" type="plane" size="0 0 1" contype="0" conaffinity="1" '
        f'euler="0 {_f(math.radians(config.environment.slope_deg))} 0"/>',
    ]
    indent = "    "
    for k, mod in enumerate(mods):
        if k == 0:
            pos = "0 0 0"
        else:
            pos = f"0 0 {_f((mods[k - 1].length + mod.length) / 2)}"
        lines.append(f'{indent}<body name="{mod.name}" pos="{pos}">')
        inner = indent + "  "
        if k == 0:
            lines.append(f'{inner}<freejoint name="base"/>')
        else:
            axis = "1 0 0" if joint_is_yaw(k - 1) else "0 1 0"
            lines.append(
                f'{inner}<joint name="{JOINT_NAMES[k - 1]}" type="hinge" axis="{axis}" '
                f'pos="0 0 {_f(-mod.length / 2)}" range="{_f(-limit)} {_f(limit)}" '
                f'damping="{_f(m.damping())}" armature="{_f(armature)}" '
                f'frictionloss="{_f(a.coulomb_friction)}"/>'
            )
        ixx, iyy, izz = mod.inertia
        lines.append(
            f'{inner}<inertial pos="0 0 0" mass="{_f(mod.mass)}" '
            f'diaginertia="{_f(ixx)} {_f(iyy)} {_f(izz)}"/>'
        )
        lines.append(
            f'{inner}<geom name="{mod.name}_shell" type="cylinder" '
            f'size="{_f(mod.diameter / 2)} {_f(mod.length / 2)}" mass="0"/>'
        )
        indent = inner
    for k in range(len(mods) - 1, -1, -1):
        indent = "    " + "  " * k
        lines.append(f"{indent}</body>")
    head, tail = mods[0], mods[-1]
    # Latched: L01's frame sits at z = l12/2 + l1/2 - insertion in L12's frame.
    offset = tail.length / 2 + head.length / 2 - m.latch_insertion
    k = config.controller
    lines += [
        "  </worldbody>",
        "  <equality>",
        f'    <weld name="latch" body1="{tail.name}" body2="{head.name}" '
        f'relpose="0 0 {_f(offset)} 1 0 0 0" solref="{_f(weld_tc)} 1"/>',
        "  </equality>",
        "  <actuator>",
    ]
    for name in JOINT_NAMES:
        lines.append(
            f'    <position name="{name}" joint="{name}" kp="{_f(k.kp)}" kv="{_f(k.kd)}" '
            f'forcelimited="true" forcerange="{_f(-m.effort_limit)} {_f(m.effort_limit)}"/>'
        )
    lines += ["  </actuator>", "</mujoco>", ""]
    return "\n".join(lines)


__all__ = ["generate_mjcf"]
