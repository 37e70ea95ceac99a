# A candidate CartPole-v1 section: the shipped one (the defaults with the variance policy) with
# exploration kept at epsilon 0.01 after the first tenth of training instead of falling to 0. The best
# of nine neighbours of the section on ten tuning seeds (0-4 and 10-14, env seeds 500+):
# python benchmarks/defaults_sweep.py --workers 2 --envs CartPole --seed-list 0-4,10-14 \
#   --stem defaults_sweep_cartpole_section --candidates "cp section;cp eps end 0.01;..."
# (468.0, worst 412.6, against the section's 457.8, worst 346.6). Reported against the defaults on
# seeds 100-104 and 105-109:
# python benchmarks/classic_control.py --envs CartPole --configs default,tuned \
#   --tuned-file benchmarks/results/tuning/cartpole_eps_end/candidate.yml --seeds 10 --workers 2 \
#   --out-dir benchmarks/results/tuning/cartpole_eps_end
CartPole-v1:
  n_timesteps: !!float 5e4
  policy: FuzzyPolicy
  expansion_policy: variance
  exploration_final_eps: 0.01
