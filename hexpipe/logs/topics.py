"""Topic names of a hexpipe recording (the runtime writes them, compare reads them)."""

from __future__ import annotations

JOINT_STATES = "/joint_states"  # sensor_msgs/msg/JointState, measured (servo readback)
JOINT_COMMANDS = "/joint_commands"  # sensor_msgs/msg/JointState, commanded targets
IMU = "/imu"  # sensor_msgs/msg/Imu, accel with gravity as the IMU reports it
TF = "/tf"  # tf2_msgs/msg/TFMessage: every joint's transform, from /joint_states
TF_STATIC = "/tf_static"  # tf2_msgs/msg/TFMessage, once: the fixed frames (feet, imu)
ROBOT_DESCRIPTION = "/robot_description"  # std_msgs/msg/String, once: the URDF

OBSERVATION = "/hexpipe/observation"  # JSON: the policy's observation vector and its parts
ACTION = "/hexpipe/action"  # JSON: the policy's raw action and the mapped CPG command
CPG_STATE = "/hexpipe/cpg_state"  # JSON: oscillator states, gait parameters
SAFETY = "/hexpipe/safety"  # JSON: safety monitor state, trips and their reasons
GROUND_TRUTH = "/hexpipe/ground_truth"  # JSON, sim only: world position/velocity, contacts
# JSON, one per /joint_states message (same stamp): when each joint's reading was taken, as
# offsets from that message's header stamp (the oldest reading). Round-robin bus reads.
JOINT_READ_STAMPS = "/hexpipe/joint_read_stamps"
TERRAIN = "/hexpipe/terrain"  # JSON: classifier decision (label, probabilities, active policy)

HEXPIPE_JSON_TOPICS: tuple[str, ...] = (OBSERVATION, ACTION, CPG_STATE, SAFETY, GROUND_TRUTH,
                                         JOINT_READ_STAMPS, TERRAIN)
