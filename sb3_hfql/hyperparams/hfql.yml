# HFQL hyperparameters in RL Baselines3 Zoo's format: one section per env id.
#   sb3-hfql-zoo --env MountainCar-v0                         (the zoo, through sb3_hfql.zoo)
#   sb3-hfql train MountainCar-v0 --tuned
# Keys other than n_timesteps / n_envs / policy are HFQL's constructor arguments.
# "measured": greedy evaluation of 2 seeds (0, 1) after n_timesteps, on 2 shared CPU cores.

default:
  n_timesteps: !!float 1e5
  policy: FuzzyPolicy

# The defaults at the zoo's budget. Its section until 0.3 pinned 0.2's defaults (7 x 7, no traces,
# q_init 100): on the reporting seeds 100-104 it lost to 0.3's defaults (14 x 14, lambda 0.95),
# 94.3 +- 0.4 against 94.5 +- 0.7 (and to their first choice, 12 x 12: 95.2 +- 1.0), so it moved
# to benchmarks/results/tuning/not_shipped.yml.
# Optimistic q_init (the default, 100) is what makes the car leave the start.
MountainCarContinuous-v0:
  n_timesteps: !!float 5e4
  policy: FuzzyPolicy

# The defaults' 14 x 14 grid (pinned here) with lambda 0.9 and q_init 0: a step costs -1, so q = 0 is
# already optimistic, and 100 takes longer to deflate. Chosen on tuning seeds 0-4 (defaults_sweep_mc.md);
# on the reporting seeds 100-104: -103.0 +- 4.0 against the defaults' -107.3 +- 6.4 (classic_control.md).
MountainCar-v0:
  n_timesteps: !!float 1.2e5
  policy: FuzzyPolicy
  grid: 14
  trace_lambda: 0.9
  q_init: 0.0

# The paper's mountain car (random starts over the whole state space, 10,000-step episodes).
# measured: mean 107 and 71 steps to the goal over 10 episodes, every episode reaching it.
# The growing HFQL variant (variant: HFQL, max_rules: 100, same trace_lambda and q_init)
# reached the goal in every episode for one seed of two at 1e5-2e5 steps and timed out on
# some starts for the other, so the uniform FQL(lambda) grid is the default here.
sb3_hfql/PaperMountainCar-v0:
  n_timesteps: !!float 1e5
  policy: FuzzyPolicy
  grid: 10
  trace_lambda: 0.9
  q_init: 1.0

# Five inputs (left/front/right range, goal distance, heading error): crisp cells grown one input
# at a time to the 2,000-rule budget; the range inputs are clipped at 1.2 m (0.4 of the sensor
# range). Chosen on training seeds 0-4 (98.6 % success on 200 held-out layouts, row 24 of
# python benchmarks/robot_nav_tuning.py --task RobotNav --seeds 5 --only 24); measured on training
# seeds 5-9, which the choice never saw: 98.8 % (99.5, 100, 98, 99, 97.5), 200k steps
# (python benchmarks/robot_nav_tuning.py --task RobotNav --seeds 5 --only 23,24 --seed-offset 5).
sb3_hfql/RobotNav-v0:
  n_timesteps: !!float 2e5
  policy: FuzzyPolicy
  membership: crisp
  grid: [3, 3, 3, 2, 5]
  max_rules: 2000
  split_dims: widest
  splits_per_episode: 2
  expansion_policy: td_error
  observation_bounds: [[0.0, 0.0, 0.0, 0.0, -3.1416], [0.4, 0.4, 0.4, 1.0, 3.1416]]
  trace_lambda: 0.5
  trace_kind: replacing
  gamma: 0.95
  q_init: 1.0

# highway-env's lane-keeping through sb3_hfql's bounded view (pip install "sb3-hfql[highway]").
# measured: 299.8 of 300 on 20 held-out episodes, 5 seeds, 30k steps; every seed above 295 at
# the first evaluation, after 500 steps (python benchmarks/robot_nav_tuning.py --task LaneKeeping
# --seeds 5 --only 11).
sb3_hfql/LaneKeeping-v0:
  n_timesteps: !!float 3e4
  policy: FuzzyPolicy
  membership: triangular  # pinned: past two inputs the defaults grow a crisp rule base
  max_rules: null
  grid: [5, 5, 2, 2]
  q_init: 100.0
  learning_rate: 0.3
  trace_lambda: 0.5
  trace_kind: accumulating

# Pendulum with its (cos, sin) pair read as the angle (angle_inputs: angle and velocity, two inputs,
# so the grown rule base is fuzzy), with two learner levers: 4 replays per step from the last 1,000
# transitions, and per-rule exploration (c = 10). From a joint search of the settings and the levers
# (python benchmarks/zoo_tuning.py --env Pendulum-v1 --trials 100 --jobs 2 --enqueue-shipped --levers
# replay,step_size_decay,exploration_visits,action_centres --out-dir
# benchmarks/results/tuning/joint_levers: each trial the median of 3 seeded runs, with
# sb3_hfql.wrappers.AngleObservation, which learns bit for bit what angle_inputs learns), then
# --recheck 8: trial 69, -257.3 +- 19.0 on seeds 0-4 against -374.1 +- 230.5 for the earlier section
# (the study's trial 0). On reporting seeds 100-104 (env seeds 1000+) it reaches -297.6 +- 24.7 (worst
# -316.3), against -364.9 +- 155.4 (worst -565.6) for the earlier section and -1309.5 for the defaults.
# Since 2026-12-25 its greedy policy acts on a moving average of q over about 2,000 env steps
# (q_average_steps; training unchanged): the best of 1,000, 2,000 and 4,000 on the ten tuning seeds
# 0-4 and 10-14 (python benchmarks/defaults_sweep.py --envs Pendulum --seed-list 0-4,10-14 --stem
# defaults_sweep_pendulum_average: -270.9 against -284.4, inside the seeds' spread), then on the
# reporting seeds (benchmarks/results/tuning/pendulum_q_average/ against tuning/pendulum_section_ten/):
# -248.5 against -297.6 on 100-104 and -232.5 against -335.4 on 105-109, better on 9 of the 10 seeds.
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

