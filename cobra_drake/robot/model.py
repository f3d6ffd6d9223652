"""The parametric COBRA model: a typed ModelConfig in, SDF with Drake extensions out.

Frames. Every module L1 (head) .. L12 (tail) has its frame at its geometric centre,
which is also its CoM: z along the chain from head to tail (the long axis, whose
moment the paper gives as Izz), x dorsal, y lateral. Joint J_i sits at the interface
between L_i and L_{i+1}; yaw joints turn about x, pitch joints about y. At q = 0 the
chain is straight along the model's z axis.

The latch. Frame `latch_socket` on L12 is the mouth of the tail's cavity; frame
`latch_plug` on L1 is the point of the head that sits in that mouth when the head is
inserted `latch_insertion` deep. Latched means the two frames coincide (a weld).

`python -m cobra_drake.robot.model` or `cobra-drake model --out FILE` writes the SDF; the
checked-in models/sdf/cobra.sdf is the output for the defaults (a test proves it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from cobra_drake import constants as C
from cobra_drake.config import ContactConfig, ModelConfig

MODEL_NAME = "cobra"
MODEL_URL = "package://cobra_drake/models/sdf/cobra.sdf"
# Resources ship inside the package (package data of the wheel): package.xml makes
# package://cobra_drake/... resolve to this folder.
PACKAGE_DIR = Path(__file__).resolve().parents[1]
MODEL_PATH = PACKAGE_DIR / "models" / "sdf" / "cobra.sdf"
PACKAGE_XML = PACKAGE_DIR / "package.xml"

MODULE_NAMES = [f"L{i:02d}" for i in range(1, C.N_MODULES + 1)]
JOINT_NAMES = [f"J{i:02d}" for i in range(1, C.N_JOINTS + 1)]


def joint_is_yaw(index: int) -> bool:
    """True for yaw joints. `index` is 0-based (J1 is 0); J1, J3, ..., J11 are yaw."""
    return (index % 2 == 0) == C.FIRST_JOINT_IS_YAW


YAW_JOINTS = [i for i in range(C.N_JOINTS) if joint_is_yaw(i)]
PITCH_JOINTS = [i for i in range(C.N_JOINTS) if not joint_is_yaw(i)]


@dataclass(frozen=True)
class Module:
    """One module's geometry and mass properties (SI units)."""

    name: str
    kind: str  # "head", "body" or "tail"
    length: float
    diameter: float
    mass: float
    inertia: tuple[float, float, float]


def modules(m: ModelConfig) -> list[Module]:
    """The 12 modules, head first."""
    out = [
        Module("L01", "head", m.head_length, m.head_diameter, m.head_mass, tuple(m.head_inertia))
    ]
    for i in range(2, C.N_MODULES):
        out.append(
            Module(
                f"L{i:02d}",
                "body",
                m.body_length,
                m.body_diameter,
                m.body_mass,
                tuple(m.body_inertia),
            )
        )
    out.append(
        Module("L12", "tail", m.tail_length, m.tail_diameter, m.tail_mass, tuple(m.tail_inertia))
    )
    return out


def total_mass(m: ModelConfig) -> float:
    """Total mass, kg."""
    return sum(mod.mass for mod in modules(m))


_COLORS = {
    "head": "0.95 0.55 0.1 1",
    "tail": "0.15 0.35 0.8 1",
    "body0": "0.55 0.57 0.6 1",
    "body1": "0.35 0.37 0.4 1",
}


def _fmt(x: float) -> str:
    return f"{x:.9g}"


def _proximity(c: ContactConfig) -> str:
    return f"""        <drake:proximity_properties>
          <drake:mu_dynamic>{_fmt(c.mu_dynamic)}</drake:mu_dynamic>
          <drake:mu_static>{_fmt(c.mu_static)}</drake:mu_static>
          <drake:point_contact_stiffness>{_fmt(c.point_stiffness)}</drake:point_contact_stiffness>
          <drake:hunt_crossley_dissipation>{_fmt(c.hunt_crossley_dissipation)}</drake:hunt_crossley_dissipation>
          <drake:relaxation_time>{_fmt(c.relaxation_time)}</drake:relaxation_time>
          <drake:rigid_hydroelastic/>
          <drake:mesh_resolution_hint>{_fmt(c.mesh_resolution_hint)}</drake:mesh_resolution_hint>
        </drake:proximity_properties>"""


