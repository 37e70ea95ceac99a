Acrobot-v1:
  policy: FuzzyPolicy
  n_timesteps: 100000
  env_wrapper: sb3_hfql.wrappers.AngleObservation
  learning_rate: 0.26092940866919
  trace_lambda: 0.5
  trace_kind: accumulating
  q_init: 100.0
  exploration_initial_eps: 0.1771273478007363
  exploration_fraction: 0.37304313812224144
  max_rules: 100
  expansion_policy: td_error
  gamma: 0.9906138682881774
