# The held-out table (seeds 5–14, 500k frames, quality-4 demo unless named): the reading picked on the tuning
# seeds 0–4 (`maze_screen.yaml`, 300k frames: ab_m3 had the highest final-reward IQM) against HRAC and the
# other variants. `python benchmarks/maze_compare.py --configs benchmarks/configs/maze_heldout.yaml --seeds 5-14
# --frames 500000 --out runs/heldout`. Every entry spells its reading out, so the table does not depend on the
# recipe's defaults of the day.
hrac: [algo=hrac, demo=null]
# the picked reading: exact BFS distances read bilinearly at ĝ (ours), the demo states ahead of the agent, m = 3
rbrs_best: [algo=rbrs, demo=maze_q4, reach_form=actor, reach_demo=ahead, reach_window=200, m=3, reach_distance=bfs]
rbrs_best_q3: [algo=rbrs, demo=maze_q3, reach_form=actor, reach_demo=ahead, reach_window=200, m=3, reach_distance=bfs]
rbrs_best_q5: [algo=rbrs, demo=maze_q5, reach_form=actor, reach_demo=ahead, reach_window=200, m=3, reach_distance=bfs]
hrl0: [algo=hrl0, demo=null]
hrl_rs: [algo=hrl_rs, demo=maze_q4, reach_form=actor, reach_demo=ahead, reach_window=200, m=3, reach_distance=bfs]
# the reading before the screen (nearest of all demo states in ψ-space, m = 10, on the actor's proposal)
rbrs_prev: [algo=rbrs, demo=maze_q4, reach_form=actor, reach_demo=all, m=10, reach_distance=psi]
# the LfD-HRL baseline (Brys et al. 2015 shaping at both levels), on HRL-0 and on HRAC
lfd_hrl: [algo=lfd_hrl, demo=maze_q4]
lfd_hrl_ac: [algo=lfd_hrl_ac, demo=maze_q4]
# the ForgER baseline (Skrynnik et al. 2021) on HRL-0, its keys at their defaults
forger: [algo=forger, demo=maze_q4, forger_pretrain_updates=1000, forger_decay_episodes=50, forger_min_demo_share=0.0, forger_bc=1.0]
# the A² baseline (Yang et al. 2022): flat, sequenced by the demo's waypoints in 75 % of the episodes
a2: [algo=a2, demo=maze_q4, a2_demo_fraction=0.75, a2_eps=0.2, a2_tau=0.3]
# the UOF baseline (Yang et al. 2021): options over the demo's waypoints, 75 % of the episodes in the demonstrated order
uof: [algo=uof, demo=maze_q4, uof_demo_fraction=0.75, uof_option_steps=20, uof_eps_decay_episodes=500]
# ForgER's imitation phase and demo replay under the default rbrs (ours), picked on the tuning seeds 0–4
# (maze_screen.yaml); its check runs on seeds 15–24, as the idea came from `forger`'s seed 5:
#   SEEDS="15 16 17 18 19 20 21 22 23 24" CONFIGS=rbrs_forger PUBLISHED=docs/results/maze_forger_heldout \
#     bash benchmarks/heldout_queue.sh WORKTREE OUT
rbrs_forger: [algo=forger, demo=maze_q4, eta_adjacency=20, eta_reachability=20, shaping=1, reach_form=actor, reach_demo=ahead, reach_window=200, m=3, reach_distance=bfs, reach_until_frames=300000, forger_pretrain_updates=1000, forger_decay_episodes=50, forger_min_demo_share=0.0, forger_bc=1.0]
# the same with the reachability window started 5 demo steps ahead (reach_lead=5, ours): fewer falls on the tuning
# seeds 0–4 (docs/results/maze_screen/until150_table_300k.md); its check on the same held-out seeds:
#   SEEDS="15 16 17 18 19 20 21 22 23 24" CONFIGS=rbrs_forger_lead5 PUBLISHED=docs/results/maze_forger_heldout \
#     bash benchmarks/heldout_queue.sh WORKTREE OUT
rbrs_forger_lead5: [algo=rbrs_forger, demo=maze_q4, reach_form=actor, reach_demo=ahead, reach_window=200, reach_lead=5, m=3, reach_distance=bfs, reach_until_frames=300000, forger_pretrain_updates=1000, forger_decay_episodes=50, forger_min_demo_share=0.0, forger_bc=1.0]
# the same with half the controller's learning rate (ctrl_lr=5e-5 against HRAC's 1e-4; rbrs_forger_lead5_lr5e5 of
# maze_screen.yaml): on the tuning seeds 0-4 it fell below 5.0 after first reaching 5.5 in fewer evaluations
# (docs/results/maze_screen/lr_table_300k.md); its check on the same held-out seeds:
#   SEEDS="15 16 17 18 19 20 21 22 23 24" CONFIGS=rbrs_forger_lead5_lr5e5 PUBLISHED=docs/results/maze_forger_heldout \
#     bash benchmarks/heldout_queue.sh WORKTREE OUT
rbrs_forger_lead5_lr5e5: [algo=rbrs_forger, demo=maze_q4, reach_form=actor, reach_demo=ahead, reach_window=200, reach_lead=5, m=3, reach_distance=bfs, reach_until_frames=300000, forger_pretrain_updates=1000, forger_decay_episodes=50, forger_min_demo_share=0.0, forger_bc=1.0, ctrl_lr=5.0e-5]
# the same (the default recipe) from the quality-3 and quality-5 demos, for the issue's robustness target (median
# frames to 5.5 <= 0.75 x hrac's on the same seeds); 300k frames decide it, as hrac's median there is 370k:
#   SEEDS="15 16 17 18 19 20 21 22 23 24" CONFIGS="rbrs_forger_lead5_q3 rbrs_forger_lead5_q5" FRAMES=300000 \
#     PUBLISHED=docs/results/maze_forger_heldout bash benchmarks/heldout_queue.sh WORKTREE OUT
rbrs_forger_lead5_q3: [algo=rbrs_forger, demo=maze_q3, reach_form=actor, reach_demo=ahead, reach_window=200, reach_lead=5, m=3, reach_distance=bfs, reach_until_frames=300000, forger_pretrain_updates=1000, forger_decay_episodes=50, forger_min_demo_share=0.0, forger_bc=1.0]
rbrs_forger_lead5_q5: [algo=rbrs_forger, demo=maze_q5, reach_form=actor, reach_demo=ahead, reach_window=200, reach_lead=5, m=3, reach_distance=bfs, reach_until_frames=300000, forger_pretrain_updates=1000, forger_decay_episodes=50, forger_min_demo_share=0.0, forger_bc=1.0]
