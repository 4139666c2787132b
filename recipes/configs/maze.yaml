# The grid Maze (HRAC's discrete task) with HRLfD-RbRS: every key of `hrlfd train maze`, literal values.
# Each key's doc and allowed range: `hrlfd config maze`. `algo` fills eta_adjacency, eta_reachability,
# shaping and manager_shaping where they are null (hrl0 | hrac | hrl_rs | rbrs | lfd_hrl | lfd_hrl_ac | forger | a2 | uof
# | rbrs_forger). The default, rbrs_forger (ours), is rbrs's three terms under ForgER's imitation phase and demo
# replay with the reachability window 5 demo steps ahead: picked on the tuning seeds 0–4
# (docs/results/maze_screen/lead5_table_300k.md); `algo=rbrs` is the paper's method alone.

# run
recipe: maze
algo: rbrs_forger
seed: 0
frames: 200000
demo: maze_q4
device: auto
logger: wandb
wandb_mode: offline
project: hrlfd
wandb_group: null
run_dir: null
progress: true
threads: 1
num_envs: 4
rollout_len: 50
num_workers: 0
collector: local
ray_address: null
max_steps: 200
hidden: 300
eval_every: 10000
eval_episodes: 50
checkpoint_every: 10000

# hierarchy: k, the paper's three terms (η₂, η₁, λ), m, ε_k and the similarity kernel
k: 10
eta_adjacency: null
eta_reachability: null
shaping: null
manager_shaping: null
m: 3.0
epsilon: 1.1
sim_sigma_s: 1.0
sim_sigma_g: 1.0
sim_subgoal_weight: 2.0
ctrl_lookahead_correction: true
off_policy_correction: false
adj_demo_trajectory: true

# ψ, the adjacency network
adj_retrain_frames: 50000
adj_epochs: 25
adj_lr: 0.0002
adj_batch: 64
adj_margin_pos: 1.0
adj_margin_neg: 1.2

# the manager (TD3)
man_lr_actor: 0.0001
man_lr_critic: 0.001
man_gamma: 0.99
man_tau: 0.001
man_batch: 64
man_buffer: 10000
man_noise: 3.0

# the discrete family: schedule, reachability readings, the A2C controller, ψ's pre-training, evaluation
ctrl_layout: episode
man_actor_schedule: hrac
man_actor_delay: 2
man_candidates: 20
man_timeout_terminal: true
man_updates_per_transition: 1.0
correction_refresh: 5
warmup_transitions: 5000
# the reachability term's reading, picked on tuning seeds 0–4 (docs/results/README.md, the screen): exact grid
# distances read bilinearly at the proposal (ours), to the demo states ahead of the agent, m = 3 (m: above);
# the hinge off from 300k frames on (ours; docs/results/maze_until/, tuning seeds 0–4 at 500k frames)
reach_form: actor
reach_demo: ahead
reach_window: 200
reach_lead: null  # the algo's: 5 demo steps past the nearest for rbrs_forger (with ahead), else 0 (at it)
reach_distance: bfs
reach_until_frames: 300000
reach_walls_unreachable: false
demo_append_goal: true
reach_goal_radius: m  # the paper's one radius for every demo point
ctrl_lr: 0.0001
ctrl_gamma: 0.99
ctrl_entropy: 0.01
ctrl_updates_per_batch: 1
ctrl_gae_lambda: 1.0
ctrl_nstep: 0
ctrl_max_grad_norm: 0.0
adj_init_frames: 50000
adj_init_epochs: 50
scaled_inputs: false
ctrl_goal_offset: false
eval_every_episodes: 0

# ForgER's demo replay (algo=forger): imitation phase, decaying demo share, prioritized buffers, BC weight
forger_pretrain_updates: 1000
forger_decay_episodes: 50
forger_min_demo_share: 0.0
forger_bc: 1.0
forger_alpha: 0.6
forger_beta: 0.4
forger_demo_eps: 1.0
forger_agent_eps: 0.001

# A²'s abstract demonstration (algo=a2): the share of sequenced episodes, success-driven exploration
a2_demo_fraction: 0.75
a2_eps: 0.2
a2_sigma: 0.05
a2_tau: 0.3

# UOF's options over the demo's waypoints (algo=uof)
uof_option_steps: 20
uof_demo_fraction: 0.75
uof_gamma: 0.98
uof_lr: 0.001
uof_tau: 0.1
uof_batch: 128
uof_buffer: 100000
uof_updates_per_episode: 2.5
uof_eps_start: 1.0
uof_eps_end: 0.02
uof_eps_decay_episodes: 500
uof_aaes_eps: 0.2
uof_aaes_tau: 0.05
