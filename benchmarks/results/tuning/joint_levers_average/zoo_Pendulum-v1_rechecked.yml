Pendulum-v1:
  policy: FuzzyPolicy
  n_timesteps: 20000
  env_wrapper: sb3_hfql.wrappers.AngleObservation
  learning_rate: 0.25424850458155024
  trace_lambda: 0.9
  trace_kind: replacing
  q_init: 100.0
  exploration_initial_eps: 0.2741241236535801
  exploration_fraction: 0.37845319459204413
  max_rules: 300
  expansion_policy: variance
  replay_steps: 4
  replay_buffer_size: 1000
  exploration_visits: 10.0
  q_average_steps: 2000
  gamma: 0.908207501820133
