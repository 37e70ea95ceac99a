# A candidate Pendulum-v1 section: the shipped one (acting on q averaged over 2,000 steps) with
# per-rule exploration c = 50 instead of 10. Chosen on the ten tuning seeds 0-4 and 10-14 over two
# rounds of neighbours of the shipped section (python benchmarks/defaults_sweep.py --workers 2 --envs
# Pendulum --seed-list 0-4,10-14 --stem defaults_sweep_pendulum_averaged, then
# defaults_sweep_pendulum_averaged2, whose commands head their tables): c = 10 (the section) -270.9,
# 20 -271.0, 30 -251.5, 50 -228.8 (worst -249.9), 100 -267.5; lambda 0.95 -257.1; the rest lose.
# python benchmarks/classic_control.py --envs Pendulum --configs tuned \
#   --tuned-file benchmarks/results/tuning/pendulum_visits50/candidate.yml --seeds 10 --workers 2 \
#   --out-dir benchmarks/results/tuning/pendulum_visits50
Pendulum-v1:
  n_timesteps: !!float 2e4
  policy: FuzzyPolicy
  angle_inputs: auto
  max_rules: 300
  expansion_policy: variance
  learning_rate: 0.25424850458155024
  gamma: 0.908207501820133
  trace_lambda: 0.9
  trace_kind: replacing
  q_init: 100.0
  exploration_initial_eps: 0.2741241236535801
  exploration_fraction: 0.37845319459204413
  replay_buffer_size: 1000
  replay_steps: 4
  exploration_visits: 50.0
  q_average_steps: 2000
