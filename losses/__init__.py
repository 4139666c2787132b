"""Loss modules of the two-level agent (``hrlfd.losses``), on TorchRL's :class:`~torchrl.objectives.LossModule`.

The paper's terms each live in the module named after them: the adjacency hinge in :mod:`.adjacency`, the
reachability term in :mod:`.reachability`, the similarity shaping F^D in :mod:`.shaping`, the manager's TD3
objective in :mod:`.manager`, and the controllers' objectives that add F^D to their rewards in :mod:`.controller`
(A2C, discrete) and :mod:`.controller_td3` (TD3). The baselines each have theirs: LfD-HRL's manager shaping
in :mod:`.lfd_hrl`, ForgER's importance-weighted TD and behaviour cloning on demo rows in :mod:`.forger`,
UOF's intra-option targets in :mod:`.uof`.
"""

from hrlfd.losses.adjacency import AdjacencyLoss, adjacency_hinge, embedding_distance
from hrlfd.losses.controller import ControllerA2CLoss
from hrlfd.losses.controller_td3 import ControllerTD3Loss
from hrlfd.losses.forger import ForgERControllerA2CLoss, ForgERControllerTD3Loss, ForgERManagerLoss
from hrlfd.losses.lfd_hrl import LfDHRLManagerLoss, manager_loss_choice, manager_potential
from hrlfd.losses.manager import ManagerLoss
from hrlfd.losses.reachability import ReachabilityTerm
from hrlfd.losses.shaping import check_shaping, similarity_shaping
from hrlfd.losses.td3 import GoalTD3Loss
from hrlfd.losses.uof import UOFOptionLoss, option_epsilon

__all__ = [
    "AdjacencyLoss",
    "ControllerA2CLoss",
    "ControllerTD3Loss",
    "ForgERControllerA2CLoss",
    "ForgERControllerTD3Loss",
    "ForgERManagerLoss",
    "GoalTD3Loss",
    "LfDHRLManagerLoss",
    "ManagerLoss",
    "ReachabilityTerm",
    "UOFOptionLoss",
    "adjacency_hinge",
    "check_shaping",
    "embedding_distance",
    "manager_loss_choice",
    "manager_potential",
    "option_epsilon",
    "similarity_shaping",
]
