MountainCar-v0:
  n_timesteps: 120000
  policy: FuzzyPolicy
