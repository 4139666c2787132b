r"""ForgER's replay (Skrynnik et al., "Forgetful experience replay in hierarchical reinforcement learning from
expert demonstrations", Knowledge-Based Systems 218:106844, 2021), a baseline of HRLfD-RbRS.

Two prioritized buffers, one of the demonstration's transitions and one of the agent's, feed every batch: of n
rows, :math:`\lfloor n p\rfloor` come from the agent's buffer and the rest from the demo's, with the agent's share

.. math::
    p = \min\big(1 - p_{\min},\ e / E\big),

e the training episodes so far, E = ``decay_episodes`` (ForgER: 50) and :math:`p_{\min}` = ``min_demo_share``
(ForgER: 0). When p reaches 1 the demo buffer is emptied (ForgER's "forgetting"). The priorities of each part go
back to its own buffer, each with its own ε (ForgER: 1.0 for the demo, 10⁻³ for the agent). This extends TorchRL's
:class:`~torchrl.data.TensorDictPrioritizedReplayBuffer`: TorchRL's ``ReplayBufferEnsemble`` draws the split by a
multinomial, not ForgER's fixed one, and has no decaying share.

The demo's rows are the agent's own transition format (:func:`demo_segments` for the manager,
:func:`demo_steps` for the controller), so a batch is one TensorDict with a ``demo`` flag per row.
"""

from __future__ import annotations

import math

import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import LazyTensorStorage, TensorDictPrioritizedReplayBuffer

#: The flag each sampled row carries: True for a demo row.
DEMO_KEY = "demo"


def demo_share(episodes: int, decay_episodes: int, min_demo_share: float) -> float:
    """The agent's share p = min(1 − p_min, e / E) of a batch (E = 0: no decay, 1 − p_min from the start)."""
    if decay_episodes < 0 or not 0 <= min_demo_share <= 1:
        raise ValueError("decay_episodes must be ≥ 0 and min_demo_share in [0, 1]")
    ramp = 1.0 if decay_episodes == 0 else episodes / decay_episodes
    return min(1.0 - min_demo_share, ramp)


def demo_segments(
    states: torch.Tensor,
    subgoals: torch.Tensor,
    rewards: torch.Tensor,
    k: int,
    *,
    final_state: torch.Tensor | None = None,
    terminal_at_end: bool = False,
    reward_scale: float = 1.0,
) -> TensorDict:
    r"""The demo's manager transitions (s_t, g_t, R_t, s_{t+k}) at t = 0, k, 2k, …, with
    :math:`R_t = \text{reward\_scale}\cdot\sum_{i=t}^{t+k-1} r_i` and ``step`` = t.

    The state after the last action is not stored; ``final_state`` supplies it (the Maze: G when the demo reaches
    it), else a last segment without a stored end state is left out. ``terminal_at_end`` ends the TD target at the
    demo's last segment (it reached the goal, or the task treats the time-out as terminal).
    """
    T = states.shape[0]
    if k < 1:
        raise ValueError(f"k must be ≥ 1, got {k}")
    ends = states if final_state is None else torch.cat([states, final_state.reshape(1, -1)])
    starts = torch.arange(0, T, k)
    stop = torch.clamp(starts + k, max=T)
    keep = stop < ends.shape[0]
    starts, stop = starts[keep], stop[keep]
    n = starts.numel()
    cum = torch.cat([rewards.new_zeros(1), rewards.double().cumsum(0)])
    seg_reward = ((cum[stop] - cum[starts]) * reward_scale).float().unsqueeze(-1)
    last = torch.zeros(n, 1, dtype=torch.bool)
    if terminal_at_end and n:
        last[-1] = stop[-1] == T
    return TensorDict(
        {
            "observation": states[starts],
            "action": subgoals[starts],
            "step": starts.unsqueeze(-1),
            "next": {
                "observation": ends[stop],
                "reward": seg_reward,
                "done": last.clone(),
                "terminated": last.clone(),
            },
        },
        batch_size=[n],
    )


def demo_steps(
    states: torch.Tensor,
    subgoals: torch.Tensor,
    actions: torch.Tensor,
    intrinsic_reward: torch.Tensor,
    next_subgoals: torch.Tensor,
    replan: torch.Tensor,
) -> TensorDict:
    """The demo's controller transitions (s_t, g_t, a_t, r^l_t, s_{t+1}, g_{t+1}) for t < T − 1 (the last
    action's end state is not stored); the caller computes r^l and g_{t+1} with its own reward and subgoal
    transition, and ``replan`` marks the steps that close a segment."""
    n = states.shape[0] - 1
    false = torch.zeros(n, 1, dtype=torch.bool)
    return TensorDict(
        {
            "observation": states[:n],
            "subgoal": subgoals[:n],
            "action": actions[:n],
            "next": {
                "observation": states[1 : n + 1],
                "subgoal": next_subgoals[:n],
                "intrinsic_reward": intrinsic_reward[:n].reshape(n, 1),
                "done": false.clone(),
                "terminated": false.clone(),
                "replan": replan[:n].reshape(n, 1),
            },
        },
        batch_size=[n],
    )


