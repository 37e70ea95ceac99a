"""Low-dimensional, bounded views of highway-env's ``lane-keeping-v0`` and ``racetrack-v0``.

Each environment here is a plain :class:`gymnasium.Env` that owns an inner highway-env
environment, forwards a one-dimensional steering action to it and computes its own small
observation (lateral and heading errors to a lane, and their rates) from the inner
vehicle and lane state *after* the step. That side-steps two quirks of highway-env 1.12:
``lane-keeping-v0`` returns the observation from before the step (one step stale), and its
constructor takes no ``render_mode``.

highway-env is an optional extra (``pip install "sb3-hfql[highway]"``). It is imported
lazily, in the constructors, because importing it takes about a second (pygame, pandas,
matplotlib); without it the constructors raise :class:`HighwayEnvNotInstalled`, which is
both a :class:`gymnasium.error.DependencyNotInstalled` and an :class:`ImportError`.
"""

from __future__ import annotations

import math
import os
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.error import DependencyNotInstalled

__all__ = [
    "INSTALL_HINT",
    "HighwayEnvNotInstalled",
    "LaneKeepingEnv",
    "RacetrackEnv",
    "proportional_steering",
]

INSTALL_HINT = 'pip install "sb3-hfql[highway]"'
"""The command that installs the optional highway-env dependency."""

_FD_DT = 1e-3
"""Time step [s] of the central differences that give the instantaneous error rates."""


class HighwayEnvNotInstalled(DependencyNotInstalled, ImportError):
    """highway-env, needed by the environments in this module, is not installed."""


def _import_highway_env() -> None:
    """Import highway-env (registering its ids), or raise :class:`HighwayEnvNotInstalled`."""
    # pygame opens no window with the dummy driver; rgb_array rendering works headless.
    os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
    try:
        import highway_env  # noqa: F401
    except ImportError as exc:
        raise HighwayEnvNotInstalled(
            "The sb3_hfql LaneKeeping and Racetrack environments need highway-env, which is "
            f"not installed. Install it with: {INSTALL_HINT}"
        ) from exc


def _wrap_to_pi(angle: float) -> float:
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


def _lane_errors(lane: Any, position: np.ndarray, heading: float) -> tuple[float, float, float]:
    """``(longitudinal, lateral error, heading error)`` of a pose relative to ``lane``.

    The lateral error is positive on the side of the lane direction rotated by +90 degrees
    (the left in world x-y axes), the heading error ``heading - lane heading`` is
    wrapped to ``[-pi, pi)``: both grow with positive steering.
    """
    longitudinal, lateral = lane.local_coordinates(position)
    return float(longitudinal), float(lateral), _wrap_to_pi(heading - lane.heading_at(longitudinal))


def _vehicle_motion(vehicle: Any) -> tuple[np.ndarray, float]:
    """World velocity [m/s] and yaw rate [rad/s] of a highway-env vehicle right now."""
    heading, speed = float(vehicle.heading), float(vehicle.speed)
    if hasattr(vehicle, "yaw_rate"):  # BicycleVehicle: body-frame (speed, lateral_speed)
        lateral_speed = float(vehicle.lateral_speed)
        c, s = math.cos(heading), math.sin(heading)
        velocity = np.array([c * speed - s * lateral_speed, s * speed + c * lateral_speed])
        return velocity, float(vehicle.yaw_rate)
    # Kinematic Vehicle (see Vehicle.step): slip angle beta from the current steering angle.
    beta = math.atan(0.5 * math.tan(float(vehicle.action["steering"])))
    velocity = speed * np.array([math.cos(heading + beta), math.sin(heading + beta)])
    return velocity, speed * math.sin(beta) / (vehicle.LENGTH / 2.0)


def _lane_error_rates(lane: Any, vehicle: Any) -> tuple[float, float]:
    """Instantaneous d/dt of (lateral error, heading error) relative to ``lane``.

    Central differences of :func:`_lane_errors` along the vehicle's current velocity and yaw
    rate, so they are exact for any lane geometry (straight, circular or sine lanes).
    """
    velocity, yaw_rate = _vehicle_motion(vehicle)
    position, heading = np.asarray(vehicle.position, dtype=np.float64), float(vehicle.heading)
    _, lat_plus, head_plus = _lane_errors(lane, position + velocity * _FD_DT, heading + yaw_rate * _FD_DT)
    _, lat_minus, head_minus = _lane_errors(lane, position - velocity * _FD_DT, heading - yaw_rate * _FD_DT)
    return (lat_plus - lat_minus) / (2 * _FD_DT), _wrap_to_pi(head_plus - head_minus) / (2 * _FD_DT)


