MountainCar-v0:
  policy: FuzzyPolicy
  n_timesteps: 120000
  learning_rate: 0.02074173833782358
  trace_lambda: 0.9
  trace_kind: replacing
  q_init: 0.0
  exploration_initial_eps: 0.26093525374487786
  exploration_fraction: 0.01756280761275117
  grid: 4
  gamma: 0.997750880907136
  max_rules: null
