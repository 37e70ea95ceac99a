Pendulum-v1:
  policy: FuzzyPolicy
  n_timesteps: 20000
  env_wrapper: sb3_hfql.wrappers.AngleObservation
  learning_rate: 0.1924662786537426
  trace_lambda: 0.5
  trace_kind: replacing
  q_init: 100.0
  exploration_initial_eps: 0.23659804058566775
  exploration_fraction: 0.3416963928135945
  max_rules: 300
  expansion_policy: variance
  replay_steps: 4
  replay_buffer_size: 20000
  step_size_decay: 0.0
  exploration_visits: 10.0
  action_centres: 3
  gamma: 0.9442714514130089