def proportional_steering(
    observation: np.ndarray,
    lateral_gain: float = 0.5,
    heading_gain: float = 3.0,
    lookahead_gain: float = 0.0,
) -> np.ndarray:
    """A scripted proportional steering controller for both environments of this module.

    ``a = clip(-(lateral_gain * obs[0] + heading_gain * obs[1] + lookahead_gain * obs[-1]), -1, 1)``:
    it steers against the lateral and heading errors (and, if ``lookahead_gain`` is not 0,
    the last entry of the observation, the look-ahead heading error of :class:`RacetrackEnv`).
    With the default gains it returns about 299.9 of 300 on :class:`LaneKeepingEnv` and about
    289 of 300 on :class:`RacetrackEnv` (whose reward charges 0.15 per unit of steering).

    :return: the float32 action, shape ``(1,)``.
    """
    obs = np.asarray(observation, dtype=np.float64)
    steering = -(lateral_gain * obs[0] + heading_gain * obs[1])
    if lookahead_gain:
        steering -= lookahead_gain * obs[-1]
    return np.array([np.clip(steering, -1.0, 1.0)], dtype=np.float32)


class _LowDimHighwayEnv(gym.Env):
    """What both environments share: the inner env, the action, seeding, rendering, the step limit."""

    metadata: dict[str, Any] = {"render_modes": ["rgb_array"], "render_fps": 10}
    observation_space: spaces.Box

    def __init__(self, render_mode: str | None, max_episode_steps: int) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode must be None or one of {self.metadata['render_modes']}, got {render_mode!r}."
            )
        if int(max_episode_steps) < 1:
            raise ValueError(f"max_episode_steps must be at least 1, got {max_episode_steps}.")
        _import_highway_env()
        self.render_mode = render_mode
        self.max_episode_steps = int(max_episode_steps)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)
        self.inner_env: Any = None
        self._elapsed_steps = 0

    # Subclasses fill in these four.
    def _observe(self) -> np.ndarray:
        raise NotImplementedError

    def _on_inner_reset(self, options: dict[str, Any] | None) -> None:
        """Adjust the inner scene after its reset (nothing by default)."""

    def _off_road(self) -> bool:
        raise NotImplementedError

    def _info(self) -> dict[str, Any]:
        raise NotImplementedError

    def _clip(self, values: list[float]) -> np.ndarray:
        obs = np.asarray(values, dtype=np.float32)
        return np.clip(obs, self.observation_space.low, self.observation_space.high)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        self.inner_env.reset(seed=seed)
        self._on_inner_reset(options)
        self._elapsed_steps = 0
        return self._observe(), self._info()

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        steering = np.clip(np.asarray(action, dtype=np.float32).reshape(1), -1.0, 1.0)
        _, reward, terminated, truncated, _ = self.inner_env.step(steering)
        self._elapsed_steps += 1
        terminated = bool(terminated or self._off_road())
        truncated = bool(truncated or self._elapsed_steps >= self.max_episode_steps)
        info = self._info()
        if terminated or truncated:
            info["is_success"] = not terminated
        return self._observe(), float(reward), terminated, truncated, info

    def render(self) -> np.ndarray | None:
        if self.render_mode is None:
            gym.logger.warn(
                "render() called without a render_mode; construct the environment with "
                'render_mode="rgb_array" to get images.'
            )
            return None
        inner = self.inner_env
        if inner.viewer is None:
            from highway_env.envs.common.graphics import EnvViewer

            inner.viewer = EnvViewer(inner)
        # highway-env's viewer draws nothing when SDL_VIDEODRIVER is "dummy" (a black image),
        # although offscreen drawing on pygame surfaces needs no display: re-enable it.
        inner.viewer.enabled = True
        image = inner.render()
        # Rendering asks the next step to render its intermediate simulation frames too; skip
        # that work, only the frame at the step's end is returned.
        inner.enable_auto_render = False
        return image

    def close(self) -> None:
        if self.inner_env is not None:
            self.inner_env.close()


