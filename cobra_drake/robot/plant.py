"""COBRA in a MultibodyPlant: the model, its head-tail latch, and the inclined ground.

World frame W: z is true vertical. The ground frame G is W turned about y by the
slope, so G's x points downhill and G's z is the ground normal.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field

import numpy as np
from pydrake.common.eigen_geometry import AngleAxis
from pydrake.geometry import (
    AddCompliantHydroelasticProperties,
    AddCompliantHydroelasticPropertiesForHalfSpace,
    AddContactMaterial,
    AddRigidHydroelasticProperties,
    Box,
    CollisionFilterDeclaration,
    GeometrySet,
    HalfSpace,
    ProximityProperties,
    RoleAssign,
)
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import (
    AddMultibodyPlant,
    BaseBodyJointType,
    CoulombFriction,
    MultibodyPlant,
    MultibodyPlantConfig,
)
from pydrake.multibody.tree import ModelInstanceIndex, WeldJoint

from cobra_drake.config import ContactConfig, EnvironmentConfig, ModelConfig
from cobra_drake.robot.model import (
    JOINT_NAMES,
    MODEL_URL,
    MODULE_NAMES,
    PACKAGE_XML,
    generate_sdf,
)


class _NoDeformableHalfSpaceWarning(logging.Filter):
    """Drake warns that half-spaces take no part in deformable contact; none is modelled."""

    def filter(self, record):
        return "half spaces are not currently supported for deformable" not in record.getMessage()


logging.getLogger("drake").addFilter(_NoDeformableHalfSpaceWarning())


def ground_frame(slope_deg: float) -> RigidTransform:
    """X_WG: G's x is downhill, G's z the ground normal; the origin lies on the ground."""
    return RigidTransform(RotationMatrix.MakeYRotation(math.radians(slope_deg)), [0, 0, 0])


def add_cobra(plant: MultibodyPlant, model: ModelConfig | None = None) -> ModelInstanceIndex:
    """Adds the COBRA model: the checked-in SDF for the paper's defaults (found through
    package://cobra_drake), else the same generator's output for `model`."""
    parser = Parser(plant)
    parser.package_map().AddPackageXml(str(PACKAGE_XML))
    if model is None or model == ModelConfig():
        (instance,) = parser.AddModels(url=MODEL_URL)
    else:
        (instance,) = parser.AddModelsFromString(generate_sdf(model), "sdf")
    return instance


def latch_frames(plant: MultibodyPlant, instance: ModelInstanceIndex):
    """(socket frame on the tail, plug frame on the head)."""
    return (
        plant.GetFrameByName("latch_socket", instance),
        plant.GetFrameByName("latch_plug", instance),
    )


def add_latch(plant: MultibodyPlant, instance: ModelInstanceIndex):
    """Welds the head's plug to the tail's socket (call before Finalize). Returns the
    constraint id; `plant.SetConstraintActiveStatus(context, id, False)` unlatches."""
    socket, plug = latch_frames(plant, instance)
    return plant.AddWeldConstraint(
        socket.body(), socket.GetFixedPoseInBodyFrame(), plug.body(), plug.GetFixedPoseInBodyFrame()
    )


def add_ground(plant: MultibodyPlant, env: EnvironmentConfig) -> RigidTransform:
    """Adds the inclined ground's visual (a thin box: Meshcat draws no half-space) and
    sets gravity. Call before Finalize. Its collision geometry is the ground law's
    (`add_ground_collision` for Drake's contact). Returns X_WG."""
    X_WG = ground_frame(env.slope_deg)
    start, end = -5.0, GROUND_LANE_LENGTH - 5.0  # m along the fall line
    X_GV = RigidTransform([(start + end) / 2, 0, -0.005])
    plant.RegisterVisualGeometry(
        plant.world_body(),
        X_WG @ X_GV,
        Box(end - start, 8.0, 0.01),
        "ground_visual",
        np.array([0.55, 0.5, 0.42, 1.0]),
    )
    # Distance marks across the lane every metre (every fifth wider and darker): the
    # recording's sense of motion and scale.
    for k, x in enumerate(np.arange(0.0, end, 1.0)):
        wide = k % 5 == 0
        plant.RegisterVisualGeometry(
            plant.world_body(),
            X_WG @ RigidTransform([x, 0.0, 0.0005]),
            Box(0.06 if wide else 0.02, 8.0, 0.001),
            f"ground_mark_{k}",
            np.array([0.2, 0.2, 0.2, 1.0] if wide else [0.4, 0.38, 0.33, 1.0]),
        )
    plant.mutable_gravity_field().set_gravity_vector([0, 0, -env.gravity])
    return X_WG


GROUND_LANE_LENGTH = 125.0  # m of drawn ground: the fastest runs cover tens of metres


