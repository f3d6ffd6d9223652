"""Physical constants of COBRA and its ground: the one place they live.

Each value names its source. "Paper" is Salagame et al., "How Strong a Kick Should be
to Topple Northeastern's Tumbling Robot?" (../shared/paper/cobra-kick-paper.tex).
SI units throughout: m, kg, s, N, rad.
"""

import math

# --- Modules (paper, "Results and Discussion", physical properties paragraph) ---
N_MODULES = 12  # L1 head, L2..L11 body, L12 tail (paper, "COBRA's Hardware Overview")
N_JOINTS = 11  # J_i joins L_i and L_{i+1}

HEAD_LENGTH = 0.175  # m
BODY_LENGTH = 0.191  # m
TAIL_LENGTH = 0.264  # m
HEAD_DIAMETER = 0.10  # m
BODY_DIAMETER = 0.10  # m
TAIL_DIAMETER = 0.14  # m, the payload module "has a diameter of 14 cm"
MODULE_MASS = 0.5  # kg, "Each module weighs 0.5 kg, including the head and tail"

# Diagonal inertias about each module's CoM, kg m^2, in the order (Ixx, Iyy, Izz) the
# paper gives. The paper does not name the long axis; the smallest value belongs to the
# long axis of a slender module, so the module frame has z along the module.
HEAD_INERTIA = (9.2362e-4, 8.70128e-4, 5.79548e-4)
BODY_INERTIA = (8.51775e-4, 8.18543e-4, 5.89313e-4)
TAIL_INERTIA = (22.3399e-4, 21.8196e-4, 13.1895e-4)

# --- Joints and actuators ---
# Alternating yaw/pitch with 6 yaw joints, so J1, J3, ..., J11 are yaw (cobra-facts.md:
# a former lab member's public description; a COBRA thesis says "alternating yawing and
# pitching joints").
FIRST_JOINT_IS_YAW = True
# Each body module carries a Dynamixel XH540-W270-R (COBRA thesis). ROBOTIS e-Manual,
# X540-W270 specifications (XH540-W270 and XM540-W270 share them), at 12 V: gear ratio
# 272.5:1, stall torque 10.6 N m at 4.4 A (2.409 N m/A at the output), no-load speed
# 30 rev/min, backlash 0.25 deg, coreless motor (Maxon for the XH540). In Position
# Control Mode the servo's PID drives the motor's voltage (PWM).
ACTUATOR_EFFORT_LIMIT = 10.6  # N m, stall torque at 12 V (published)
ACTUATOR_VELOCITY_LIMIT = 30.0 * 2.0 * math.pi / 60.0  # rad/s, no-load speed (published)
ACTUATOR_GEAR_RATIO = 272.5  # published
# Not published: the rotor's inertia. 1e-6 kg m^2 is the order of 22-25 mm coreless
# motors (Maxon's catalogue lists 5-11 g cm^2 for that size); estimate. Reflected
# through the gear it is J N^2 = 0.074 kg m^2 at each joint, about 14 times the inertia
# of one module about the joint.
ACTUATOR_ROTOR_INERTIA = 1.0e-6  # kg m^2, estimate
# Not published: the gearbox's friction. 0.3 N m at the output (3 % of stall) is the
# order of the drag of a multi-stage metal spur gearbox of this ratio; estimate.
ACTUATOR_COULOMB_FRICTION = 0.3  # N m, estimate
# The paper gives no joint range. Our choice: +-90 deg, beyond the 60 deg the hexagon
# needs and short of the shells of neighbouring modules meeting.
JOINT_LIMIT = math.radians(90.0)  # rad

# --- Head-tail latch (paper, "Head-tail Locking Mechanism") ---
# How far the head enters the tail's cavity is not given. 5.7 cm is the depth at which
# the paper's module lengths close a hexagon with six 60 deg yaw bends: the latched side
# (tail + head - insertion) then equals a body pair (2 x 19.1 cm). The posture solver
# does not rely on it: it solves for closure at any insertion.
LATCH_INSERTION = TAIL_LENGTH + HEAD_LENGTH - 2.0 * BODY_LENGTH  # m, = 0.057

# --- Tumbling posture (cobra-facts.md, "Tumbling posture"; press photographs) ---
HEXAGON_YAW_ANGLE = math.radians(60.0)  # rad, each of the six yaw joints

# --- The paper's scenario and ground (paper, "Results and Discussion") ---
PAPER_SLOPE_DEG = 10.0
# "ground stiffness of 100 Nm" and "damping of 1e-3 N/(m/s)": read as N/m and N s/m.
# With these a 6 kg robot would sink ~0.6 m, so they are kept as a preset only
# (see docs/ground-models.md).
PAPER_GROUND_STIFFNESS = 100.0  # N/m, as printed ("100 Nm")
PAPER_GROUND_DAMPING = 1e-3  # N s/m
PAPER_TRANSITION_WIDTH = 1e-4  # m, the "transition region width"
PAPER_RELATIVE_TOLERANCE = 1e-3  # the paper's ODE solver
PAPER_MAX_STEP = 0.2  # s

# --- The kick question (paper, figure "force") ---
PAPER_SPIN_RATE = 10.0  # rad/s
PAPER_TILT_DEG = 1.0  # deg
PAPER_SIGMOID_T0 = 1.0  # s, inflection of the tilt sigmoid
# The paper plots "several k" without listing them; these growth rates (1/s) are our
# choice, spanning a tilt taking ~4 s (k = 1) to ~0.2 s (k = 20).
KICK_GROWTH_RATES = (1.0, 2.0, 5.0, 10.0, 20.0)

# --- Environment ---
EARTH_GRAVITY = 9.81  # m/s^2
MOON_GRAVITY = 1.62  # m/s^2, the mission is lunar craters (paper, "Introduction")
