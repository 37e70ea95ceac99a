LunarLander-v3:
  n_timesteps: 300000
  policy: FuzzyPolicy
