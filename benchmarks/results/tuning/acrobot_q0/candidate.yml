# Acrobot-v1's section (the angles, epsilon ending at 0.02) with q_init 0, what the defaults past two
# inputs resolve to on Acrobot since 2026-12-24 (the section pins 100, the value it was measured with).
# On the ten tuning seeds (benchmarks/results/defaults_sweep_acrobot_q.md):
# python benchmarks/defaults_sweep.py --workers 2 --envs Acrobot --seed-list 0-4,10-14 \
#   --stem defaults_sweep_acrobot_q --candidates "ac section;ac q_init 0"
# -148.1 against the section's -154.9. Reported with:
# python benchmarks/classic_control.py --envs Acrobot --configs tuned \
#   --tuned-file benchmarks/results/tuning/acrobot_q0/candidate.yml --seeds 10 --workers 2 \
#   --out-dir benchmarks/results/tuning/acrobot_q0
# (the section itself, on the same seeds: benchmarks/results/tuning/acrobot_eps_end/)
Acrobot-v1:
  n_timesteps: !!float 1e5
  policy: FuzzyPolicy
  angle_inputs: auto
  exploration_final_eps: 0.02
  q_init: 0.0
