LunarLander-v3:
  policy: FuzzyPolicy
  n_timesteps: 300000
  learning_rate: 0.05526456585920459
  trace_lambda: 0.8
  trace_kind: replacing
  q_init: 1.0
  exploration_initial_eps: 0.038386670334547526
  exploration_fraction: 0.07848724647573622
  max_rules: 300
  expansion_policy: td_error
  step_size_decay: 0.0
  exploration_visits: 0.0
  gamma: 0.9694106502553572
