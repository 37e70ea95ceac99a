# Tuned sections that did NOT ship in sb3_hfql/hyperparams/hfql.yml (RL Zoo format).
#
# The rule (issue 18): a tuned section enters hfql.yml only if it beats the defaults on the
# reporting seeds 100-104 (training seeds 100-104, 50 final episodes on env seeds 1000+,
# benchmarks/classic_control.py). These lost there, so they did not ship (each task has shipped
# a later section since; CartPole-v1's, the defaults with the variance policy and epsilon ending at
# 0.01, 467.4 +- 41.9):
#   CartPole-v1: tuned 422.4 +- 108.4 (worst seed 296.9) vs defaults 439.3 +- 104.5 (worst 303.5)
#   Acrobot-v1:  tuned -230.2 +- 190.4 (worst seed -482.6) vs defaults -154.2 +- 48.1 (worst -219.3)
#   MountainCarContinuous-v0: 0.2's defaults 94.3 +- 0.4 (worst 93.7) vs 0.3's 95.2 +- 1.0 (worst 94.2)
# Both were picked by the zoo's old objective (one unseeded 10-episode evaluation per trial).
# classic_control.py --configs tuned runs one (labelled "tuned, not shipped") for a task that
# hfql.yml ships no section for; --tuned-file benchmarks/results/tuning/not_shipped.yml runs them
# all, so the committed numbers can be reproduced.

# CartPole: 4 inputs, the velocities' range measured by the default warm-up. From python
# benchmarks/zoo_tuning.py --env CartPole-v1 --trials 100 (the zoo's Optuna search, unseeded
# trials), then --recheck 5 (the five best retrained on seeds 0-4): trial 70, 413.5 on seeds 0-4.
# Measured on training seeds 100-104 by benchmarks/classic_control.py (see its results).
CartPole-v1:
  n_timesteps: !!float 5e4
  policy: FuzzyPolicy
  learning_rate: 0.10222419100603536
  trace_lambda: 0.9
  trace_kind: accumulating
  q_init: 1.0
  exploration_initial_eps: 0.23096698643317656
  exploration_fraction: 0.19398641354855317
  max_rules: 300
  expansion_policy: variance
  gamma: 0.984665194946523

# Acrobot: 6 inputs (cos/sin of two angles, two velocities), a crisp rule base grown one input at
# a time. From python benchmarks/zoo_tuning.py --env Acrobot-v1 --trials 60 (the zoo's Optuna
# search, grown rule bases only, unseeded trials), then --recheck 5 (the five best retrained on
# seeds 0-4): trial 12, -129.2 on seeds 0-4. Measured on training seeds 100-104 by
# benchmarks/classic_control.py (see its results).
Acrobot-v1:
  n_timesteps: !!float 1e5
  policy: FuzzyPolicy
  learning_rate: 0.017078388736969524
  trace_lambda: 0.95
  trace_kind: accumulating
  q_init: 1.0
  exploration_initial_eps: 0.14497002226228617
  exploration_fraction: 0.11215682714911018
  max_rules: 1000
  expansion_policy: variance
  gamma: 0.9988703252688627

# MountainCarContinuous: hfql.yml's section until 0.3, which pinned 0.2's defaults (the 7 x 7 grid
# and the paper's update; the grid was chosen on this task). 0.3's defaults (12 x 12, lambda 0.95
# traces, chosen on both mountain cars with seeds 0-4 by benchmarks/defaults_sweep.py --stem
# defaults_sweep_2d_grid) beat it on training seeds 100-104. Run it with python
# benchmarks/classic_control.py --envs MountainCarContinuous --configs tuned --tuned-file
# benchmarks/results/tuning/not_shipped.yml --out-dir benchmarks/results/tuning/mcc_02_defaults.
MountainCarContinuous-v0:
  n_timesteps: !!float 5e4
  policy: FuzzyPolicy
  grid: 7
  q_init: 100.0
  trace_lambda: 0.0
