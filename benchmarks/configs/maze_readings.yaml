# Readings of the Maze recipe for benchmarks/maze_compare.py --configs: name → overrides of `hrlfd train maze`.
# Every rbrs variant is rbrs_today with the named key(s) changed. Pick on seeds 0–4, report on seeds 5–14.
# HRAC: the adjacency term only (η₂), no demo
hrac: [algo=hrac, demo=null]
# plain two-level HRL: no term, no demo
hrl0: [algo=hrl0, demo=null]
# reachability and shaping from the demo, no adjacency term (recipe defaults for the other keys)
hrl_rs: [algo=hrl_rs, demo=maze_q4]
# the reference reading: reachability as a penalty on the manager's proposal
rbrs_today: [algo=rbrs, demo=maze_q4, reach_form=actor, reach_demo=all, reach_distance=psi, demo_append_goal=false, sim_sigma_g=2.0, m=10]
# reachability shapes r^h in the critic instead
reach_reward: [algo=rbrs, demo=maze_q4, reach_form=reward, reach_demo=all, reach_distance=psi, demo_append_goal=false, sim_sigma_g=2.0, m=10]
# min over demo states near kt only
reach_time: [algo=rbrs, demo=maze_q4, reach_form=actor, reach_demo=time, reach_distance=psi, demo_append_goal=false, sim_sigma_g=2.0, m=10]
# min over demo states ahead of the closest one only
reach_ahead: [algo=rbrs, demo=maze_q4, reach_form=actor, reach_demo=ahead, reach_distance=psi, demo_append_goal=false, sim_sigma_g=2.0, m=10]
# reward form with exact grid distances
reach_bfs: [algo=rbrs, demo=maze_q4, reach_form=reward, reach_demo=all, reach_distance=bfs, demo_append_goal=false, sim_sigma_g=2.0, m=10]
# the goal appended to an incomplete demo (paper §5.1)
goal_appended: [algo=rbrs, demo=maze_q4, reach_form=actor, reach_demo=all, reach_distance=psi, demo_append_goal=true, sim_sigma_g=2.0, m=10]
# similarity weights of the paper (w/σ_g² = 2)
sim_weights: [algo=rbrs, demo=maze_q4, reach_form=actor, reach_demo=all, reach_distance=psi, demo_append_goal=false, sim_sigma_g=1.0, m=10]
# controller: GAE(0.95) inside segments
gae_095: [algo=rbrs, demo=maze_q4, reach_form=actor, reach_demo=all, reach_distance=psi, demo_append_goal=false, sim_sigma_g=2.0, m=10, ctrl_gae_lambda=0.95]
# controller: 3-step targets inside segments
nstep_3: [algo=rbrs, demo=maze_q4, reach_form=actor, reach_demo=all, reach_distance=psi, demo_append_goal=false, sim_sigma_g=2.0, m=10, ctrl_nstep=3]
# reachability radius of 5 steps
m_5: [algo=rbrs, demo=maze_q4, reach_form=actor, reach_demo=all, reach_distance=psi, demo_append_goal=false, sim_sigma_g=2.0, m=5]
