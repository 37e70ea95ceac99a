Acrobot-v1:
  policy: FuzzyPolicy
  n_timesteps: 100000
  env_wrapper: sb3_hfql.wrappers.AngleObservation
