# A candidate Acrobot-v1 section: the shipped one (the defaults with angle_inputs: auto) with
# learning_rate 0.05, the best of six neighbours on tuning seeds 0-4 (env seeds 500+):
# python benchmarks/defaults_sweep.py --workers 2 --envs Acrobot --seeds 5 --stem defaults_sweep_acrobot \
#   --candidates "ac section;ac alpha 0.2;ac alpha 0.05;ac lambda 0.8;ac lambda 0.95;ac q_init 0;ac fuzzy"
Acrobot-v1:
  n_timesteps: !!float 1e5
  policy: FuzzyPolicy
  angle_inputs: auto
  learning_rate: 0.05
