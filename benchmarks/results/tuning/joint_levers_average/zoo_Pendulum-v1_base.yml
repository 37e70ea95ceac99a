Pendulum-v1:
  env_wrapper: sb3_hfql.wrappers.AngleObservation
  n_timesteps: 20000
  policy: FuzzyPolicy
