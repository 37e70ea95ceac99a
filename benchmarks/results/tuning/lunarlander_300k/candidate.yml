# Not a tuned section: HFQL's defaults at LunarLander-v3's section's budget (300k steps), run as
# the "tuned, candidate" rows on the reporting seeds 100-109, beside the section itself
# (benchmarks/results/tuning/lunarlander_section/, seeds 105-109; seeds 100-104 are the main
# classic_control.md's). Put forward on tuning seeds 0-4 and 10-14
# (benchmarks/results/defaults_sweep_lunarlander_300k.md: the defaults -33.8, the section -40.2):
# python benchmarks/defaults_sweep.py --workers 2 --envs LunarLander --seed-list 0-4,10-14 \
#   --candidates "ll section;defaults, 300000 steps" --stem defaults_sweep_lunarlander_300k
# Reported with:
# python benchmarks/classic_control.py --envs LunarLander --configs tuned \
#   --tuned-file benchmarks/results/tuning/lunarlander_300k/candidate.yml --seeds 10 --workers 2 \
#   --out-dir benchmarks/results/tuning/lunarlander_300k
# python benchmarks/classic_control.py --envs LunarLander --configs tuned --seeds 5 \
#   --seed-offset 105 --workers 2 --out-dir benchmarks/results/tuning/lunarlander_section
LunarLander-v3:
  n_timesteps: !!float 3e5
  policy: FuzzyPolicy
