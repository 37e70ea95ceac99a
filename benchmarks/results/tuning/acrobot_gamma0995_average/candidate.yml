# A candidate Acrobot-v1 section: the shipped one (the two angles, epsilon kept at 0.02, q_init 100,
# acting on a moving average of q over about 2,000 env steps) with gamma 0.995. Chosen on the ten
# tuning seeds 0-4 and 10-14 (python benchmarks/defaults_sweep.py --workers 2 --envs Acrobot
# --seed-list 0-4,10-14 --stem defaults_sweep_acrobot_averaged --candidates "ac section;ac alpha 0.05;
# ac gamma 0.995;ac lambda 0.8;ac 2 replays;ac 3000 rules;ac 10 samples"): -114.9 (worst -128.6)
# against the section's -163.7 (worst -465.2). gamma 0.995 without the average had reached -124.6 on
# seeds 100-104 and -218.1 on 105-109 (one seed at -500; benchmarks/results/tuning/acrobot_gamma0995/).
# python benchmarks/classic_control.py --envs Acrobot --configs tuned \
#   --tuned-file benchmarks/results/tuning/acrobot_gamma0995_average/candidate.yml --seeds 10 --workers 2 \
#   --out-dir benchmarks/results/tuning/acrobot_gamma0995_average
Acrobot-v1:
  n_timesteps: !!float 1e5
  policy: FuzzyPolicy
  angle_inputs: auto
  exploration_final_eps: 0.02
  q_init: 100.0
  q_average_steps: 2000
  gamma: 0.995
