# First screen of the reachability readings on the tuning seeds (0–4), 300k frames, on the recipe's HRAC-schedule
# defaults: `python benchmarks/maze_compare.py --configs benchmarks/configs/maze_screen.yaml --seeds 0-4
# --frames 300000 --out runs/r18`. Each rbrs entry changes the reading of the reachability term only.
hrac: [algo=hrac, demo=null]
# nearest ψ-space demo state ahead of the agent's (m = 3), as a penalty on the actor's proposal
reach_actor_ahead_psi_m3: [algo=rbrs, demo=maze_q4, reach_demo=ahead, reach_window=200, m=3, reach_form=actor, reach_distance=psi]
# the same demo states by exact BFS distance (walls unreachable), m = 1, subtracted from r^h with η₁ = 20, 2, 0.5
# (r^h is ±1 per segment; with η₁ = 20 the penalty averaged ≈ 17 per stored transition)
rw_m1: [algo=rbrs, demo=maze_q4, reach_demo=ahead, reach_window=200, m=1, reach_form=reward, reach_distance=bfs]
rw_m1_eta2: [algo=rbrs, demo=maze_q4, reach_demo=ahead, reach_window=200, m=1, reach_form=reward, reach_distance=bfs, eta_reachability=2]
rw_m1_eta05: [algo=rbrs, demo=maze_q4, reach_demo=ahead, reach_window=200, m=1, reach_form=reward, reach_distance=bfs, eta_reachability=0.5]
