CartPole-v1:
  policy: FuzzyPolicy
  n_timesteps: 50000
  learning_rate: 0.31783756060400514
  trace_lambda: 0.8
  trace_kind: accumulating
  q_init: 10.0
  exploration_initial_eps: 0.16891151522729636
  exploration_fraction: 0.46228317281092146
  max_rules: 1000
  expansion_policy: variance
  replay_steps: 1
  replay_buffer_size: 20000
  step_size_decay: 0.0
  exploration_visits: 1.0
  gamma: 0.996575876233026