def add_ground_collision(
    plant: MultibodyPlant,
    X_WG: RigidTransform,
    contact: ContactConfig,
    depth: float = 0.0,
    extent: tuple[float, float, float] | None = None,
) -> None:
    """The ground as a half-space with the scenario's materials, for Drake's point or
    hydroelastic contact, its surface `depth` m below the ground plane (a terrain's
    deepest crack floor; 0: the plane itself). With `extent` (x0, x1, width in m, the
    ground frame) a box over that area instead, as stiff under hydroelastic contact as
    the half-space (twice the slab thickness: its pressure peaks at its mid-plane).
    Call before Finalize."""
    X_WH = X_WG @ RigidTransform([0.0, 0.0, -depth]) if depth else X_WG
    if extent is None:
        plant.RegisterCollisionGeometry(
            plant.world_body(), X_WH, HalfSpace(), "ground", ground_properties(contact)
        )
        return
    x0, x1, width = extent
    thickness = 2.0 * contact.ground_slab_thickness
    plant.RegisterCollisionGeometry(
        plant.world_body(),
        X_WH @ RigidTransform([(x0 + x1) / 2, 0.0, -thickness / 2]),
        Box(x1 - x0, width, thickness),
        "ground",
        feature_properties(contact, thickness),
    )


# Drake combines the two sides of a contact: point stiffnesses in series, SAP's
# relaxation times added, friction by 2 mu1 mu2 / (mu1 + mu2). Giving both sides these
# values makes the config's numbers the effective ones.
def _material(contact: ContactConfig) -> dict:
    return dict(
        dissipation=contact.hunt_crossley_dissipation,
        point_stiffness=2.0 * contact.point_stiffness,
        friction=CoulombFriction(contact.mu_static, contact.mu_dynamic),
    )


def ground_properties(contact: ContactConfig) -> ProximityProperties:
    """Proximity properties of the ground: compliant for hydroelastic contact."""
    props = ProximityProperties()
    AddContactMaterial(properties=props, **_material(contact))
    props.AddProperty("material", "relaxation_time", contact.relaxation_time / 2.0)
    AddCompliantHydroelasticPropertiesForHalfSpace(
        contact.ground_slab_thickness, contact.hydroelastic_modulus, props
    )
    return props


def feature_properties(contact: ContactConfig, resolution_hint: float) -> ProximityProperties:
    """Proximity properties of a terrain feature (a box or an ellipsoid): the ground's
    materials; under hydroelastic contact compliant (tessellated to `resolution_hint`
    m) against the rigid shells."""
    props = ProximityProperties()
    AddContactMaterial(properties=props, **_material(contact))
    props.AddProperty("material", "relaxation_time", contact.relaxation_time / 2.0)
    if contact.model == "hydroelastic":  # (a compliant mesh per rock costs memory and time)
        AddCompliantHydroelasticProperties(resolution_hint, contact.hydroelastic_modulus, props)
    return props


def robot_properties(contact: ContactConfig) -> ProximityProperties:
    """Proximity properties of each module's shell: rigid for hydroelastic contact
    (a compliant ground against rigid shells is the supported and cheap pairing)."""
    props = ProximityProperties()
    AddContactMaterial(properties=props, **_material(contact))
    props.AddProperty("material", "relaxation_time", contact.relaxation_time / 2.0)
    AddRigidHydroelasticProperties(contact.mesh_resolution_hint, props)
    return props


def configure_robot_geometry(plant: MultibodyPlant, scene_graph, instance, contact: ContactConfig):
    """Gives the robot's collision shapes the scenario's materials and filters the
    robot's self-contact (the latched head overlaps the tail by design; only ground
    contact is modelled)."""
    inspector = scene_graph.model_inspector()
    props = robot_properties(contact)
    ids = []
    for name in MODULE_NAMES:
        for gid in plant.GetCollisionGeometriesForBody(plant.GetBodyByName(name, instance)):
            scene_graph.AssignRole(plant.get_source_id(), gid, props, RoleAssign.kReplace)
            ids.append(gid)
    assert all(inspector.GetProximityProperties(g) is not None for g in ids)
    scene_graph.collision_filter_manager().Apply(
        CollisionFilterDeclaration().ExcludeWithin(GeometrySet(ids))
    )
    return ids


def cobra_parts(plant: MultibodyPlant, instance):
    """(bodies L01..L12, joints J01..J11)."""
    bodies = [plant.GetBodyByName(n, instance) for n in MODULE_NAMES]
    joints = [plant.GetJointByName(n, instance) for n in JOINT_NAMES]
    return bodies, joints


