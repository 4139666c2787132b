"""Networks and policy pieces of the two-level agent (``hrlfd.modules``), on ``torch.nn`` and TorchRL's modules:
the manager's k-step policy wrapper, ψ and the MLPs, the controller's x, y masking, the similarity potential Φ and
the off-policy subgoal correction; the baselines' option policy (UOF) and success-driven exploration (A², UOF)."""

from hrlfd.modules.correction import (
    CellSubgoalCorrection,
    SubgoalCorrection,
    action_log_likelihood,
    off_policy_subgoal_correction,
    subgoal_candidates,
)
from hrlfd.modules.exploration import AdaptiveExploration
from hrlfd.modules.hierarchical import ManagerStep
from hrlfd.modules.masking import MaskedObservation, mask_goal_dims
from hrlfd.modules.networks import AdjacencyNetwork, ScaledInput, ScaledSquash, mlp
from hrlfd.modules.options import OptionStep
from hrlfd.modules.similarity import SimilarityPotential

__all__ = [
    "AdaptiveExploration",
    "AdjacencyNetwork",
    "CellSubgoalCorrection",
    "ManagerStep",
    "MaskedObservation",
    "OptionStep",
    "ScaledInput",
    "ScaledSquash",
    "SimilarityPotential",
    "SubgoalCorrection",
    "action_log_likelihood",
    "mask_goal_dims",
    "mlp",
    "off_policy_subgoal_correction",
    "subgoal_candidates",
]
