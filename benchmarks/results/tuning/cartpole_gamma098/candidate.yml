# A candidate CartPole-v1 section: the shipped one (the defaults with the paper's variance policy and
# epsilon ending at 0.01) with the discount 0.98 instead of 0.99. Chosen among ten neighbours of the
# section on the ten tuning seeds 0-4 and 10-14 (env seeds 500+):
# python benchmarks/defaults_sweep.py --workers 2 --envs CartPole --seed-list 0-4,10-14 \
#   --stem defaults_sweep_cartpole_section2 --candidates "cp section;cp lambda 0.8;cp eps end 0.005;\
#   cp eps end 0.02;cp eps 0.2;cp 10 samples;cp 15 samples;cp alpha 0.08;cp gamma 0.98;cp 1000 rules;cp 3000 rules"
# (gamma 0.98: 481.0, worst 445.3; the section 468.0, worst 412.6). Reported against the defaults on
# seeds 100-104 and 105-109, which no choice has seen:
# python benchmarks/classic_control.py --envs CartPole --configs default,tuned \
#   --tuned-file benchmarks/results/tuning/cartpole_gamma098/candidate.yml --seeds 10 --workers 2 \
#   --out-dir benchmarks/results/tuning/cartpole_gamma098
CartPole-v1:
  n_timesteps: !!float 5e4
  policy: FuzzyPolicy
  expansion_policy: variance
  exploration_final_eps: 0.01
  gamma: 0.98