def weld_joints(plant: MultibodyPlant, instance, q_joints) -> None:
    """Replaces every joint J01..J11 by a weld at the angles `q_joints` (rad) and drops
    the actuators: the rigid loop. Call before Finalize."""
    _, joints = cobra_parts(plant, instance)
    for index in plant.GetJointActuatorIndices():  # (the instance overload is empty here)
        plant.RemoveJointActuator(plant.get_joint_actuator(index))
    for joint, q in zip(joints, q_joints):
        X_PF = joint.frame_on_parent().GetFixedPoseInBodyFrame()
        X_CM = joint.frame_on_child().GetFixedPoseInBodyFrame()
        X_FM = RigidTransform(AngleAxis(q, np.asarray(joint.revolute_axis())), np.zeros(3))
        parent, child, name = joint.parent_body(), joint.child_body(), joint.name()
        plant.RemoveJoint(joint)
        plant.AddJoint(
            WeldJoint(name, parent.body_frame(), child.body_frame(), X_PF @ X_FM @ X_CM.inverse())
        )


@dataclass
class RobotPlant:
    """A finalized plant holding COBRA, and handles into it."""

    plant: MultibodyPlant
    instance: ModelInstanceIndex
    scene_graph: object | None = None  # with a builder
    latch_id: object | None = None  # the weld constraint's id, when latched
    X_WG: RigidTransform = field(default_factory=RigidTransform)  # the ground frame
    # m below the ground plane of the lowest ground surface (a terrain's crack floors
    # lower the half-space): the divergence monitor allows sinking that much deeper.
    floor_depth: float = 0.0
    # (x0, x1, width) m in the ground frame: the ground's collision shape is a box over
    # it rather than a half-space: Drake 1.58 crashes (segfault) creating a context with
    # a half-space carrying hydroelastic properties beside about a hundred anchored
    # shapes (docs/terrain.md).
    ground_extent: tuple[float, float, float] | None = None

    def parts(self):
        """(bodies L01..L12, joints J01..J11); no joints once welded."""
        return cobra_parts(self.plant, self.instance)


BASE_JOINTS = {
    "quaternion": BaseBodyJointType.kQuaternionFloatingJoint,
    "rpy": BaseBodyJointType.kRpyFloatingJoint,
}


def make_plant(
    model: ModelConfig | None = None,
    *,
    builder=None,
    config: MultibodyPlantConfig | None = None,
    environment: EnvironmentConfig | None = None,
    contact: ContactConfig | None = None,
    latched: bool = False,
    base_joint: str = "quaternion",
    welded_posture=None,
    add_geometry=(),
) -> RobotPlant:
    """The one factory of COBRA plants, finalized.

    - `builder`: the plant and a SceneGraph are added to it (`config`, a
      MultibodyPlantConfig, says how: discrete or continuous, contact model); without
      one, a lone continuous plant (kinematics, posture solving, energy, momentum).
    - `environment`: the inclined ground's visual and its gravity; without it no
      ground and no gravity (free space).
    - `contact`: the robot's shell materials, self-contact filtered (needs `builder`).
    - `latched`: the head-tail weld (its id in `latch_id`).
    - `base_joint`: "quaternion" (Drake's default) or "rpy" (roll-pitch-yaw angles, the
      paper's q_H).
    - `welded_posture`: joint angles (rad) at which every joint becomes a weld: the
      rigid loop, without actuators.
    - `add_geometry`: callables f(robot) run once the robot is in the plant and
      `robot.X_WG` is known, before the ground's visual (add-ons register their
      geometry there: the ground's collision shape, terrain).
    """
    if builder is not None:
        plant, scene_graph = AddMultibodyPlant(
            config or MultibodyPlantConfig(time_step=0.0), builder
        )
        plant.set_name("plant")
        scene_graph.set_name("scene_graph")
    else:
        plant = MultibodyPlant(config.time_step if config else 0.0)
        scene_graph = None
    plant.SetBaseBodyJointType(BASE_JOINTS[base_joint])
    instance = add_cobra(plant, model)
    robot = RobotPlant(plant, instance, scene_graph)
    if environment is not None:
        robot.X_WG = ground_frame(environment.slope_deg)
    for callback in add_geometry:
        callback(robot)
    if environment is not None:
        add_ground(plant, environment)
    else:
        plant.mutable_gravity_field().set_gravity_vector([0, 0, 0])
    if latched:
        robot.latch_id = add_latch(plant, instance)
    if welded_posture is not None:
        weld_joints(plant, instance, welded_posture)
    if contact is not None:
        configure_robot_geometry(plant, scene_graph, instance, contact)
    plant.Finalize()
    return robot


def cylinder_dimensions(plant, scene_graph, bodies) -> tuple[np.ndarray, np.ndarray]:
    """(lengths, radii) in m of each body's collision cylinder (its first collision
    geometry), for `kinematics.lowest_points`."""
    inspector = scene_graph.model_inspector()
    shapes = [inspector.GetShape(plant.GetCollisionGeometriesForBody(b)[0]) for b in bodies]
    return (
        np.array([shape.length() for shape in shapes]),
        np.array([shape.radius() for shape in shapes]),
    )
