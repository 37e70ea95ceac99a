Pendulum-v1:
  policy: FuzzyPolicy
  n_timesteps: 20000
  env_wrapper: sb3_hfql.wrappers.AngleObservation
  learning_rate: 0.35870469015462075
  trace_lambda: 0.8
  trace_kind: replacing
  q_init: 10.0
  exploration_initial_eps: 0.2684631647423224
  exploration_fraction: 0.3046675373629733
  max_rules: 3000
  expansion_policy: variance
  replay_steps: 4
  replay_buffer_size: 1000
  step_size_decay: 0.0
  exploration_visits: 10.0
  action_centres: 3
  gamma: 0.9500699436224762
