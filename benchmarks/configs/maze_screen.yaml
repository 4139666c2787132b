# First screen of the reachability readings on the tuning seeds (0–4), 300k frames, quality-4 demo, on the
# recipe's HRAC-schedule defaults: `python benchmarks/maze_compare.py --configs benchmarks/configs/maze_screen.yaml
# --seeds 0-4 --frames 300000 --out runs/r18`. Each entry changes the reading of the reachability term only.
hrac: [algo=hrac, demo=null]
# nearest demo state in ψ-space ahead of the agent's, m = 3, as a penalty on the actor's proposal
reach_actor_ahead_psi_m3: [algo=rbrs, demo=maze_q4, reach_demo=ahead, reach_window=200, m=3, reach_form=actor, reach_distance=psi]
# the same demo states by exact BFS distance, subtracted from r^h (η₁ = 20), m = 1
rr_ahead_m1: [algo=rbrs, demo=maze_q4, reach_demo=ahead, reach_window=200, m=1, reach_form=reward, reach_distance=bfs]
# smaller η₁ in the reward form (r^h is ±1 per segment; η₁·H reached ≈ 17 on average with η₁ = 20)
rr_ahead_m1_eta2: [algo=rbrs, demo=maze_q4, reach_demo=ahead, reach_window=200, m=1, reach_form=reward, reach_distance=bfs, eta_reachability=2]
rr_ahead_m1_eta05: [algo=rbrs, demo=maze_q4, reach_demo=ahead, reach_window=200, m=1, reach_form=reward, reach_distance=bfs, eta_reachability=0.5]
