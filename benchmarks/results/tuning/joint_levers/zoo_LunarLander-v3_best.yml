LunarLander-v3:
  policy: FuzzyPolicy
  n_timesteps: 300000
  learning_rate: 0.07727899305156825
  trace_lambda: 0.8
  trace_kind: replacing
  q_init: 1.0
  exploration_initial_eps: 0.03148195955539305
  exploration_fraction: 0.10031469083856454
  max_rules: 100
  expansion_policy: td_error
  step_size_decay: 0.0
  exploration_visits: 0.0
  gamma: 0.9475245506900721
