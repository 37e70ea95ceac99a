# A candidate CartPole-v1 section: the defaults past two inputs (a crisp rule base grown to 500 * d
# rules, replacing traces with lambda 0.9) splitting by the paper's variance policy instead of the TD
# error. The best of three variance rows on the four wide tasks (tuning seeds 0-4, env seeds 500+):
# python benchmarks/defaults_sweep.py --workers 2 --seed-list 0-4 \
#   --candidates "current;variance;variance, 10 samples;variance, 50 samples" --stem defaults_sweep_wide_variance
# where it won CartPole (468.6 against 443.8) and lost Acrobot (-339.4 against -195.1) and LunarLander,
# so it is no default; on CartPole's ten tuning seeds (--envs CartPole --seed-list 0-4,10-14
# --stem defaults_sweep_cartpole_variance) 457.8 against the defaults' 450.6. Reported against the
# defaults on seeds 100-104 and 105-109, which no choice has seen:
# python benchmarks/classic_control.py --envs CartPole --configs default,tuned \
#   --tuned-file benchmarks/results/tuning/cartpole_variance/candidate.yml --seeds 10 --workers 2 \
#   --out-dir benchmarks/results/tuning/cartpole_variance
CartPole-v1:
  n_timesteps: !!float 5e4
  policy: FuzzyPolicy
  expansion_policy: variance
