Pendulum-v1:
  policy: FuzzyPolicy
  n_timesteps: 20000
  env_wrapper: sb3_hfql.wrappers.AngleObservation
  learning_rate: 0.09843240427016645
  trace_lambda: 0.95
  trace_kind: accumulating
  q_init: 1.0
  exploration_initial_eps: 0.10968481866526487
  exploration_fraction: 0.17991407592860975
  max_rules: 1000
  expansion_policy: variance
  gamma: 0.9957405477470163