class LaneKeepingEnv(_LowDimHighwayEnv):
    """
    ## Description

    Lane keeping on highway-env's `lane-keeping-v0` road, seen through four numbers. A
    dynamical bicycle model (`BicycleVehicle`, with tyre slip) drives at a constant 8.3 m/s
    along a sinusoidal lane (`SineLane`: amplitude 5 m, period 100 m, width 10 m, 500 m long)
    and must stay in it by steering only. The observation is computed by this class from the
    vehicle and lane state after each step, so unlike the raw `lane-keeping-v0` observation
    (which is the one from *before* the step) it is never stale, and has no sensor noise.

    The vehicle starts on the sine lane itself: highway-env's own lead-in (a straight lane and
    a connector joined to the sine lane with a 0.67 rad kink) is skipped, so the reference
    lane never switches during an episode.

    ## Observation Space

    The observation is a float32 `ndarray` with shape `(4,)`, clipped into these bounds:

    | Num | Observation                                        | Min  | Max | Unit  |
    |-----|----------------------------------------------------|------|-----|-------|
    | 0   | lateral error: offset from the lane centre         | -5   | 5   | m     |
    | 1   | heading error: vehicle heading - lane heading      | -1   | 1   | rad   |
    | 2   | lateral error rate                                 | -5   | 5   | m/s   |
    | 3   | heading error rate                                 | -2   | 2   | rad/s |

    Positive errors are to the left of the lane in world x-y axes (highway-env draws y
    downwards, so to the right on screen); positive steering makes both grow. The
    lateral bound is the lane's half-width (the episode ends beyond it). The rates are
    instantaneous (central differences along the current velocity and yaw rate).

    ## Action Space

    A float32 `ndarray` with shape `(1,)` in `[-1, 1]` (clipped): the front-wheel steering
    angle `a * pi / 3` rad, passed as is to the inner `ContinuousAction` (lateral only,
    dynamical). Positive steering increases the heading (turns left in world axes).

    ## Reward

    The inner env's reward `1 - (lateral error / 10 m)^2`: 1 on the centre line, 0.75 at the
    lane edge. Leaving the lane ends the episode, so the return is mostly the number of steps
    survived: any policy that stays in the lane for 300 steps earns at least 225. The scripted
    proportional controller `proportional_steering(obs)` earns about 299.9 of the at most 300
    (`max_episode_steps`); steering at random leaves the lane in 10-40 steps.

    ## Starting State

    highway-env's scene is reset (seeded with the `reset` seed), then the vehicle is placed
    with `self.np_random` at a longitudinal position uniform in `[0, 100)` m along the sine
    lane (any phase of the sine), a lateral error uniform in `[-3, 3]` m and a heading error
    uniform in `[-0.15, 0.15]` rad, with zero lateral speed and yaw rate. With
    `randomize_start=False` it always starts at 0 m, -4 m, 0 rad (highway-env's -4 m offset).

    ## Episode End

    1. Termination: the vehicle's centre leaves the lane (|lateral error| > 5 m) or passes
       its end (the inner env itself never terminates).
    2. Truncation: after `max_episode_steps` steps (default 300, i.e. 30 s, about 250 m).

    At the end of an episode `info["is_success"]` is True if it was truncated without leaving
    the lane.

    ## Arguments

    * `render_mode`: None or `"rgb_array"` (highway-env's pygame view, 600x250 pixels).
    * `max_episode_steps`: the step limit (default 300).
    * `randomize_start`: draw the starting pose as above (default True).
    * `config`: extra highway-env configuration merged (shallowly: pass whole sub-dicts) into
      the inner env's config; `"action"` and `"observation"` are ignored.

    ## Version History

    * v0: Initial version (highway-env 1.12).
    """

    metadata: dict[str, Any] = {"render_modes": ["rgb_array"], "render_fps": 10}

    LATERAL_BOUND = 5.0
    HEADING_BOUND = 1.0
    LATERAL_RATE_BOUND = 5.0
    HEADING_RATE_BOUND = 2.0

    def __init__(
        self,
        render_mode: str | None = None,
        max_episode_steps: int = 300,
        randomize_start: bool = True,
        config: dict[str, Any] | None = None,
    ) -> None:
        super().__init__(render_mode, max_episode_steps)
        from highway_env.envs.lane_keeping_env import LaneKeepingEnv as InnerLaneKeepingEnv

        inner_config = {k: v for k, v in (config or {}).items() if k not in ("action", "observation")}
        self.randomize_start = bool(randomize_start)
        # The constructor takes no render_mode: set it afterwards (offscreen rendering is on
        # already, since the config's "offscreen_rendering" was derived from render_mode=None).
        self.inner_env = InnerLaneKeepingEnv(inner_config)
        self.inner_env.render_mode = render_mode
        bounds = np.array(
            [self.LATERAL_BOUND, self.HEADING_BOUND, self.LATERAL_RATE_BOUND, self.HEADING_RATE_BOUND],
            dtype=np.float32,
        )
        self.observation_space = spaces.Box(-bounds, bounds, dtype=np.float32)
        self.lane: Any = None

    def _on_inner_reset(self, options: dict[str, Any] | None) -> None:
        inner = self.inner_env
        lane = inner.road.network.get_lane(("a", "b", 0))  # the sine lane
        inner.lanes = []  # no lane switching inside the inner env: its reward uses this lane too
        inner.lane = lane
        if self.randomize_start:
            longitudinal = float(self.np_random.uniform(0.0, 100.0))
            lateral = float(self.np_random.uniform(-3.0, 3.0))
            heading_error = float(self.np_random.uniform(-0.15, 0.15))
        else:
            longitudinal, lateral, heading_error = 0.0, -4.0, 0.0
        vehicle = inner.vehicle
        vehicle.position = np.asarray(lane.position(longitudinal, lateral), dtype=np.float64)
        vehicle.heading = lane.heading_at(longitudinal) + heading_error
        vehicle.lateral_speed = 0.0
        vehicle.yaw_rate = 0.0
        vehicle.on_state_update()
        inner.trajectory = []
        self.lane = lane

    def _errors(self) -> tuple[float, float, float]:
        vehicle = self.inner_env.vehicle
        return _lane_errors(self.lane, vehicle.position, float(vehicle.heading))

    def _observe(self) -> np.ndarray:
        _, lateral, heading_error = self._errors()
        lateral_rate, heading_rate = _lane_error_rates(self.lane, self.inner_env.vehicle)
        return self._clip([lateral, heading_error, lateral_rate, heading_rate])

    def _off_road(self) -> bool:
        longitudinal, lateral, _ = self._errors()
        return bool(abs(lateral) > self.lane.width / 2 or longitudinal > self.lane.length)

    def _info(self) -> dict[str, Any]:
        longitudinal, lateral, heading_error = self._errors()
        return {
            "longitudinal": longitudinal,
            "lateral_error": lateral,
            "heading_error": heading_error,
            "on_road": not self._off_road(),
        }


