# Meta-World door-open (MT1, v3), the paper's protocol (500 episodes of 25 steps), with HRLfD-RbRS:
# every key of `hrlfd train door_open protocol=paper`, literal values. Each key's doc and allowed range:
# `hrlfd config door_open`. `algo` fills eta_adjacency, eta_reachability, shaping and manager_shaping
# where they are null (hrl0 | hrac | hrl_rs | rbrs | lfd_hrl | lfd_hrl_ac | forger | a2 | uof).
# m, subgoal_scale and the manager's three noises are null: derived from k and the hand's workspace
# (`hrlfd config door_open` shows them resolved; why: docs/results/continuous_design_notes.md).

# run
recipe: door_open
algo: rbrs
seed: 0
frames: 12500
demo: null
device: auto
logger: wandb
wandb_mode: offline
project: hrlfd
wandb_group: null
run_dir: null
progress: true
threads: 1
num_envs: 1
rollout_len: 25
num_workers: 0
collector: local
ray_address: null
max_steps: 25
hidden: 300
eval_every: 500
eval_episodes: 50
checkpoint_every: 5000

# hierarchy: k, the paper's three terms (η₂, η₁, λ), m, ε_k and the similarity kernel
k: 5
eta_adjacency: null
eta_reachability: null
shaping: null
manager_shaping: null
m: null
epsilon: 1.1
sim_sigma_s: 0.05
sim_sigma_g: 0.02
sim_subgoal_weight: 2.0
ctrl_lookahead_correction: true
off_policy_correction: true
adj_demo_trajectory: true

# ψ, the adjacency network
adj_retrain_frames: 2500
adj_epochs: 25
adj_lr: 0.0002
adj_batch: 64
adj_margin_pos: 1.0
adj_margin_neg: 1.2

# the manager (TD3, relative subgoals)
man_lr_actor: 0.0001
man_lr_critic: 0.001
man_gamma: 0.99
man_tau: 0.005
man_batch: 128
man_buffer: 2500
man_noise: null

# the continuous family: protocol, MuJoCo threads, evaluation length, the kernel's action term
protocol: paper
nthread: 1
eval_max_steps: 50
sim_sigma_a: 0.5
sim_use_actions: true

# the manager's TD3 and HIRO's off-policy correction
subgoal_scale: null
man_weight_decay: 0.0001
man_policy_noise: null
man_noise_clip: null
man_rew_scale: 0.1
man_updates_per_frame: 0.2
man_candidates: 10
correction_precision: float32

# how both levels' TD3 updates execute (the same math): compiled, and on CUDA as CUDA graphs
compile: false
cudagraphs: false

# the controller (TD3 on (s̄, g))
ctrl_lr_actor: 0.0001
ctrl_lr_critic: 0.001
ctrl_weight_decay: 0.0001
ctrl_gamma: 0.95
ctrl_tau: 0.005
ctrl_batch: 128
ctrl_buffer: 12500
ctrl_noise: 0.1
ctrl_policy_noise: 0.2
ctrl_noise_clip: 0.5
ctrl_rew_scale: 100.0
ctrl_updates_per_frame: 1.0
inner_dones: false
time_limit_terminal: false
learning_starts: 250

# ψ's schedule and capacity, the networks' inputs, videos
adj_first_frames: 0
adj_capacity: 1500
adj_max_pairs: 131072
subgoal_input_norm: true
ctrl_critic_layer_norm: true
video: false
video_camera: corner

# ForgER's demo replay (algo=forger): imitation phase, decaying demo share, prioritized buffers, BC weight
forger_pretrain_updates: 1000
forger_decay_episodes: 50
forger_min_demo_share: 0.0
forger_bc: 1.0
forger_alpha: 0.6
forger_beta: 0.4
forger_demo_eps: 1.0
forger_agent_eps: 0.001


# the demo's waypoints (algo=a2, uof): reached within waypoint_radius, in metres (UOF's 2 cm)
waypoint_radius: 0.02

# A²'s abstract demonstration (algo=a2): the share of sequenced episodes, success-driven exploration
a2_demo_fraction: 0.75
a2_eps: 0.2
a2_sigma: 0.05
a2_tau: 0.3

# UOF's options (algo=uof): time-out (2k), demonstrated share, option values' TD (UOF's), ε's decay over a
# quarter of the budget's episodes, AAES and the controller's hindsight relabelling (4 of 5 rows)
uof_option_steps: 10
uof_demo_fraction: 0.75
uof_gamma: 0.98
uof_lr: 0.001
uof_tau: 0.1
uof_batch: 128
uof_buffer: 12500
uof_updates_per_episode: 2.5
uof_eps_start: 1.0
uof_eps_end: 0.02
uof_eps_decay_episodes: 125
uof_aaes_eps: 0.2
uof_aaes_sigma: 0.05
uof_aaes_tau: 0.05
uof_her_ratio: 0.8
