# A candidate Acrobot-v1 section: the shipped one (the two angles, epsilon kept at 0.02, q_init 100)
# acting on a moving average of q over about 2,000 env steps (q_average_steps; training unchanged).
# The value: the one python benchmarks/levers.py --phase both --levers q_average_steps --rerun-shipped
# --envs CartPole,Acrobot,MountainCar,MountainCarContinuous,LunarLander --workers 2 --out-dir
# benchmarks/results/levers_q_average chose on tuning seeds 0-4 (mean share over the five tasks: 2000
# 86.6 %, off 86.2 %, 20000 85.8 %; Acrobot's median -110.1 against -120.9) and reported on seeds
# 100-104 (Acrobot -114.4 +- 18.9, worst -138.2, against the section's -128.2 +- 38.5, worst -183.2).
# The second check, on seeds 105-109 as well (the shipped section there: -126.7,
# benchmarks/results/tuning/acrobot_eps_end/):
# python benchmarks/classic_control.py --envs Acrobot --configs default,tuned \
#   --tuned-file benchmarks/results/tuning/acrobot_q_average_2000/candidate.yml --seeds 10 --workers 2 \
#   --out-dir benchmarks/results/tuning/acrobot_q_average_2000
Acrobot-v1:
  n_timesteps: !!float 1e5
  policy: FuzzyPolicy
  angle_inputs: auto
  exploration_final_eps: 0.02
  q_init: 100.0
  q_average_steps: 2000
