# A candidate Pendulum-v1 section: the shipped one acting on a moving average of q over about 2,000
# env steps (q_average_steps; training unchanged). Chosen among three time constants (1,000, 2,000 and
# 4,000 steps: a twentieth, a tenth and a fifth of the budget) on the ten tuning seeds 0-4 and 10-14
# (env seeds 500+):
# python benchmarks/defaults_sweep.py --workers 2 --envs Pendulum --seed-list 0-4,10-14 \
#   --stem defaults_sweep_pendulum_average \
#   --candidates "pd section;pd 1000 average steps;pd 2000 average steps;pd 4000 average steps"
# (the section -284.4, worst -367.9; 1000 -310.0, worst -630.7; 2000 -270.9, worst -395.0; 4000
# -285.6, worst -382.7: 2000 has the best mean). Reported against the shipped section on seeds
# 100-104 and 105-109, which no choice has seen:
# python benchmarks/classic_control.py --envs Pendulum --configs default,tuned \
#   --tuned-file benchmarks/results/tuning/pendulum_q_average/candidate.yml --seeds 10 --workers 2 \
#   --out-dir benchmarks/results/tuning/pendulum_q_average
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
  exploration_visits: 10.0
  q_average_steps: 2000
