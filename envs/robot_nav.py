"""A unicycle robot driving to a goal among circular obstacles, seen through a few range sensors.

The observation is deliberately small (three sector ranges, the goal distance and the heading
error) so that a fuzzy rule base or a table over it can learn the task.
"""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import logger, spaces

__all__ = ["RobotNavEnv", "cast_rays", "goal_seeking_action"]


def cast_rays(
    origin: np.ndarray,
    angles: np.ndarray,
    obstacles: np.ndarray,
    arena_size: float,
    max_range: float,
) -> np.ndarray:
    """Distance along each ray from ``origin`` to the first wall or obstacle, capped at ``max_range``.

    :param origin: ray start ``(x, y)`` in metres, inside the arena ``[0, arena_size]^2``.
    :param angles: absolute ray directions in radians, shape ``(n_rays,)``.
    :param obstacles: circles as rows ``(x, y, radius)``, shape ``(n_obstacles, 3)``.
    :param arena_size: side of the square arena in metres (walls at 0 and ``arena_size``).
    :param max_range: the sensor range in metres.
    :return: float64 distances, shape ``(n_rays,)``; 0 for a ray starting inside an obstacle.
    """
    origin = np.asarray(origin, dtype=np.float64)
    angles = np.asarray(angles, dtype=np.float64)
    directions = np.stack([np.cos(angles), np.sin(angles)], axis=-1)  # (n_rays, 2)

    # Walls: along each axis the ray leaves through the wall it heads for.
    with np.errstate(divide="ignore", invalid="ignore"):
        wall_t = np.where(
            directions > 0,
            (arena_size - origin) / directions,
            np.where(directions < 0, -origin / directions, np.inf),
        )
    ranges = np.min(np.maximum(wall_t, 0.0), axis=-1)

    obstacles = np.asarray(obstacles, dtype=np.float64).reshape(-1, 3)
    if len(obstacles):
        # |origin + t u - c|^2 = r^2 with |u| = 1:  t^2 + 2 b t + c0 = 0.
        offset = origin - obstacles[:, :2]  # (n_obstacles, 2)
        b = directions @ offset.T  # (n_rays, n_obstacles)
        c0 = np.sum(offset**2, axis=-1) - obstacles[:, 2] ** 2  # (n_obstacles,)
        discriminant = b**2 - c0
        t_near = -b - np.sqrt(np.maximum(discriminant, 0.0))
        hit = (discriminant >= 0.0) & (t_near >= 0.0)
        circle_t = np.where(hit, t_near, np.inf)
        circle_t = np.where(c0 <= 0.0, 0.0, circle_t)  # the origin is inside that circle
        ranges = np.minimum(ranges, circle_t.min(axis=-1))

    return np.minimum(ranges, max_range)


