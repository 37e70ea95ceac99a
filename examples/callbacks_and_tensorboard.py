"""Train with SB3's callbacks: evaluations, checkpoints and an early stop, logged to TensorBoard.

Run: python examples/callbacks_and_tensorboard.py   (a few seconds; needs the tensorboard package)
Then: tensorboard --logdir runs/examples/callbacks_and_tensorboard/tensorboard
"""

from pathlib import Path

import gymnasium as gym
from stable_baselines3.common.callbacks import (
    CheckpointCallback,
    EvalCallback,
    StopTrainingOnRewardThreshold,
)
from stable_baselines3.common.monitor import Monitor

from sb3_hfql import HFQL

output = Path("runs/examples/callbacks_and_tensorboard")

model = HFQL("MountainCarContinuous-v0", seed=0, tensorboard_log=str(output / "tensorboard"))

# Every 10,000 steps: two greedy episodes on a separate env; the best model is saved, and training
# stops once the mean reward passes 90 (MountainCarContinuous-v0 counts as solved there).
eval_env = Monitor(gym.make("MountainCarContinuous-v0"))
eval_env.reset(seed=0)  # the same evaluation episodes on every run
evaluation = EvalCallback(
    eval_env,
    eval_freq=10_000,
    n_eval_episodes=2,
    best_model_save_path=str(output / "best"),
    log_path=str(output / "evaluations"),
    callback_on_new_best=StopTrainingOnRewardThreshold(reward_threshold=90, verbose=1),
    verbose=1,
)
checkpoints = CheckpointCallback(save_freq=10_000, save_path=str(output / "checkpoints"), name_prefix="hfql")

model.learn(total_timesteps=100_000, callback=[evaluation, checkpoints], tb_log_name="HFQL")
print(f"stopped after {model.num_timesteps:,} steps; best mean reward {evaluation.best_mean_reward:.1f}")

best = HFQL.load(output / "best" / "best_model.zip")
print(f"best model: {best.n_rules} rules, trained for {best.num_timesteps:,} steps")
print("checkpoints:", ", ".join(sorted(p.name for p in (output / "checkpoints").glob("*.zip"))))
print("TensorBoard runs:", ", ".join(sorted(p.name for p in (output / "tensorboard").iterdir())))
