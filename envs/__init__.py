"""Gymnasium environments of sb3-hfql, registered under the namespace ``sb3_hfql/``.

Importing this package (``import sb3_hfql`` does it) registers every id below; a second
import registers nothing twice. ``gym.make("sb3_hfql:sb3_hfql/RobotNav-v0")`` imports the
package on demand.
"""

from __future__ import annotations

import gymnasium as gym

_REGISTRATIONS: dict[str, dict] = {
    "sb3_hfql/PaperMountainCar-v0": {
        "entry_point": "sb3_hfql.envs.mountain_car:PaperMountainCarEnv",
        "max_episode_steps": 10_000,
    },
    "sb3_hfql/PaperMountainCarDiscrete-v0": {
        "entry_point": "sb3_hfql.envs.mountain_car:PaperMountainCarDiscreteEnv",
        "max_episode_steps": 10_000,
    },
    "sb3_hfql/RobotNav-v0": {
        "entry_point": "sb3_hfql.envs.robot_nav:RobotNavEnv",
        "max_episode_steps": 400,
        "reward_threshold": 13.0,
    },
    "sb3_hfql/RobotNavEmpty-v0": {
        "entry_point": "sb3_hfql.envs.robot_nav:RobotNavEnv",
        "max_episode_steps": 400,
        "reward_threshold": 14.0,
        "kwargs": {"n_obstacles": 0},
    },
    "sb3_hfql/LaneKeeping-v0": {
        "entry_point": "sb3_hfql.envs.highway:LaneKeepingEnv",
        "max_episode_steps": 300,
        "reward_threshold": 295.0,
    },
    "sb3_hfql/Racetrack-v0": {
        "entry_point": "sb3_hfql.envs.highway:RacetrackEnv",
        "max_episode_steps": 300,
        "reward_threshold": 280.0,
    },
}


def register_envs() -> None:
    """Register the ids above with Gymnasium, skipping any that are registered already."""
    for env_id, spec in _REGISTRATIONS.items():
        if env_id not in gym.registry:
            gym.register(id=env_id, **spec)


register_envs()

ENV_IDS = tuple(_REGISTRATIONS)
__all__ = ["ENV_IDS", "register_envs"]
