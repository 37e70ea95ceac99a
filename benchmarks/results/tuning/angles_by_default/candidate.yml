# Not a tuned section: the defaults before angle_inputs="detect" became the default (2026-12-24),
# which read every input as it is (angle_inputs: null), run as the "tuned, candidate" rows so that
# the new defaults (the "default" rows: Pendulum's and Acrobot's (cos, sin) pairs read as angles)
# and the old ones train on the same seeds, 100-109, in one file. The choice was made on tuning
# seeds 0-4 and 10-14 (benchmarks/results/defaults_sweep_angle_03.md: "angle" is angle_inputs="auto",
# which learns what "detect" learns on both tasks bit for bit, tests/test_angle_inputs.py):
# python benchmarks/defaults_sweep.py --workers 2 --envs Pendulum,Acrobot --seed-list 0-4,10-14 \
#   --stem defaults_sweep_angle_03 --candidates "current;angle"
# Reported with:
# python benchmarks/classic_control.py --envs Pendulum,Acrobot --configs default,tuned \
#   --tuned-file benchmarks/results/tuning/angles_by_default/candidate.yml --seeds 10 --workers 2 \
#   --out-dir benchmarks/results/tuning/angles_by_default
Pendulum-v1:
  n_timesteps: !!float 2e4
  policy: FuzzyPolicy
  angle_inputs: null

Acrobot-v1:
  n_timesteps: !!float 1e5
  policy: FuzzyPolicy
  angle_inputs: null