class RacetrackEnv(_LowDimHighwayEnv):
    """
    ## Description

    Lane following on highway-env's `racetrack-v0` circuit (two 5 m lanes, about 350 m a
    lap, curve radii 15-30 m), seen through two to four numbers. A kinematic bicycle model
    drives at the constant speed limit, 10 m/s, and steers only. By default there are no
    other vehicles (`other_vehicles=0`): this low-dimensional observation cannot see them.
    The reference lane is the vehicle's current lane (the closest lane of the road network,
    the one highway-env's reward centres on), so the offsets jump when the vehicle changes
    lane. The observation is computed by this class from the vehicle and lane state after
    each step; highway-env's costly occupancy-grid observation is replaced by a trivial one,
    which makes stepping about 20 times faster.

    ## Observation Space

    A float32 `ndarray` of 2 to 4 values, clipped into these bounds (the optional ones are
    appended in this order, so the look-ahead is always last):

    | Num | Observation                                                   | Min   | Max  | Unit |
    |-----|---------------------------------------------------------------|-------|------|------|
    | 0   | lateral offset from the current lane's centre                 | -2.5  | 2.5  | m    |
    | 1   | heading offset: vehicle heading - lane heading                | -1    | 1    | rad  |
    | 2   | lateral offset rate (if `lateral_rate=True`)                  | -5    | 5    | m/s  |
    | 3   | look-ahead heading offset: vehicle heading - heading of the   | -1.5  | 1.5  | rad  |
    |     | lane `lookahead` m ahead along the track (if `lookahead > 0`) |       |      |      |

    The default is `[lateral, heading]`, shape `(2,)`. Positive offsets are to the left in
    world x-y axes (the right on highway-env's y-down render); positive steering makes them
    grow. The lateral bound is the lane's half-width: beyond it, at the track's edge, the
    vehicle is off-road and the episode ends.

    ## Action Space

    A float32 `ndarray` with shape `(1,)` in `[-1, 1]` (clipped): the steering angle
    `a * pi / 4` rad, passed as is to the inner `ContinuousAction` (lateral only). Positive
    steering increases the heading (turns left in world axes).

    ## Reward

    The inner env's reward, in `[0, 1]`: `lmap(1 / (1 + 4 lateral^2) - 0.3 |a| - crashed,
    [-1, 1] -> [0, 1])`, times 0 once off-road: 1 per step on the lane centre without
    steering, 0.6 at 1 m off-centre. Curves need steering, so about 290 of 300 is the best
    return in practice: the scripted proportional controller `proportional_steering(obs)`
    earns about 289 (`proportional_steering(obs, 1.0, 1.0, 0.5)` with `lookahead=5` too);
    steering at random leaves the track in 3-25 steps.

    ## Starting State

    highway-env's (seeded with the `reset` seed): on one of the two lanes of the first
    straight, chosen uniformly, 20-50 m along it, centred and aligned, at 10 m/s.

    ## Episode End

    1. Termination: the vehicle leaves the track (off-road) or crashes (inner env).
    2. Truncation: after `max_episode_steps` steps (default 300, i.e. 60 s at 5 Hz, about
       1.7 laps; the inner env's `duration` is set to match).

    At the end of an episode `info["is_success"]` is True if it was truncated without leaving
    the track or crashing.

    ## Arguments

    * `render_mode`: None or `"rgb_array"` (highway-env's pygame view, 600x600 pixels).
    * `max_episode_steps`: the step limit (default 300).
    * `lateral_rate`: add the lateral offset rate (default False).
    * `lookahead`: distance [m] of the look-ahead heading offset, e.g. 5; 0 or None (the
      default) leaves it out.
    * `other_vehicles`: highway-env's `other_vehicles` (default 0, no traffic).
    * `config`: extra highway-env configuration merged (shallowly: pass whole sub-dicts) into
      the inner env's config; `"action"` and `"observation"` are ignored.

    ## Version History

    * v0: Initial version (highway-env 1.12).
    """

    metadata: dict[str, Any] = {"render_modes": ["rgb_array"], "render_fps": 5}

    LATERAL_BOUND = 2.5
    HEADING_BOUND = 1.0
    LATERAL_RATE_BOUND = 5.0
    LOOKAHEAD_HEADING_BOUND = 1.5

    def __init__(
        self,
        render_mode: str | None = None,
        max_episode_steps: int = 300,
        lateral_rate: bool = False,
        lookahead: float | None = None,
        other_vehicles: int = 0,
        config: dict[str, Any] | None = None,
    ) -> None:
        super().__init__(render_mode, max_episode_steps)
        from highway_env.envs.racetrack_env import RacetrackEnv as InnerRacetrackEnv

        self.lateral_rate = bool(lateral_rate)
        self.lookahead = float(lookahead or 0.0)
        if self.lookahead < 0:
            raise ValueError(f"lookahead must be non-negative, got {lookahead}.")
        inner_config = {k: v for k, v in (config or {}).items() if k not in ("action", "observation")}
        inner_config.setdefault("other_vehicles", int(other_vehicles))
        # The inner observation is ignored: a trivial one (the float env.time, no space)
        # instead of the default occupancy grid, which costs most of the step time.
        inner_config["observation"] = {"type": "AttributesObservation", "attributes": ["time"]}
        self.inner_env = InnerRacetrackEnv(inner_config, render_mode=render_mode)
        frequency = self.inner_env.config["policy_frequency"]
        self.inner_env.configure({"duration": self.max_episode_steps / frequency})

        low = [-self.LATERAL_BOUND, -self.HEADING_BOUND]
        if self.lateral_rate:
            low.append(-self.LATERAL_RATE_BOUND)
        if self.lookahead > 0:
            low.append(-self.LOOKAHEAD_HEADING_BOUND)
        bounds = -np.array(low, dtype=np.float32)
        self.observation_space = spaces.Box(-bounds, bounds, dtype=np.float32)

    def _lookahead_heading(self, lane_index: Any, lane: Any, longitudinal: float) -> float:
        """Heading of the track ``self.lookahead`` m ahead, following the next lanes."""
        network = self.inner_env.road.network
        remaining = longitudinal + self.lookahead
        for _ in range(16):  # lanes are longer than a metre: a bound that is never reached
            if remaining <= lane.length:
                break
            remaining -= lane.length
            lane_index = network.next_lane(lane_index, position=lane.position(lane.length, 0.0))
            lane = network.get_lane(lane_index)
        return float(lane.heading_at(min(remaining, lane.length)))

    def _observe(self) -> np.ndarray:
        vehicle = self.inner_env.vehicle
        lane = vehicle.lane
        longitudinal, lateral, heading_error = _lane_errors(lane, vehicle.position, float(vehicle.heading))
        values = [lateral, heading_error]
        if self.lateral_rate:
            values.append(_lane_error_rates(lane, vehicle)[0])
        if self.lookahead > 0:
            ahead = self._lookahead_heading(vehicle.lane_index, lane, longitudinal)
            values.append(_wrap_to_pi(float(vehicle.heading) - ahead))
        return self._clip(values)

    def _off_road(self) -> bool:
        return not bool(self.inner_env.vehicle.on_road)

    def _info(self) -> dict[str, Any]:
        vehicle = self.inner_env.vehicle
        return {
            "lane_index": vehicle.lane_index,
            "on_road": bool(vehicle.on_road),
            "crashed": bool(vehicle.crashed),
        }
