"""
The suite's names, in one place.

Its topics with their message types, its service, the names its nodes report under on
/diagnostics.

A topic's ``name`` is relative, so a node's namespace puts it under that (a second
machine's /hoe2/backhoe/...); ``root`` is where it is in the root namespace, as bags and
tests name it.  Types are by name (:func:`backhoe_ros.messages.message_class` gives the
class), so that this module imports no message package.
"""
from __future__ import annotations

from typing import NamedTuple

from .messages import message_class


def in_namespace(namespace: str, name: str) -> str:
    """Return the absolute name of a relative name in a namespace ('' or '/': the root)."""
    namespace, name = namespace.strip('/'), name.lstrip('/')
    return f'/{namespace}/{name}' if namespace else f'/{name}'


class Topic(NamedTuple):
    """A topic: its name (relative) and its message type ('pkg/msg/Type')."""

    name: str
    msg_type: str

    @property
    def root(self) -> str:
        """Return its name in the root namespace (absolute names as they are)."""
        return in_namespace('', self.name)

    def under(self, namespace: str) -> str:
        """Return its name in a namespace: /namespace/name."""
        return in_namespace(namespace, self.name)

    @property
    def cls(self):
        """Return its message class."""
        return message_class(self.msg_type)


# The machine: what its sensors read, what its valves are told.
CYLINDER_STATE = Topic('backhoe/cylinders/state', 'backhoe_interfaces/msg/CylinderState')
CYLINDER_COMMAND = Topic('backhoe/cylinders/command', 'backhoe_interfaces/msg/CylinderCommand')
ESTOP = Topic('backhoe/estop', 'std_msgs/msg/Bool')
# The kinematics node's view of the machine.
JOINT_STATES = Topic('backhoe/joint_states', 'sensor_msgs/msg/JointState')
BUCKET_STATE = Topic('backhoe/bucket/state', 'backhoe_interfaces/msg/BucketState')
BUCKET_POSE = Topic('backhoe/bucket/pose', 'geometry_msgs/msg/PoseStamped')
MARKERS = Topic('backhoe/markers', 'visualization_msgs/msg/MarkerArray')
# The simulator's ground truth, its soil and its terrain.
SIM_JOINT_STATES = Topic('backhoe/sim/joint_states', 'sensor_msgs/msg/JointState')
SIM_BUCKET_STATE = Topic('backhoe/sim/bucket/state', 'backhoe_interfaces/msg/BucketState')
BUCKET_LOAD = Topic('backhoe/sim/bucket_load', 'backhoe_interfaces/msg/BucketLoad')
TERRAIN = Topic('backhoe/sim/terrain', 'sensor_msgs/msg/PointCloud2')
RESET_TERRAIN = 'backhoe/sim/reset_terrain'  # service, std_srvs/srv/Trigger
# The operator's side: the stylus, the deadman, the force back, the gamepad.
HAPTIC_POSE = Topic('haptic/pose', 'geometry_msgs/msg/PoseStamped')
HAPTIC_ENABLE = Topic('haptic/enable', 'std_msgs/msg/Bool')
FORCE_FEEDBACK = Topic('haptic/force_feedback', 'geometry_msgs/msg/WrenchStamped')
JOY = Topic('joy', 'sensor_msgs/msg/Joy')
JOY_FEEDBACK = Topic('joy/set_feedback', 'sensor_msgs/msg/JoyFeedbackArray')
# The teleop's target, the soil's part of its force, its grade, the simulated operator's
# intent (for plots and figures).
TELEOP_TARGET = Topic('backhoe/teleop/target', 'backhoe_interfaces/msg/BucketState')
GRADE = Topic('backhoe/teleop/grade', 'visualization_msgs/msg/Marker')
TELEOP_SOIL = Topic('backhoe/teleop/soil_force', 'geometry_msgs/msg/WrenchStamped')
OPERATOR_INTENT = Topic('backhoe/operator/intent', 'backhoe_interfaces/msg/BucketState')
# Everyone's.
DIAGNOSTICS = Topic('/diagnostics', 'diagnostic_msgs/msg/DiagnosticArray')
CLOCK = Topic('/clock', 'rosgraph_msgs/msg/Clock')

# The machine's side of a link (backhoe_teleop link): the namespace its topics are in.
MACHINE_SIDE = 'machine'

# The names the nodes' statuses carry on /diagnostics.
STATUS_TELEOP = 'backhoe_teleop: teleop'
STATUS_LINK = 'backhoe_teleop: link'
STATUS_SIM = 'backhoe_dynamics: dynamics_sim'
STATUS_KINEMATICS = 'backhoe_kinematics: cylinder_to_joint'
