# A candidate Acrobot-v1 section: the shipped one (the defaults, which read the two angles, with
# epsilon kept at 0.02) with the discount 0.995 instead of 0.99. Chosen among six neighbours of the
# section on the ten tuning seeds 0-4 and 10-14 (env seeds 500+):
# python benchmarks/defaults_sweep.py --workers 2 --envs Acrobot --seed-list 0-4,10-14 \
#   --stem defaults_sweep_acrobot_explore --candidates "ac section;ac eps end 0.01;ac eps end 0.04;\
#   ac explore 0.2;ac explore 0.05;ac gamma 0.995;ac eps 0.2"
# (gamma 0.995: -118.3, worst -153.2; the section -154.9, worst -331.6). Reported against the
# defaults on seeds 100-104 and 105-109, which no choice has seen:
# python benchmarks/classic_control.py --envs Acrobot --configs default,tuned \
#   --tuned-file benchmarks/results/tuning/acrobot_gamma0995/candidate.yml --seeds 10 --workers 2 \
#   --out-dir benchmarks/results/tuning/acrobot_gamma0995
Acrobot-v1:
  n_timesteps: !!float 1e5
  policy: FuzzyPolicy
  angle_inputs: auto
  exploration_final_eps: 0.02
  gamma: 0.995
