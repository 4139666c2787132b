# First screen of the reachability readings on the tuning seeds (0–4), 300k frames, on the recipe's HRAC-schedule
# defaults: `python benchmarks/maze_compare.py --configs benchmarks/configs/maze_screen.yaml --seeds 0-4
# --frames 300000 --out runs/r18`. Each rbrs entry changes the reading of the reachability term only.
hrac: [algo=hrac, demo=null]
# nearest ψ-space demo state ahead of the agent's (m = 3), as a penalty on the actor's proposal
reach_actor_ahead_psi_m3: [algo=rbrs, demo=maze_q4, reach_demo=ahead, reach_window=200, m=3, reach_form=actor, reach_distance=psi]
# the same demo states in ψ-space (m = 5), subtracted from r^h
rp_ahead_m5: [algo=rbrs, demo=maze_q4, reach_demo=ahead, reach_window=200, m=5, reach_form=reward, reach_distance=psi]
# by exact BFS distance (a wall as far as the free cells next to it), subtracted from r^h: m = 3 and m = 1
rb_m3: [algo=rbrs, demo=maze_q4, reach_demo=ahead, reach_window=200, m=3, reach_form=reward, reach_distance=bfs]
rb_m1: [algo=rbrs, demo=maze_q4, reach_demo=ahead, reach_window=200, m=1, reach_form=reward, reach_distance=bfs]
# walls unreachable (farther than any free cell), η₁ = 2 and 0.5
rw_m1_eta2: [algo=rbrs, demo=maze_q4, reach_demo=ahead, reach_window=200, m=1, reach_form=reward, reach_distance=bfs, reach_walls_unreachable=true, eta_reachability=2]
rw_m1_eta05: [algo=rbrs, demo=maze_q4, reach_demo=ahead, reach_window=200, m=1, reach_form=reward, reach_distance=bfs, reach_walls_unreachable=true, eta_reachability=0.5]
# the recipe's defaults (the README's first command)
default: []
# exact BFS distances read bilinearly at ĝ, on the actor's proposal (ours), m = 1 and 3
ab_m1: [algo=rbrs, demo=maze_q4, reach_demo=ahead, reach_window=200, m=1, reach_form=actor, reach_distance=bfs]
ab_m3: [algo=rbrs, demo=maze_q4, reach_demo=ahead, reach_window=200, m=3, reach_form=actor, reach_distance=bfs]
# the quality-3 demo ends 28 BFS steps from G (benchmarks/diagnostics/reach_gap.py): its appended goal with the
# radius of every demo point (m = 3), or with half that gap (reach_goal_radius=half_gap, ours); the default reading
q3_m3: [algo=rbrs, demo=maze_q3, reach_form=actor, reach_demo=ahead, reach_window=200, m=3, reach_distance=bfs, reach_goal_radius=m]
q3_half_gap: [algo=rbrs, demo=maze_q3, reach_form=actor, reach_demo=ahead, reach_window=200, m=3, reach_distance=bfs, reach_goal_radius=half_gap]
# ForgER's imitation phase and demo replay (algo=forger: HRL-0 plus the forger_* keys) alone, and under the default
# rbrs (its η₂, η₁, λ and reading; ours): the held-out seed 5 of `forger` first reached 5.5 at 110k frames
forger: [algo=forger, demo=maze_q4, forger_pretrain_updates=1000, forger_decay_episodes=50, forger_min_demo_share=0.0, forger_bc=1.0]
rbrs_forger: [algo=forger, demo=maze_q4, eta_adjacency=20, eta_reachability=20, shaping=1, reach_form=actor, reach_demo=ahead, reach_window=200, m=3, reach_distance=bfs, reach_until_frames=300000, forger_pretrain_updates=1000, forger_decay_episodes=50, forger_min_demo_share=0.0, forger_bc=1.0]
# the same with a floor under the demo share: the demo buffer is kept at a tenth of every batch (ours)
rbrs_forger_keep10: [algo=forger, demo=maze_q4, eta_adjacency=20, eta_reachability=20, shaping=1, reach_form=actor, reach_demo=ahead, reach_window=200, m=3, reach_distance=bfs, reach_until_frames=300000, forger_pretrain_updates=1000, forger_decay_episodes=50, forger_min_demo_share=0.1, forger_bc=1.0]
# the reachability window started 5 demo steps past the agent's nearest (reach_lead, ours): staying put is
# penalized where the demo moves on (docs/results/maze_screen/manager_chain.md), under ForgER's replay and alone
rbrs_forger_lead5: [algo=rbrs_forger, demo=maze_q4, reach_form=actor, reach_demo=ahead, reach_window=200, reach_lead=5, m=3, reach_distance=bfs, reach_until_frames=300000, forger_pretrain_updates=1000, forger_decay_episodes=50, forger_min_demo_share=0.0, forger_bc=1.0]
default_lead5: [reach_lead=5]
# ForgER's replay under rbrs with the hinge off from 150k frames on: on the held-out seeds 15–19 `rbrs_forger`'s
# evaluations were ≥ 5.0 in 52 of 100 from 110k to 300k and in 99 of 100 after its hinge went off at 300k
# (docs/results/maze_forger_heldout/), so the earlier switch is screened here, on the tuning seeds
rbrs_forger_until150: [algo=rbrs_forger, demo=maze_q4, reach_form=actor, reach_demo=ahead, reach_window=200, m=3, reach_distance=bfs, reach_until_frames=150000, forger_pretrain_updates=1000, forger_decay_episodes=50, forger_min_demo_share=0.0, forger_bc=1.0]
# (not screened: stopped for _clip2 below) the default with GAE(0.95) controller targets in place of Monte-Carlo segment returns: the falls after 5.5 are the
# controller's (benchmarks/diagnostics/level_swap.py on seed 4 at 130k and 140k: docs/results/maze_screen/level_swap.md)
rbrs_forger_lead5_lam95: [algo=rbrs_forger, demo=maze_q4, reach_form=actor, reach_demo=ahead, reach_window=200, reach_lead=5, m=3, reach_distance=bfs, reach_until_frames=300000, forger_pretrain_updates=1000, forger_decay_episodes=50, forger_min_demo_share=0.0, forger_bc=1.0, ctrl_gae_lambda=0.95]
# (screened, not the fix: docs/results/maze_screen/level_swap.md) the default with a larger entropy weight on the controller (0.03 against HRAC's 0.01): the falling controllers'
# action entropy in evaluation is about half the good ones' (level_swap.md)
rbrs_forger_lead5_ent03: [algo=rbrs_forger, demo=maze_q4, reach_form=actor, reach_demo=ahead, reach_window=200, reach_lead=5, m=3, reach_distance=bfs, reach_until_frames=300000, forger_pretrain_updates=1000, forger_decay_episodes=50, forger_min_demo_share=0.0, forger_bc=1.0, ctrl_entropy=0.03]
# (screened, not the fix: docs/results/maze_screen/level_swap.md) the default without the controller's similarity shaping (λ = 0): is the falls' cause the shaping's lasting
# +λΦ(s, g, a) in the policy's advantage?
rbrs_forger_lead5_shap0: [algo=rbrs_forger, demo=maze_q4, reach_form=actor, reach_demo=ahead, reach_window=200, reach_lead=5, m=3, reach_distance=bfs, reach_until_frames=300000, forger_pretrain_updates=1000, forger_decay_episodes=50, forger_min_demo_share=0.0, forger_bc=1.0, shaping=0.0]
# (stopped after two seeds fell: level_swap.md) the default with the A2C step's gradient clipped to norm 2 (ctrl_max_grad_norm, ours; the unclipped norms at
# 130k-140k of seed 4: median 8.6, 90th percentile 15): from the seed-4 copy at 130k it held 5.80, 5.71, 5.74 at
# 140k-160k where the unclipped run fell to 4.05, 4.30, 3.06 (docs/results/maze_screen/level_swap.md)
rbrs_forger_lead5_clip2: [algo=rbrs_forger, demo=maze_q4, reach_form=actor, reach_demo=ahead, reach_window=200, reach_lead=5, m=3, reach_distance=bfs, reach_until_frames=300000, forger_pretrain_updates=1000, forger_decay_episodes=50, forger_min_demo_share=0.0, forger_bc=1.0, ctrl_max_grad_norm=2.0]
# (screened, not the fix: level_swap.md) the default with the controller seeing g − s instead of g (ctrl_goal_offset, ours): the seed-4 controller that
# fell at 140k chose "up" with probability 1.00 on the whole bottom corridor at columns 12–14, where at 130k it chose
# "right" with 1.00, for subgoals one to seven steps to the right (benchmarks/diagnostics/controller_flips.py): a
# decision boundary in raw (s, g) coordinates that moved
rbrs_forger_lead5_goff: [algo=rbrs_forger, demo=maze_q4, reach_form=actor, reach_demo=ahead, reach_window=200, reach_lead=5, m=3, reach_distance=bfs, reach_until_frames=300000, forger_pretrain_updates=1000, forger_decay_episodes=50, forger_min_demo_share=0.0, forger_bc=1.0, ctrl_goal_offset=true]
# the default with half the controller's learning rate (5e-5 against HRAC's 1e-4): every fall so far is the
# controller's, its saturated choices flipping region by region between two evaluations (level_swap.md), the size
# of an A2C step the one lever not yet screened from frame 0
rbrs_forger_lead5_lr5e5: [algo=rbrs_forger, demo=maze_q4, reach_form=actor, reach_demo=ahead, reach_window=200, reach_lead=5, m=3, reach_distance=bfs, reach_until_frames=300000, forger_pretrain_updates=1000, forger_decay_episodes=50, forger_min_demo_share=0.0, forger_bc=1.0, ctrl_lr=5.0e-5]
