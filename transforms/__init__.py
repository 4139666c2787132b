"""Environment transforms of the hierarchy (``hrlfd.transforms``), on TorchRL's :class:`~torchrl.envs.Transform`:
the manager's subgoal transition h every k steps, the controller's intrinsic reward, and the k-step segment
rows of the high level."""

from hrlfd.transforms.subgoal import IntrinsicReward, SegmentAggregator, SubgoalTransition

__all__ = ["IntrinsicReward", "SegmentAggregator", "SubgoalTransition"]