def check_forger_demo(demo) -> None:
    """ForgER replays the demo's transitions: it needs a demo with actions and per-step env rewards (recorded, or
    recomputed where the env allows); one :class:`~hrlfd.data.demonstration.DemoError` line otherwise."""
    from hrlfd.data.demonstration import DemoError

    source = demo.metadata.get("file") if demo is not None else None
    if demo is None:
        raise DemoError(
            "ForgER's replay (algo=forger, rbrs_forger) needs a demonstration: set demo=<name or path>"
        )
    if demo.actions is None:
        name = source or demo.env_id
        raise DemoError(f"demo '{name}': ForgER needs the demo's actions, which this demo does not hold")
    demo.env_rewards("ForgER", source)


def prioritized_buffer(
    capacity: int, alpha: float, beta: float, eps: float, device="cpu"
) -> TensorDictPrioritizedReplayBuffer:
    """TorchRL's prioritized buffer (Schaul et al. 2016) with ForgER's α, β and this buffer's ε; priorities from
    ``td_error``. No batch size of its own: :class:`ForgERReplay` asks for each part's rows."""
    return TensorDictPrioritizedReplayBuffer(
        alpha=alpha,
        beta=beta,
        eps=eps,
        storage=LazyTensorStorage(capacity, device=device),
        priority_key="td_error",
    )


class ForgERReplay:
    """ForgER's aggregated buffer over an agent buffer and a demo buffer (see the module's docstring).

    Args:
        agent: the agent's prioritized buffer (its sample-time transforms, such as HIRO's correction, apply to its
            rows only).
        demo: the demo's prioritized buffer, already filled.
        batch_size: rows per batch; decay_episodes: E; min_demo_share: p_min.
    """

    def __init__(
        self,
        agent: TensorDictPrioritizedReplayBuffer,
        demo: TensorDictPrioritizedReplayBuffer,
        batch_size: int,
        decay_episodes: int,
        min_demo_share: float,
    ) -> None:
        if batch_size < 1:
            raise ValueError(f"batch_size must be ≥ 1, got {batch_size}")
        demo_share(0, decay_episodes, min_demo_share)  # checks the two
        self.agent, self.demo, self.batch_size = agent, demo, batch_size
        self.decay_episodes, self.min_demo_share = decay_episodes, min_demo_share
        self.episodes, self.forgotten = 0, False

    @property
    def agent_share(self) -> float:
        return demo_share(self.episodes, self.decay_episodes, self.min_demo_share)

    def add_episodes(self, n: int) -> None:
        """Count ``n`` more finished training episodes; forget the demo once the agent's share reaches 1."""
        self.episodes += int(n)
        if not self.forgotten and self.agent_share >= 1.0:
            self.demo.empty()
            self.forgotten = True

    def split(self, agent_share: float | None = None) -> tuple[int, int]:
        """(agent rows, demo rows) of a batch: ⌊n p⌋ and the rest; all agent rows once the demo is forgotten,
        all demo rows while the agent's buffer is empty."""
        p = self.agent_share if agent_share is None else agent_share
        n_agent = self.batch_size if self.forgotten else math.floor(self.batch_size * p + 1e-9)
        if len(self.agent) == 0:
            n_agent = 0
        if len(self.demo) == 0:
            n_agent = self.batch_size
        return n_agent, self.batch_size - n_agent

    def sample(self, agent_share: float | None = None) -> TensorDictBase:
        """One batch: the agent's rows, then the demo's, with the keys both hold and ``demo`` (B,) flags."""
        n_agent, n_demo = self.split(agent_share)
        parts = []
        if n_agent:
            parts.append(self._flagged(self.agent.sample(n_agent), False))
        if n_demo:
            parts.append(self._flagged(self.demo.sample(n_demo), True))
        if len(parts) == 1:
            return parts[0]
        keys = set(parts[0].keys(True, True)) & set(parts[1].keys(True, True))
        return torch.cat([p.select(*keys) for p in parts])

    @staticmethod
    def _flagged(td: TensorDictBase, flag: bool) -> TensorDictBase:
        td.set(DEMO_KEY, torch.full(td.batch_size, flag, dtype=torch.bool, device=td.device))
        return td

    def update_priority(self, batch: TensorDictBase) -> None:
        """Write |δ| (``td_error``) of each row back to the buffer it came from."""
        is_demo = batch.get(DEMO_KEY)
        error = batch.get("td_error").reshape(-1)
        index = batch.get("index")
        for rb, rows in ((self.agent, ~is_demo), (self.demo, is_demo)):
            if rows.any() and len(rb):
                rb.update_priority(index[rows], error[rows])

    def state_dict(self) -> dict:
        return {"episodes": self.episodes, "forgotten": self.forgotten}

    def load_state_dict(self, state: dict) -> None:
        self.episodes, self.forgotten = int(state["episodes"]), bool(state["forgotten"])
        if self.forgotten:
            self.demo.empty()


__all__ = [
    "DEMO_KEY",
    "ForgERReplay",
    "check_forger_demo",
    "demo_segments",
    "demo_share",
    "demo_steps",
    "prioritized_buffer",
]
