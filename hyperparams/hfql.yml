# HFQL hyperparameters in RL Baselines3 Zoo's format: one section per env id.
#   python -m sb3_hfql.zoo --env MountainCar-v0              (the zoo, through sb3_hfql.zoo)
#   sb3-hfql train MountainCar-v0 --config hyperparams/hfql.yml
# Keys other than n_timesteps / n_envs / policy are HFQL's constructor arguments.
# "measured": greedy evaluation of 2 seeds (0, 1) after n_timesteps, on 2 shared CPU cores.

default:
  n_timesteps: !!float 1e5
  policy: FuzzyPolicy

# measured: 94.9 and 95.2 mean return over 5 episodes (solved: 90). Optimistic q_init is what
# makes it leave the start: with q = 0 every push looks worse than standing still.
MountainCarContinuous-v0:
  n_timesteps: !!float 5e4
  policy: FuzzyPolicy
  grid: 7
  q_init: 100.0

# FQL(lambda) on a 12 x 12 grid, q starting at 0 (the lead's measurement).
MountainCar-v0:
  n_timesteps: !!float 1e5
  policy: FuzzyPolicy
  grid: 12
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

# Five inputs (left/front/right range, goal distance, heading error): 3 sets each, 5 on the
# heading. measured: 85 % and 70 % of 20 episodes reach the goal (3 sets on the heading: 50 %
# and 15 %; optimistic q_init = 10 or 100: at most 20 %).
sb3_hfql/RobotNav-v0:
  n_timesteps: !!float 1.5e5
  policy: FuzzyPolicy
  grid: [3, 3, 3, 3, 5]
  trace_lambda: 0.9
  q_init: 0.0
