# HIRO's Ant Maze (U-shaped, 24×24; HRAC's table 1.10), with HRLfD-RbRS:
# every key of `hrlfd train ant_maze`, literal values. Each key's doc and allowed range:
# `hrlfd config ant_maze`. `algo` fills eta_adjacency, eta_reachability, shaping and manager_shaping
# where they are null (hrl0 | hrac | hrl_rs | rbrs | lfd_hrl | lfd_hrl_ac | forger | a2 | uof).

# run
recipe: ant_maze
algo: rbrs
seed: 0
frames: 5000000
demo: null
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
max_steps: 500
hidden: 300
eval_every: 5000
eval_episodes: 5
checkpoint_every: 50000

# hierarchy: k, the paper's three terms (η₂, η₁, λ), m, ε_k and the similarity kernel
k: 10
eta_adjacency: null
eta_reachability: null
shaping: null
manager_shaping: null
m: 10.0
epsilon: 1.1
sim_sigma_s: 1.0
sim_sigma_g: 2.0
sim_subgoal_weight: 2.0
ctrl_lookahead_correction: true
off_policy_correction: true
adj_demo_trajectory: true

# ψ, the adjacency network
adj_retrain_frames: 50000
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
man_buffer: 200000
man_noise: 1.0

# the continuous family: protocol, MuJoCo threads, evaluation length, the kernel's action term
protocol: null
nthread: 1
eval_max_steps: null
sim_sigma_a: 15.0
sim_use_actions: true

# the manager's TD3 and HIRO's off-policy correction
subgoal_scale: 10.0
man_weight_decay: 0.0001
man_policy_noise: 0.2
man_noise_clip: 0.5
man_rew_scale: 0.1
man_updates_per_frame: 0.1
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
ctrl_buffer: 200000
ctrl_noise: 1.0
ctrl_policy_noise: 0.2
ctrl_noise_clip: 0.5
ctrl_rew_scale: 1.0
ctrl_updates_per_frame: 1.0
inner_dones: false
time_limit_terminal: true
learning_starts: 500

# ψ's schedule and capacity, the networks' inputs, videos
adj_first_frames: 0
adj_capacity: 1500
adj_max_pairs: null
subgoal_input_norm: false
ctrl_critic_layer_norm: false
video: false
video_camera: track

# ForgER's demo replay (algo=forger): imitation phase, decaying demo share, prioritized buffers, BC weight
forger_pretrain_updates: 1000
forger_decay_episodes: 50
forger_min_demo_share: 0.0
forger_bc: 1.0
forger_alpha: 0.6
forger_beta: 0.4
forger_demo_eps: 1.0
forger_agent_eps: 0.001


# the demo's waypoints (algo=a2, uof): reached within waypoint_radius, in goal units (half HRAC's success radius of 5)
waypoint_radius: 2.5

# A²'s abstract demonstration (algo=a2): the share of sequenced episodes, success-driven exploration
a2_demo_fraction: 0.75
a2_eps: 0.2
a2_sigma: 0.05
a2_tau: 0.3

# UOF's options (algo=uof): time-out (2k), demonstrated share, option values' TD (UOF's), ε's decay over a
# quarter of the budget's episodes, AAES and the controller's hindsight relabelling (4 of 5 rows)
uof_option_steps: 20
uof_demo_fraction: 0.75
uof_gamma: 0.98
uof_lr: 0.001
uof_tau: 0.1
uof_batch: 128
uof_buffer: 200000
uof_updates_per_episode: 2.5
uof_eps_start: 1.0
uof_eps_end: 0.02
uof_eps_decay_episodes: 2500
uof_aaes_eps: 0.2
uof_aaes_sigma: 0.05
uof_aaes_tau: 0.05
uof_her_ratio: 0.8
