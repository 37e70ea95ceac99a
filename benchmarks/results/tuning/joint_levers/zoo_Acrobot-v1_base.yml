Acrobot-v1:
  env_wrapper: sb3_hfql.wrappers.AngleObservation
  n_timesteps: 100000
  policy: FuzzyPolicy