# Acrobot with its two (cos, sin) pairs read as angles (4 inputs instead of 6) and exploration kept at
# epsilon 0.02 after the first tenth of training (the defaults fall to 0), every other setting at its
# default. The angles: from python benchmarks/zoo_tuning.py --env Acrobot-v1 --env-wrapper
# sb3_hfql.wrappers.AngleObservation --trials 30 (the zoo's Optuna search, each trial scored by the
# median of 3 seeded runs), then --recheck 4: the base section alone, -132.0 on seeds 0-4, beat the
# four best trials (-138.4 to -205.9; benchmarks/results/tuning/median_of_3/); it shipped, -146.6 on
# the reporting seeds against the defaults' -154.2. The epsilon: the best of seven neighbours of that
# section on tuning seeds 0-4 that held on 10-14 (python benchmarks/defaults_sweep.py --envs Acrobot
# --stem defaults_sweep_acrobot_more, then defaults_sweep_acrobot_more_check: -154.9 against -170.2
# over the ten seeds); on training seeds 100-104 -128.2 against the defaults' -154.2, on 105-109
# -126.7 against -175.0 (benchmarks/results/tuning/acrobot_eps_end/, benchmarks/classic_control.py).
# q_init 100 is pinned: it was the default when the section was chosen and measured (past two inputs
# the default follows the rewards since, which makes it 0 here: sb3_hfql.initial_values).
# Since 2026-12-25 its greedy policy acts on a moving average of q over about 2,000 env steps
# (q_average_steps; training unchanged): the value python benchmarks/levers.py --levers q_average_steps
# chose on tuning seeds 0-4 (benchmarks/results/levers_q_average/), then -114.4 against -128.2 on
# seeds 100-104 and -122.3 against -126.7 on 105-109 (benchmarks/results/tuning/acrobot_q_average_2000/).
# A time constant of 20,000 steps, chosen on the ten tuning seeds, had lost there
# (benchmarks/results/tuning/acrobot_q_average/).
Acrobot-v1:
  n_timesteps: !!float 1e5
  policy: FuzzyPolicy
  angle_inputs: auto
  exploration_final_eps: 0.02
  q_init: 100.0
  q_average_steps: 2000

# CartPole: the defaults past two inputs (a crisp rule base grown to 500 * d rules, replacing traces
# with lambda 0.9) splitting by the paper's variance policy instead of the TD error, and exploring at
# epsilon 0.01 after the first tenth of training (the defaults fall to 0). The policy: the best
# CartPole row of python benchmarks/defaults_sweep.py --seed-list 0-4 --stem defaults_sweep_wide_variance
# (468.6 against the defaults' 443.8; it loses Acrobot and LunarLander, so it is no default), held on
# CartPole's ten tuning seeds (--seed-list 0-4,10-14 --stem defaults_sweep_cartpole_variance: 457.8
# against 450.6); alone it reached 460.0 on training seeds 100-104 against the defaults' 439.3
# (benchmarks/results/tuning/cartpole_variance/). The epsilon: the best of nine neighbours of that
# section on the ten tuning seeds (--stem defaults_sweep_cartpole_section: 468.0, worst 412.6, against
# 457.8, worst 346.6). Measured by benchmarks/classic_control.py: 467.4 (worst 413.9) on seeds 100-104
# and 475.3 (worst 430.3) on 105-109, against the defaults' 439.3 and 357.1
# (benchmarks/results/tuning/cartpole_eps_end/). CartPole's two earlier tuned sections lost to the
# defaults there and are kept, with their numbers, in benchmarks/results/tuning/not_shipped.yml.
CartPole-v1:
  n_timesteps: !!float 5e4
  policy: FuzzyPolicy
  expansion_policy: variance
  exploration_final_eps: 0.01

# LunarLander: 8 inputs (6 positions and velocities, two leg contacts), a crisp rule base grown
# one input at a time, 300k steps (the issue allows up to 1M). From python
# benchmarks/zoo_tuning.py --env LunarLander-v3 --trials 60 (the zoo's Optuna search, grown rule
# bases only, unseeded trials), then --recheck 4 (the four best retrained on seeds 0-4): trial 25,
# -37.7 on seeds 0-4. Measured on training seeds 100-104 by benchmarks/classic_control.py (see its
# results).
LunarLander-v3:
  n_timesteps: !!float 3e5
  policy: FuzzyPolicy
  learning_rate: 0.05526456585920459
  trace_lambda: 0.8
  trace_kind: replacing
  q_init: 1.0
  exploration_initial_eps: 0.038386670334547526
  exploration_fraction: 0.07848724647573622
  max_rules: 300
  expansion_policy: td_error
  gamma: 0.9694106502553572
