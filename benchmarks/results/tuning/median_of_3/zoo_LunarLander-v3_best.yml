LunarLander-v3:
  policy: FuzzyPolicy
  n_timesteps: 300000
  learning_rate: 0.019368963313346803
  trace_lambda: 0.0
  trace_kind: accumulating
  q_init: 0.0
  exploration_initial_eps: 0.2198758712591617
  exploration_fraction: 0.31932122548834163
  max_rules: 100
  expansion_policy: td_error
  gamma: 0.9839040209300209
