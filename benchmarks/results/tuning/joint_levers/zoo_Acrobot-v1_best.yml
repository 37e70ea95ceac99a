Acrobot-v1:
  policy: FuzzyPolicy
  n_timesteps: 100000
  env_wrapper: sb3_hfql.wrappers.AngleObservation
  learning_rate: 0.25712085759234987
  trace_lambda: 0.5
  trace_kind: replacing
  q_init: 100.0
  exploration_initial_eps: 0.21301846909225666
  exploration_fraction: 0.18647426149869128
  max_rules: 100
  expansion_policy: td_error
  step_size_decay: 0.0
  exploration_visits: 10.0
  gamma: 0.994032637853028
