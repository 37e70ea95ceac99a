LunarLander-v3:
  policy: FuzzyPolicy
  n_timesteps: 300000
  learning_rate: 0.07808609138084037
  trace_lambda: 0.0
  trace_kind: accumulating
  q_init: 1.0
  exploration_initial_eps: 0.19758119191378753
  exploration_fraction: 0.0825320201209026
  max_rules: 100
  expansion_policy: td_error
  gamma: 0.9903469657040886
