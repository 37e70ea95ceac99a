CartPole-v1:
  policy: FuzzyPolicy
  n_timesteps: 50000
  learning_rate: 0.19805969956295297
  trace_lambda: 0.8
  trace_kind: replacing
  q_init: 10.0
  exploration_initial_eps: 0.26367329031888703
  exploration_fraction: 0.4947250320790161
  max_rules: 300
  expansion_policy: td_error
  gamma: 0.9803800668075899
