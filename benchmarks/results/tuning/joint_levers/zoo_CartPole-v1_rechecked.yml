CartPole-v1:
  policy: FuzzyPolicy
  n_timesteps: 50000
