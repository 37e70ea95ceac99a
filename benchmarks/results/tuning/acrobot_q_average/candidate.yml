# A candidate Acrobot-v1 section: the shipped one (the two angles, epsilon kept at 0.02, q_init 100)
# acting on a moving average of q over about 20,000 env steps (q_average_steps; training unchanged).
# Chosen among three time constants (a tenth, a fifth and two fifths of the budget) on the ten tuning
# seeds 0-4 and 10-14 (env seeds 500+):
# python benchmarks/defaults_sweep.py --workers 2 --envs Acrobot --seed-list 0-4,10-14 \
#   --stem defaults_sweep_acrobot_average \
#   --candidates "ac section;ac 10000 average steps;ac 20000 average steps;ac 40000 average steps"
# (the section -154.9, worst -331.6; 10000 -136.2, worst -242.4; 20000 -123.6, worst -151.9; 40000
# -123.0, worst -157.5: 20000 and 40000 tie on the mean, 20000 has the better worst seed). Reported
# against the shipped section on seeds 100-104 and 105-109, which no choice has seen:
# python benchmarks/classic_control.py --envs Acrobot --configs tuned \
#   --tuned-file benchmarks/results/tuning/acrobot_q_average/candidate.yml --seeds 10 --workers 2 \
#   --out-dir benchmarks/results/tuning/acrobot_q_average
Acrobot-v1:
  n_timesteps: !!float 1e5
  policy: FuzzyPolicy
  angle_inputs: auto
  exploration_final_eps: 0.02
  q_init: 100.0
  q_average_steps: 20000
