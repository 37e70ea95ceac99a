# A candidate two-input default: 0.3's uniform grid (12 x 12, lambda 0.95 accumulating traces, the
# optimistic q_init 100) on 14 x 14 sets, the best of seven neighbours on ten tuning seeds (0-4 and
# 10-14, env seeds 500+), each task at the zoo's budget:
# python benchmarks/defaults_sweep.py --workers 2 --envs MountainCar,MountainCarContinuous \
#   --seed-list 0-4,10-14 --stem defaults_sweep_2d_ten --candidates "current;grid 14 lambda 0.95;..."
# Reported against the defaults on seeds 100-104 and on 105-109, which no choice has seen:
# python benchmarks/classic_control.py --envs MountainCar,MountainCarContinuous --configs default,tuned \
#   --tuned-file benchmarks/results/tuning/two_input_grid14/candidate.yml --seeds 10 --workers 2 \
#   --out-dir benchmarks/results/tuning/two_input_grid14
# In classic_control.md here the "default" rows are 12 x 12 (the defaults when it ran) and the "tuned,
# candidate" rows 14 x 14. On MountainCarContinuous-v0 14 x 14 is 0.3 below 12 x 12 over the ten seeds
# (94.6 against 95.0: "would not ship" as a section). 14 x 14 became the default grid for MountainCar-v0's
# gain (+5.7 over the ten seeds); both grids stay at 100 % of the way on MountainCarContinuous-v0.
MountainCar-v0:
  n_timesteps: !!float 1.2e5
  policy: FuzzyPolicy
  grid: 14

MountainCarContinuous-v0:
  n_timesteps: !!float 5e4
  policy: FuzzyPolicy
  grid: 14