def _link(mod: Module, z: float, color: str, contact: ContactConfig) -> str:
    ixx, iyy, izz = mod.inertia
    r = mod.diameter / 2
    # A dorsal stripe makes the module's roll visible in Meshcat.
    stripe = f"{_fmt(0.3 * r)} {_fmt(0.3 * r)} {_fmt(0.8 * mod.length)}"
    return f"""    <link name="{mod.name}">
      <pose>0 0 {_fmt(z)} 0 0 0</pose>
      <inertial>
        <mass>{_fmt(mod.mass)}</mass>
        <inertia>
          <ixx>{_fmt(ixx)}</ixx><iyy>{_fmt(iyy)}</iyy><izz>{_fmt(izz)}</izz>
          <ixy>0</ixy><ixz>0</ixz><iyz>0</iyz>
        </inertia>
      </inertial>
      <visual name="shell">
        <geometry><cylinder><radius>{_fmt(r)}</radius><length>{_fmt(mod.length)}</length></cylinder></geometry>
        <material><diffuse>{color}</diffuse></material>
      </visual>
      <visual name="stripe">
        <pose>{_fmt(r)} 0 0 0 0 0</pose>
        <geometry><box><size>{stripe}</size></box></geometry>
        <material><diffuse>0.9 0.9 0.2 1</diffuse></material>
      </visual>
      <collision name="shell">
        <geometry><cylinder><radius>{_fmt(r)}</radius><length>{_fmt(mod.length)}</length></cylinder></geometry>
{_proximity(contact)}
      </collision>
    </link>
"""


def _joint(index: int, parent: Module, child: Module, m: ModelConfig) -> str:
    axis = "1 0 0" if joint_is_yaw(index) else "0 1 0"
    kind = "yaw" if joint_is_yaw(index) else "pitch"
    limit = math.radians(m.joint_limit_deg)
    a = m.actuator
    # Drake clamps actuation at the effort limit: the drive's torque plus its friction.
    effort = m.effort_limit + a.coulomb_friction
    rotor = ""
    if a.rotor_inertia > 0:  # reflected inertia J N^2 on the joint's diagonal of M
        rotor = (
            f"\n      <drake:rotor_inertia>{_fmt(a.rotor_inertia)}</drake:rotor_inertia>"
            f"\n      <drake:gear_ratio>{_fmt(a.gear_ratio)}</drake:gear_ratio>"
        )
    return f"""    <joint name="{JOINT_NAMES[index]}" type="revolute">
      <!-- {kind}: between {parent.name} and {child.name}, at their interface -->
      <parent>{parent.name}</parent>
      <child>{child.name}</child>
      <pose relative_to="{child.name}">0 0 {_fmt(-child.length / 2)} 0 0 0</pose>
      <axis>
        <xyz>{axis}</xyz>
        <limit>
          <lower>{_fmt(-limit)}</lower><upper>{_fmt(limit)}</upper>
          <effort>{_fmt(effort)}</effort><velocity>{_fmt(m.velocity_limit)}</velocity>
        </limit>
        <dynamics><damping>{_fmt(m.damping())}</damping></dynamics>
      </axis>{rotor}
    </joint>
"""


def generate_sdf(m: ModelConfig | None = None, contact: ContactConfig | None = None) -> str:
    """The COBRA model as an SDF string. Raises ConfigError for impossible geometry."""
    m = m or ModelConfig()
    contact = contact or ContactConfig()
    m.validate()
    mods = modules(m)
    parts = [
        f"""<?xml version="1.0"?>
<!-- Generated by cobra_drake.robot.model (cobra-drake model); do not edit by hand.
     COBRA: 12 modules L01 (head) .. L12 (tail), 11 revolute joints J01 .. J11
     alternating yaw (x) and pitch (y), J01 yaw. Module frames: z along the chain
     (head to tail), x dorsal; each frame at the module's centre and CoM.
     Masses, lengths, diameters and inertias: the paper, "Results and Discussion".
     Effort limit {_fmt(m.effort_limit)} N m: Dynamixel XH540-W270-R stall torque at 12 V
     (plus the gear friction); damping, rotor inertia and gear ratio: the gearmotor model
     (model.actuator, README "Actuators"). -->
<sdf version="1.9" xmlns:drake="http://drake.mit.edu">
  <model name="{MODEL_NAME}">
"""
    ]
    z = 0.0
    for k, mod in enumerate(mods):
        z += mod.length / 2 if k == 0 else (mods[k - 1].length + mod.length) / 2
        color = _COLORS[mod.kind] if mod.kind != "body" else _COLORS[f"body{k % 2}"]
        parts.append(_link(mod, z, color, contact))
    for k in range(C.N_JOINTS):
        parts.append(_joint(k, mods[k], mods[k + 1], m))
    head, tail = mods[0], mods[-1]
    parts.append(f"""    <!-- Head-tail latch: latched, latch_plug (on the head) coincides with
         latch_socket (the mouth of the tail's cavity). -->
    <frame name="latch_socket" attached_to="{tail.name}">
      <pose relative_to="{tail.name}">0 0 {_fmt(tail.length / 2)} 0 0 0</pose>
    </frame>
    <frame name="latch_plug" attached_to="{head.name}">
      <pose relative_to="{head.name}">0 0 {_fmt(-head.length / 2 + m.latch_insertion)} 0 0 0</pose>
    </frame>
  </model>
</sdf>
""")
    return "".join(parts)


def write_sdf(path: str | Path, m: ModelConfig | None = None) -> Path:
    """Writes `generate_sdf(m)` to `path` and returns it."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(generate_sdf(m))
    return path


if __name__ == "__main__":
    print(write_sdf(MODEL_PATH))
