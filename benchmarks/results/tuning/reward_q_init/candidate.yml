# Not a tuned section: the defaults before q_init followed the rewards past two inputs (2026-12-24),
# q_init 100 on every continuous task, run as the "tuned, candidate" rows so that the new defaults
# (the "default" rows: median reward / (1 - gamma) over 500 random steps, within [0, 100], which is
# 0 on Acrobot-v1 and LunarLander-v3 and 100 on CartPole-v1) and the old ones train on the same
# seeds, 100-109, in one file. The choice was made on tuning seeds 0-4 and 10-14
# (benchmarks/results/defaults_sweep_wide_q0.md, run before the change: "current" is q_init 100 and
# "q0" what the new default resolves to on both tasks, tests/test_initial_values.py):
# python benchmarks/defaults_sweep.py --workers 2 --envs Acrobot,LunarLander --seed-list 0-4,10-14 \
#   --stem defaults_sweep_wide_q0 --candidates "current;q0"
# Reported with:
# python benchmarks/classic_control.py --envs Acrobot,LunarLander --configs default,tuned \
#   --tuned-file benchmarks/results/tuning/reward_q_init/candidate.yml --seeds 10 --workers 2 \
#   --out-dir benchmarks/results/tuning/reward_q_init
Acrobot-v1:
  n_timesteps: !!float 1e5
  policy: FuzzyPolicy
  q_init: 100.0

LunarLander-v3:
  n_timesteps: !!float 1e5
  policy: FuzzyPolicy
  q_init: 100.0
