# A candidate Acrobot-v1 section: the shipped one (the defaults reading the two angles) with
# exploration kept at epsilon 0.02 after the first tenth of training instead of falling to 0.
# Chosen among seven neighbours of the section on tuning seeds 0-4 (env seeds 500+):
# python benchmarks/defaults_sweep.py --workers 2 --envs Acrobot --seed-list 0-4 --stem defaults_sweep_acrobot_more \
#   --candidates "ac section;ac variance;ac 10 samples;ac 50 samples;ac gamma 0.98;ac eps end 0.02;ac 2 replays;ac visits 10"
# (2 replays -123.1, eps end 0.02 -124.5, the section -132.0), then the two best on tuning seeds 10-14
# (--seed-list 10-14 --candidates "ac section;ac 2 replays;ac eps end 0.02" --stem defaults_sweep_acrobot_more_check:
# -185.2 for eps end 0.02, -239.6 for 2 replays, -208.3 for the section). Reported against the defaults
# on seeds 100-104 and 105-109, which no choice has seen:
# python benchmarks/classic_control.py --envs Acrobot --configs default,tuned \
#   --tuned-file benchmarks/results/tuning/acrobot_eps_end/candidate.yml --seeds 10 --workers 2 \
#   --out-dir benchmarks/results/tuning/acrobot_eps_end
Acrobot-v1:
  n_timesteps: !!float 1e5
  policy: FuzzyPolicy
  angle_inputs: auto
  exploration_final_eps: 0.02
