# The reachability hinge switched off from 300k frames on (`reach_until_frames`, ours) against the default reading
# with the hinge throughout, on the tuning seeds 0–4, 500k frames, quality-4 demo:
#   python benchmarks/maze_compare.py --configs benchmarks/configs/maze_until.yaml --seeds 0-4 --frames 500000 \
#       --out runs/until
# The key does not act before 300k, so a run of `throughout` stopped at 300k, copied and continued with
# reach_until_frames=300000 is the `off300` run of the same seed (`benchmarks/screen_until.sh` trains the
# pairs that way, 700k frames a seed instead of 1M).
throughout: [algo=rbrs, demo=maze_q4, reach_form=actor, reach_demo=ahead, reach_window=200, m=3, reach_distance=bfs]
off300: [algo=rbrs, demo=maze_q4, reach_form=actor, reach_demo=ahead, reach_window=200, m=3, reach_distance=bfs, reach_until_frames=300000]