class RobotNavEnv(gym.Env):
    """
    ## Description

    A unicycle robot (a disc of radius 0.2 m) drives in a walled square arena towards a goal,
    avoiding circular obstacles that are placed at random on every reset. It senses its
    surroundings with ``n_rays`` range sensors spread evenly over its forward field of view,
    and knows the distance and the bearing to the goal. The sensors are grouped into three
    sectors (left, front, right) and the agent sees only the shortest range in each sector,
    which keeps the observation at five numbers: small enough for a fuzzy or tabular learner.

    ## Observation Space

    The observation is a float32 `ndarray` with shape `(5,)`:

    | Num | Observation                                               | Min | Max | Unit           |
    |-----|-----------------------------------------------------------|-----|-----|----------------|
    | 0   | shortest range in the left sector / `sensor_range`        | 0   | 1   | dimensionless  |
    | 1   | shortest range in the front sector / `sensor_range`       | 0   | 1   | dimensionless  |
    | 2   | shortest range in the right sector / `sensor_range`       | 0   | 1   | dimensionless  |
    | 3   | distance to the goal / arena diagonal                     | 0   | 1   | dimensionless  |
    | 4   | heading error: bearing of the goal minus robot heading    | -pi | pi  | rad            |

    Ranges are measured from the robot's centre to the first wall or obstacle along each ray
    and capped at `sensor_range` (a free ray reads 1). The rays point at angles evenly spaced
    from `+field_of_view / 2` (left) to `-field_of_view / 2` (right) relative to the heading;
    the left and right sectors hold `n_rays // 3` rays each, the front sector the rest. A
    positive heading error means the goal is to the robot's left (turn with positive `a[1]`).

    ## Action Space

    The action is a float32 `ndarray` with shape `(2,)` in `[-1, 1]^2` (clipped):

    | Num | Action     | Mapping                                            | Unit  |
    |-----|------------|----------------------------------------------------|-------|
    | 0   | speed      | `v = max_speed * (a[0] + 1) / 2`, in `[0, 1]`      | m/s   |
    | 1   | turn rate  | `omega = max_turn_rate * a[1]`, in `[-2, 2]`       | rad/s |

    The robot never reverses: `a[0] = -1` stops it, so it can always turn on the spot.

    ## Transition Dynamics

    With `dt = 0.2` s, a semi-implicit Euler step of the unicycle model:

    *heading<sub>t+1</sub> = wrap(heading<sub>t</sub> + omega * dt)*

    *x<sub>t+1</sub> = x<sub>t</sub> + v * cos(heading<sub>t+1</sub>) * dt*,
    *y<sub>t+1</sub> = y<sub>t</sub> + v * sin(heading<sub>t+1</sub>) * dt*

    The robot moves at most 0.2 m per step, less than the smallest obstacle radius, so it
    cannot pass through an obstacle between two steps.

    ## Reward

    *r = progress_weight * (d<sub>t</sub> - d<sub>t+1</sub>) - time_penalty*, where *d* is the
    distance to the goal in metres (`progress_weight = 1`, `time_penalty = 0.01`), plus
    `goal_bonus = +10` on the step that reaches the goal, or `collision_penalty = -10` on the
    step that collides. Driving straight to a goal 7 m away therefore earns about
    7 + 10 - 0.35 = 16.6; the scripted `goal_seeking_action` averages about 15.

    ## Starting State

    On every reset the start position, the goal and the obstacles are drawn with
    `self.np_random` by rejection sampling (a bounded number of tries each):

    1. the robot's position uniformly at least 0.5 m inside the walls, its heading uniformly
       in `[-pi, pi)`;
    2. the goal centre uniformly at least 1 m inside the walls and at least
       `0.4 * arena_size` from the robot (fallback: the start mirrored through the arena
       centre, which is farther than that);
    3. `n_obstacles` discs of radius 0.4-0.8 m, each leaving a free gap of at least 0.8 m to
       the walls and to the other obstacles, 0.3 m to the robot's body and 1 m to the goal
       centre. An obstacle that finds no room is left out, with a warning; `info["n_obstacles"]`
       says how many were placed.

    The gaps are wider than the robot, so the free space is connected and the goal always
    reachable; the robot cannot touch anything while it is within the goal radius.
    `reset(options=...)` can fix the layout instead: `"robot_pose"` `(x, y, heading)`,
    `"goal"` `(x, y)` and `"obstacles"` an `(n, 3)` array of `(x, y, radius)`; the items not
    given are sampled around the given ones.

    ## Episode End

    1. Termination: the robot's centre is within 0.5 m of the goal (`info["is_success"]` is
       True on that step only).
    2. Termination: the robot's disc touches a wall or an obstacle (collision).
    3. Truncation: the step limit of the registered id, 400 steps (80 s).

    Every step's `info` holds `is_success`, `collision` and `distance_to_goal` (m).

    ## Arguments

    ```python
    >>> import gymnasium as gym
    >>> import sb3_hfql.envs
    >>> env = gym.make("sb3_hfql/RobotNav-v0", n_obstacles=4, arena_size=10.0, n_rays=9,
    ...                sensor_range=3.0, field_of_view=np.pi, render_mode="rgb_array")
    >>> env.reset(seed=0)[0].shape
    (5,)

    ```

    * `n_obstacles` (int, default 4): obstacles placed at every reset; `sb3_hfql/RobotNavEmpty-v0`
      uses 0.
    * `arena_size` (float, default 10.0): side of the square arena in metres, at least 4.
    * `n_rays` (int, default 9): range sensors over the field of view, at least 3.
    * `sensor_range` (float, default 3.0): range of every sensor in metres, positive.
    * `field_of_view` (float, default pi): angle covered by the rays in radians, in `(0, 2 pi]`.
    * `render_mode` (str or None): `"rgb_array"` or None.

    ## Version History

    * v0: Initial version.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 5}

    # Robot and task constants (SI units); dt matches render_fps so a video plays in real time.
    robot_radius = 0.2
    goal_radius = 0.5
    max_speed = 1.0
    max_turn_rate = 2.0
    dt = 0.2
    progress_weight = 1.0
    time_penalty = 0.01
    goal_bonus = 10.0
    collision_penalty = -10.0

    # Layout constants (metres): see "Starting State".
    obstacle_radius_range = (0.4, 0.8)
    obstacle_gap = 0.8
    start_wall_clearance = 0.5
    start_obstacle_clearance = 0.3
    goal_clearance = 1.0
    min_goal_distance_fraction = 0.4
    placement_tries = 200
    min_arena_size = 4.0

    def __init__(
        self,
        n_obstacles: int = 4,
        arena_size: float = 10.0,
        n_rays: int = 9,
        sensor_range: float = 3.0,
        field_of_view: float = math.pi,
        render_mode: str | None = None,
    ):
        if isinstance(n_obstacles, bool) or not isinstance(n_obstacles, (int, np.integer)) or n_obstacles < 0:
            raise ValueError(f"n_obstacles must be a non-negative integer, got n_obstacles={n_obstacles!r}.")
        if not np.isfinite(arena_size) or arena_size < self.min_arena_size:
            raise ValueError(
                f"arena_size must be at least {self.min_arena_size} m, got arena_size={arena_size!r}."
            )
        if isinstance(n_rays, bool) or not isinstance(n_rays, (int, np.integer)) or n_rays < 3:
            raise ValueError(
                f"n_rays must be an integer >= 3 (one ray per sector at least), got n_rays={n_rays!r}."
            )
        if not np.isfinite(sensor_range) or sensor_range <= 0:
            raise ValueError(f"sensor_range must be positive, got sensor_range={sensor_range!r}.")
        if not np.isfinite(field_of_view) or not 0 < field_of_view <= 2 * math.pi:
            raise ValueError(f"field_of_view must be in (0, 2 pi] rad, got field_of_view={field_of_view!r}.")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode must be None or one of {self.metadata['render_modes']}, "
                f"got render_mode={render_mode!r}."
            )
        # No layout can hold more discs than the arena's area allows, whatever the sampling.
        min_footprint = math.pi * (self.obstacle_radius_range[0] + self.obstacle_gap / 2) ** 2
        max_obstacles = int((arena_size - self.obstacle_gap) ** 2 / min_footprint)
        if n_obstacles > max_obstacles:
            raise ValueError(
                f"n_obstacles={n_obstacles} cannot fit in a {arena_size} m arena (at most {max_obstacles}); "
                "lower n_obstacles or raise arena_size."
            )

        self.n_obstacles = int(n_obstacles)
        self.arena_size = float(arena_size)
        self.n_rays = int(n_rays)
        self.sensor_range = float(sensor_range)
        self.field_of_view = float(field_of_view)
        self.render_mode = render_mode
        self.arena_diagonal = math.sqrt(2.0) * self.arena_size

        # Relative ray angles from left to right; a full circle must not count its back ray twice.
        if self.field_of_view >= 2 * math.pi:
            self.ray_angles = math.pi - np.arange(self.n_rays) * (2 * math.pi / self.n_rays)
        else:
            self.ray_angles = np.linspace(self.field_of_view / 2, -self.field_of_view / 2, self.n_rays)
        side = self.n_rays // 3
        self.sector_slices = (
            slice(0, side),
            slice(side, self.n_rays - side),
            slice(self.n_rays - side, None),
        )

        self._observation_low = np.array([0.0, 0.0, 0.0, 0.0, -np.pi], dtype=np.float32)
        self._observation_high = np.array([1.0, 1.0, 1.0, 1.0, np.pi], dtype=np.float32)
        self.observation_space = spaces.Box(self._observation_low, self._observation_high, dtype=np.float32)
        self.action_space = spaces.Box(low=-1.0, high=1.0, shape=(2,), dtype=np.float32)

        self.robot_pose = np.zeros(3)  # x, y, heading
        self.goal = np.zeros(2)
        self.obstacles = np.zeros((0, 3))  # rows (x, y, radius)
        self.ranges = np.full(self.n_rays, self.sensor_range)

    # ------------------------------------------------------------------ gym API

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        options = dict(options or {})
        unknown = set(options) - {"robot_pose", "goal", "obstacles"}
        if unknown:
            raise ValueError(
                f"Unknown reset option(s) {sorted(unknown)}; expected 'robot_pose', 'goal' or 'obstacles'."
            )

        if "robot_pose" in options:
            self.robot_pose = _as_array(options["robot_pose"], (3,), "robot_pose")
        else:
            self.robot_pose = self._sample_start()
        if "goal" in options:
            self.goal = _as_array(options["goal"], (2,), "goal")
        else:
            self.goal = self._sample_goal()
        if "obstacles" in options:
            self.obstacles = _as_array(options["obstacles"], (-1, 3), "obstacles")
        else:
            self.obstacles = self._sample_obstacles()

        self.distance_to_goal = self._goal_distance()
        observation = self._observe()
        info = {"distance_to_goal": self.distance_to_goal, "n_obstacles": len(self.obstacles)}
        return observation, info

    def step(self, action):
        action = np.clip(np.asarray(action, dtype=np.float64).reshape(2), -1.0, 1.0)
        speed = self.max_speed * (action[0] + 1.0) / 2.0
        turn_rate = self.max_turn_rate * action[1]

        x, y, heading = self.robot_pose
        heading = _wrap_angle(heading + turn_rate * self.dt)
        x += speed * math.cos(heading) * self.dt
        y += speed * math.sin(heading) * self.dt
        self.robot_pose = np.array([x, y, heading])

        previous_distance = self.distance_to_goal
        self.distance_to_goal = self._goal_distance()
        collision = self._in_collision()
        # The goal keeps a clearance from everything, so a step cannot both collide and succeed.
        is_success = (not collision) and self.distance_to_goal <= self.goal_radius

        reward = self.progress_weight * (previous_distance - self.distance_to_goal) - self.time_penalty
        if collision:
            reward += self.collision_penalty
        elif is_success:
            reward += self.goal_bonus

        observation = self._observe()
        info = {
            "is_success": bool(is_success),
            "collision": bool(collision),
            "distance_to_goal": self.distance_to_goal,
        }
        return observation, float(reward), bool(collision or is_success), False, info

    def render(self):
        if self.render_mode is None:
            assert self.spec is not None
            logger.warn(
                "You are calling render method without specifying any render mode. "
                "You can specify the render_mode at initialization, "
                f'e.g. gym.make("{self.spec.id}", render_mode="rgb_array")'
            )
            return None
        return self._render_frame()

    # ------------------------------------------------------------------ internals

    def _goal_distance(self) -> float:
        return float(math.hypot(self.goal[0] - self.robot_pose[0], self.goal[1] - self.robot_pose[1]))

    def _in_collision(self) -> bool:
        x, y, _ = self.robot_pose
        radius = self.robot_radius
        if min(x, y) <= radius or max(x, y) >= self.arena_size - radius:
            return True
        if len(self.obstacles) == 0:
            return False
        centre_distance = np.hypot(self.obstacles[:, 0] - x, self.obstacles[:, 1] - y)
        return bool(np.any(centre_distance <= self.obstacles[:, 2] + radius))

    def _observe(self) -> np.ndarray:
        x, y, heading = self.robot_pose
        # Clamp the ray origin into the arena: after a wall collision the centre may sit on the wall.
        origin = np.clip([x, y], 0.0, self.arena_size)
        self.ranges = cast_rays(
            origin, heading + self.ray_angles, self.obstacles, self.arena_size, self.sensor_range
        )
        sectors = [self.ranges[s].min() / self.sensor_range for s in self.sector_slices]
        heading_error = _wrap_angle(math.atan2(self.goal[1] - y, self.goal[0] - x) - heading)
        observation = np.array(
            [*sectors, self._goal_distance() / self.arena_diagonal, heading_error], dtype=np.float32
        )
        return np.clip(observation, self._observation_low, self._observation_high)

    def _uniform_points(self, margin: float, count: int) -> np.ndarray:
        return self.np_random.uniform(margin, self.arena_size - margin, size=(count, 2))

    def _sample_start(self) -> np.ndarray:
        position = self._uniform_points(self.start_wall_clearance, 1)[0]
        heading = self.np_random.uniform(-math.pi, math.pi)
        return np.array([position[0], position[1], heading])

    def _sample_goal(self) -> np.ndarray:
        start = self.robot_pose[:2]
        candidates = self._uniform_points(self.goal_clearance, self.placement_tries)
        far_enough = np.hypot(*(candidates - start).T) >= self.min_goal_distance_fraction * self.arena_size
        if far_enough.any():
            return candidates[np.argmax(far_enough)]
        # Fallback: the mirror image of the start through the centre, pulled inside the clearance.
        mirrored = self.arena_size - start
        return np.clip(mirrored, self.goal_clearance, self.arena_size - self.goal_clearance)

    def _sample_obstacles(self) -> np.ndarray:
        low_radius, high_radius = self.obstacle_radius_range
        placed: list[np.ndarray] = []
        for _ in range(self.n_obstacles):
            # All tries for one obstacle drawn at once, the first valid one kept.
            radii = self.np_random.uniform(low_radius, high_radius, size=self.placement_tries)
            margin = radii + self.obstacle_gap
            centres = self.np_random.uniform(
                margin[:, None], self.arena_size - margin[:, None], size=(self.placement_tries, 2)
            )
            valid = np.hypot(*(centres - self.robot_pose[:2]).T) >= (
                radii + self.robot_radius + self.start_obstacle_clearance
            )
            valid &= np.hypot(*(centres - self.goal).T) >= radii + self.goal_clearance
            for other in placed:
                valid &= np.hypot(*(centres - other[:2]).T) >= radii + other[2] + self.obstacle_gap
            if not valid.any():
                logger.warn(
                    f"RobotNavEnv placed only {len(placed)} of n_obstacles={self.n_obstacles} obstacles "
                    f"after {self.placement_tries} tries each; lower n_obstacles or raise arena_size."
                )
                break
            index = int(np.argmax(valid))
            placed.append(np.array([centres[index, 0], centres[index, 1], radii[index]]))
        return np.array(placed, dtype=np.float64).reshape(-1, 3)

    def _render_frame(self) -> np.ndarray:
        from .rendering import Canvas, Viewport

        size = 500
        canvas = Canvas(size, size, background=(255, 255, 255))
        view = Viewport((0.0, 0.0), (self.arena_size, self.arena_size), size, size, margin=10)
        scale = view.scale

        canvas.rect(
            view.to_pixels(0.0, 0.0), view.to_pixels(self.arena_size, self.arena_size), (245, 245, 240)
        )
        corners = [
            (0.0, 0.0),
            (self.arena_size, 0.0),
            (self.arena_size, self.arena_size),
            (0.0, self.arena_size),
        ]
        canvas.polyline([view.to_pixels(*c) for c in [*corners, corners[0]]], (40, 40, 40), width=4)

        canvas.circle(view.to_pixels(*self.goal), self.goal_radius * scale, (170, 230, 170))
        canvas.circle(
            view.to_pixels(*self.goal), self.goal_radius * scale, (30, 140, 30), fill=False, width=2
        )
        for ox, oy, radius in self.obstacles:
            canvas.circle(view.to_pixels(ox, oy), radius * scale, (120, 120, 130))

        x, y, heading = self.robot_pose
        for angle, distance in zip(heading + self.ray_angles, self.ranges, strict=True):
            end = (x + distance * math.cos(angle), y + distance * math.sin(angle))
            color = (230, 60, 60) if distance < self.sensor_range else (240, 170, 170)
            canvas.line(view.to_pixels(x, y), view.to_pixels(*end), color, width=1)
            if distance < self.sensor_range:
                canvas.circle(view.to_pixels(*end), 3, (200, 30, 30))

        canvas.circle(view.to_pixels(x, y), self.robot_radius * scale, (40, 90, 200))
        # The heading tick reaches past the body so it stays visible at the robot's true size.
        tip = (
            x + 1.8 * self.robot_radius * math.cos(heading),
            y + 1.8 * self.robot_radius * math.sin(heading),
        )
        canvas.line(view.to_pixels(x, y), view.to_pixels(*tip), (10, 20, 70), width=3)
        return canvas.image()


def goal_seeking_action(observation: np.ndarray) -> np.ndarray:
    """A scripted controller for :class:`RobotNavEnv`: turn towards the goal, dodge what is close.

    It steers proportionally to the heading error, turns away from a close side sector and,
    when the front sector is close, slows down and turns towards the freer side. It uses the
    normalised observation only, so it works for any arena size and sensor range.

    :param observation: one observation of :class:`RobotNavEnv`, shape ``(5,)``.
    :return: a float32 action of shape ``(2,)`` in ``[-1, 1]``.
    """
    left, front, right, _goal_distance, heading_error = np.asarray(observation, dtype=np.float64)
    front_caution, side_caution = 0.4, 0.25

    # Head for the goal, but not into a side that is already close.
    blocked_side = right if heading_error < 0 else left
    turn = 2.0 * heading_error * min(1.0, blocked_side / side_caution)
    # Repulsion from each side grows as that side's range falls below its caution distance.
    turn += 1.5 * (max(0.0, side_caution - right) - max(0.0, side_caution - left)) / side_caution
    if front < front_caution:
        away = 1.0 if left >= right else -1.0
        turn += away * 2.0 * (front_caution - front) / front_caution

    speed = np.clip((front - 0.1) / (front_caution - 0.1), 0.0, 1.0) * max(math.cos(heading_error), 0.2)
    return np.array([2.0 * speed - 1.0, np.clip(turn, -1.0, 1.0)], dtype=np.float32)


def _wrap_angle(angle: float) -> float:
    """``angle`` wrapped into ``[-pi, pi]``."""
    return float(math.atan2(math.sin(angle), math.cos(angle)))


def _as_array(value, shape: tuple[int, ...], name: str) -> np.ndarray:
    array = np.asarray(value, dtype=np.float64)
    try:
        return array.reshape(shape)
    except ValueError:
        raise ValueError(f"reset option {name!r} must have shape {shape}, got shape {array.shape}.") from None
