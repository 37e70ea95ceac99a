"""Export a model as JSON + NPZ (no pickle), import it back, and check it acts identically.

Run: python examples/export_and_import.py   (a few seconds)
Writes: runs/examples/export_and_import/hfql_mcc.json and hfql_mcc.npz
"""

import json
from pathlib import Path

import gymnasium as gym
import numpy as np

from sb3_hfql import HFQL

output = Path("runs/examples/export_and_import")

model = HFQL("MountainCarContinuous-v0", seed=0).learn(20_000)
json_path, npz_path = model.export(output / "hfql_mcc")

document = json.loads(json_path.read_text())
hyperparameters = document["hyperparameters"]
print(f"wrote {json_path.name} and {npz_path.name} (format version {document['format_version']})")
print(f"hyperparameters: grid {hyperparameters['grid']}, q_init {hyperparameters['q_init']}, ...")
print(f"arrays: {', '.join(sorted(document['arrays']))}")

# from_export checks the checksums, shapes and dtypes before it builds the model; it unpickles nothing.
# The env is optional: without one the model predicts; with one it can go on learning.
imported = HFQL.from_export(output / "hfql_mcc", env=gym.make("MountainCarContinuous-v0"))

rng = np.random.default_rng(0)
low, high = model.observation_space.low, model.observation_space.high
observations = rng.uniform(low, high, size=(1_000, 2)).astype(np.float32)
actions, _ = model.predict(observations, deterministic=True)
imported_actions, _ = imported.predict(observations, deterministic=True)
assert np.array_equal(actions, imported_actions)
print(f"the imported model ({imported.n_rules} rules) takes the same action on all 1,000 observations")

imported.learn(5_000, reset_num_timesteps=False)
print(f"training continued to {imported.num_timesteps:,} steps")
