# A candidate MountainCar-v0 section: the shipped one (grid 12, lambda 0.9, q_init 0) with a 14 x 14
# grid at the zoo's 120k steps, the best of five neighbours on tuning seeds 0-4 (env seeds 500+):
# python benchmarks/defaults_sweep.py --workers 2 --envs MountainCar --seeds 5 \
#   --candidates "mc section;mc grid 10;mc grid 14;mc lambda 0.95;mc alpha 0.2" --stem defaults_sweep_mc
MountainCar-v0:
  n_timesteps: !!float 1.2e5
  policy: FuzzyPolicy
  grid: 14
  trace_lambda: 0.9
  q_init: 0.0
