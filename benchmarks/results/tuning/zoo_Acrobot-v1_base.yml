Acrobot-v1:
  n_timesteps: 100000
  policy: FuzzyPolicy
