"""Environment transforms of the hierarchy (``hrlfd.transforms``), on TorchRL's :class:`~torchrl.envs.Transform`:
the manager's subgoal transition h every k steps, the controller's intrinsic reward, and the k-step segment
rows of the high level; A²'s waypoint schedule (:mod:`.waypoints`) and UOF's option termination (:mod:`.options`)."""

from hrlfd.transforms.options import OptionTermination
from hrlfd.transforms.subgoal import IntrinsicReward, SegmentAggregator, SubgoalTransition
from hrlfd.transforms.waypoints import WaypointSchedule

__all__ = [
    "IntrinsicReward",
    "OptionTermination",
    "SegmentAggregator",
    "SubgoalTransition",
    "WaypointSchedule",
]
