"""Plots of a rule base and of training: partition, value surface, greedy actions, learning curves.

matplotlib is needed only here and imported when a function runs (``pip install matplotlib``).
The figures are built with matplotlib's object-oriented API on the Agg canvas, so nothing
touches pyplot's global state or the user's backend. Every function returns the Figure and,
given ``path``, also writes it as a PNG.

Observations with more than two inputs are shown as 2-D slices: ``dims`` picks the two
inputs on the axes, ``fixed`` the values of the others (by index or input name; the middle
of their bounds by default).

The partition plot draws, for every rule whose support meets the slice, its *core*: the
crisp cell itself, or for a triangular set centre ± half its half-width, where it is the
strongest set of its level; on a uniform grid the cores tile the space. The colour is the
rule's greedy action and a dot marks its centre.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from sb3_hfql.learning.kernels import find_match_set, make_workspace, state_value
from sb3_hfql.rulebase.geometry import CRISP, N_NODES
from sb3_hfql.rules.extract import candidate_labels, policy_of, resolve_input_names


def _figure(width: float = 6.4, height: float = 4.8):
    try:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
    except ImportError as error:  # pragma: no cover - depends on the install
        raise ImportError("sb3_hfql.plotting needs matplotlib: pip install matplotlib") from error
    fig = Figure(figsize=(width, height), dpi=100, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _finish(fig, path: str | os.PathLike | None):
    if path is not None:
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(path, dpi=110)
    return fig


def _fmt(value: float) -> str:
    text = f"{value:.3g}"
    return "0" if text in ("-0", "-0.0") else text


# -- evaluating the rule base on points ---------------------------------------------------------
def state_values(model: Any, observations: np.ndarray) -> np.ndarray:
    """V(x) of eq. 5 (Discrete: max_j of the blended Q(x, j)) at each row of ``observations``."""
    policy = policy_of(model)
    obs = np.ascontiguousarray(observations, dtype=np.float64).reshape(-1, policy.layout.n_dims)
    policy.check_observations(obs)
    layout = policy.layout
    ws = make_workspace(
        1, layout.n_dims, layout.node_capacity, layout.child_capacity, policy.n_actions, False
    )
    rules, mu = ws.m1_rules[0], ws.m1_mu[0]
    q = policy.acting_learner().q
    out = np.empty(obs.shape[0])
    for n in range(obs.shape[0]):
        count = find_match_set(obs[n], policy.rulebase, ws, rules, mu)
        out[n] = state_value(q, rules, mu, count, bool(policy.discrete))
    return out


def greedy_actions(model: Any, observations: np.ndarray) -> np.ndarray:
    """The deterministic action at each observation: (n,) for Discrete, (n, action_dim) for Box."""
    policy = policy_of(model)
    return policy.act(np.asarray(observations, dtype=np.float64), 0.0)


def _slice(policy, dims: Sequence[int | str], fixed: Mapping | None, names: tuple[str, ...], resolution: int):
    """Axis values and the (resolution**2, d) observations of a 2-D slice."""
    n_dims = policy.layout.n_dims
    if n_dims < 2:
        raise ValueError("these plots need at least two observation inputs")
    axes = [_dim_index(d, names) for d in dims]
    if len(axes) != 2 or axes[0] == axes[1]:
        raise ValueError(f"dims must name two different inputs, got {list(dims)}")
    low, high = np.asarray(policy.obs_low), np.asarray(policy.obs_high)
    point = (low + high) / 2.0
    for key, value in (fixed or {}).items():
        k = _dim_index(key, names)
        if k in axes:
            raise ValueError(f"input {names[k]!r} is on an axis of the plot and cannot also be fixed")
        point[k] = float(value)
    if getattr(policy, "tabular", False):  # a table: every value once (bounds are value -/+ 0.5)
        point = np.floor(point)
        xs = np.arange(low[axes[0]] + 0.5, high[axes[0]])
        ys = np.arange(low[axes[1]] + 0.5, high[axes[1]])
    else:
        xs = np.linspace(low[axes[0]], high[axes[0]], resolution)
        ys = np.linspace(low[axes[1]], high[axes[1]], resolution)
    gx, gy = np.meshgrid(xs, ys)
    obs = np.repeat(point[None, :], gx.size, axis=0)
    obs[:, axes[0]] = gx.ravel()
    obs[:, axes[1]] = gy.ravel()
    return axes, point, xs, ys, obs


def _dim_index(key: int | str, names: tuple[str, ...]) -> int:
    if isinstance(key, (int, np.integer)) and 0 <= int(key) < len(names):
        return int(key)
    if isinstance(key, str) and key in names:
        return names.index(key)
    raise ValueError(f"{key!r} is not an input; inputs are {list(names)} (or their indices)")


def _slice_note(axes: list[int], point: np.ndarray, names: tuple[str, ...]) -> str:
    others = [f"{names[k]} = {_fmt(point[k])}" for k in range(len(names)) if k not in axes]
    return f"slice at {', '.join(others)}" if others else ""


def _title(target, main: str, note: str, custom: str | None) -> None:
    """A title with the slice note on a second line (``target``: an Axes or a Figure)."""
    text = custom if custom is not None else main + (f"\n{note}" if note else "")
    if hasattr(target, "set_title"):
        target.set_title(text, fontsize=10)
    else:
        target.suptitle(text, fontsize=10)


def _label_axes(ax, axes: list[int], names: tuple[str, ...], low: np.ndarray, high: np.ndarray) -> None:
    ax.set_xlabel(names[axes[0]])
    ax.set_ylabel(names[axes[1]])
    ax.set_xlim(low[axes[0]], high[axes[0]])
    ax.set_ylim(low[axes[1]], high[axes[1]])


def _action_colours(policy, action_names: Sequence[str] | None):
    """(per-candidate scalar for colouring, colormap, norm, tick labels or None)."""
    from matplotlib import colormaps
    from matplotlib.colors import BoundaryNorm, ListedColormap, Normalize

    centres = np.asarray(policy.centres_np)
    if policy.discrete:
        labels = candidate_labels(policy, action_names)
    else:
        labels = ["(" + ", ".join(_fmt(v) for v in row) + ")" for row in centres]
    n = centres.shape[0]
    if not policy.discrete and centres.shape[1] == 1:
        low, high = float(policy.action_space.low[0]), float(policy.action_space.high[0])
        return centres[:, 0], colormaps["coolwarm"], Normalize(low, high), None
    base = colormaps["tab10" if n <= 10 else "tab20"]
    cmap = ListedColormap([base(i % base.N) for i in range(n)])
    return np.arange(n, dtype=float), cmap, BoundaryNorm(np.arange(n + 1) - 0.5, n), labels


# -- the plots ------------------------------------------------------------------------------------
def plot_partition(
    model: Any,
    dims: Sequence[int | str] = (0, 1),
    fixed: Mapping | None = None,
    input_names: Sequence[str] | None = None,
    action_names: Sequence[str] | None = None,
    path: str | os.PathLike | None = None,
    title: str | None = None,
):
    """The rules over a 2-D slice of the state space, coloured by greedy action (see module doc)."""
    from matplotlib.collections import PatchCollection
    from matplotlib.patches import Rectangle

    policy = policy_of(model)
    rb = policy.rulebase
    names = resolve_input_names(policy.layout.n_dims, input_names, pairs=getattr(policy, "angle_pairs", ()))
    axes, point, _, _, _ = _slice(policy, dims, fixed, names, 2)
    low, high = np.asarray(rb.obs_low), np.asarray(rb.obs_high)
    scale = (high - low) / np.asarray(rb.lattice_high)
    t_point = (point - low) / scale
    crisp = int(rb.kind) == CRISP
    values, cmap, norm, ticks = _action_colours(policy, action_names)

    patches, colours, centres = [], [], []
    q = policy.acting_learner().q
    for i in range(int(rb.counts[N_NODES])):
        if rb.alive[i] != 1:
            continue
        c, w = np.asarray(rb.centre[i]), np.asarray(rb.width[i])
        meets = True
        for k in range(len(names)):
            if k in axes:
                continue
            inside = (c[k] - w[k] <= t_point[k] < c[k] + w[k]) if crisp else abs(t_point[k] - c[k]) < w[k]
            meets = meets and bool(inside)
        if not meets:
            continue
        half = w if crisp else w / 2.0
        lo = np.maximum(low + (c - half) * scale, low)
        hi = np.minimum(low + (c + half) * scale, high)
        a, b = axes
        patches.append(Rectangle((lo[a], lo[b]), hi[a] - lo[a], hi[b] - lo[b]))
        colours.append(values[int(np.argmax(q[i]))])
        centres.append((low[a] + c[a] * scale[a], low[b] + c[b] * scale[b]))

    fig = _figure()
    ax = fig.add_subplot()
    collection = PatchCollection(patches, cmap=cmap, norm=norm, alpha=0.75, edgecolor="black", linewidth=0.6)
    collection.set_array(np.asarray(colours, dtype=float))
    ax.add_collection(collection)
    if centres:
        cx, cy = np.asarray(centres).T
        ax.scatter(cx, cy, s=6, c="black", zorder=3, label="rule centre")
    _label_axes(ax, axes, names, low, high)
    kind = "crisp cells" if crisp else "triangular sets, cores shown"
    main = f"Rule partition: {len(patches)} of {policy.n_rules} rules ({kind})"
    _title(ax, main, _slice_note(axes, point, names), title)
    bar = fig.colorbar(collection, ax=ax)
    _colorbar_actions(bar, ticks, policy, action_names)
    return _finish(fig, path)


def _colorbar_actions(bar, ticks, policy, action_names) -> None:
    if ticks is None:
        name = (action_names or ["action"])[0] if not policy.discrete else "action"
        bar.set_label(f"greedy {name}")
        return
    bar.set_ticks(np.arange(len(ticks)))
    bar.set_ticklabels(ticks)
    if policy.discrete:
        bar.set_label("greedy action")
    else:
        dim = policy.centres_np.shape[1]
        names = list(action_names) if action_names is not None else [f"action[{k}]" for k in range(dim)]
        bar.set_label(f"greedy ({', '.join(names)})")


def plot_value(
    model: Any,
    dims: Sequence[int | str] = (0, 1),
    fixed: Mapping | None = None,
    input_names: Sequence[str] | None = None,
    resolution: int = 121,
    show_rules: bool = True,
    path: str | os.PathLike | None = None,
    title: str | None = None,
):
    """The value surface V(x) over a 2-D slice, with the rule centres as dots."""
    policy = policy_of(model)
    names = resolve_input_names(policy.layout.n_dims, input_names, pairs=getattr(policy, "angle_pairs", ()))
    axes, point, xs, ys, obs = _slice(policy, dims, fixed, names, resolution)
    values = state_values(policy, obs).reshape(len(ys), len(xs))
    fig = _figure()
    ax = fig.add_subplot()
    mesh = ax.pcolormesh(xs, ys, values, shading="auto", cmap="viridis")
    if show_rules:
        _scatter_centres(ax, policy, axes, point)
    _label_axes(ax, axes, names, np.asarray(policy.obs_low), np.asarray(policy.obs_high))
    main = "Value V(x) = Σ μᵢ maxⱼ q[i, j] / Σ μᵢ" if not policy.discrete else "Value V(x) = maxⱼ Q(x, j)"
    _title(ax, main, _slice_note(axes, point, names), title)
    fig.colorbar(mesh, ax=ax).set_label("V(x)")
    return _finish(fig, path)


def _scatter_centres(ax, policy, axes: list[int], point: np.ndarray) -> None:
    rb = policy.rulebase
    low, high = np.asarray(rb.obs_low), np.asarray(rb.obs_high)
    scale = (high - low) / np.asarray(rb.lattice_high)
    t_point = (point - low) / scale
    n = int(rb.counts[N_NODES])
    alive = np.asarray(rb.alive[:n]) == 1
    c, w = np.asarray(rb.centre[:n]), np.asarray(rb.width[:n])
    others = [k for k in range(c.shape[1]) if k not in axes]
    if others:
        alive &= (np.abs(t_point[others] - c[:, others]) < w[:, others]).all(axis=1)
    a, b = axes
    ax.scatter(
        low[a] + c[alive, a] * scale[a],
        low[b] + c[alive, b] * scale[b],
        s=5,
        c="white",
        edgecolors="black",
        linewidths=0.3,
        zorder=3,
    )


def plot_policy(
    model: Any,
    dims: Sequence[int | str] = (0, 1),
    fixed: Mapping | None = None,
    input_names: Sequence[str] | None = None,
    action_names: Sequence[str] | None = None,
    resolution: int = 121,
    path: str | os.PathLike | None = None,
    title: str | None = None,
):
    """The greedy (deterministic) action over a 2-D slice: one panel per Box action dimension."""
    policy = policy_of(model)
    names = resolve_input_names(policy.layout.n_dims, input_names, pairs=getattr(policy, "angle_pairs", ()))
    axes, point, xs, ys, obs = _slice(policy, dims, fixed, names, resolution)
    actions = greedy_actions(policy, obs)
    low, high = np.asarray(policy.obs_low), np.asarray(policy.obs_high)
    note = _slice_note(axes, point, names)
    if policy.discrete:
        from matplotlib import colormaps
        from matplotlib.colors import BoundaryNorm, ListedColormap

        n = policy.n_actions
        labels = candidate_labels(policy, action_names)
        base = colormaps["tab10" if n <= 10 else "tab20"]
        cmap = ListedColormap([base(i % base.N) for i in range(n)])
        index = (actions - int(policy.action_space.start)).reshape(len(ys), len(xs))
        fig = _figure()
        ax = fig.add_subplot()
        mesh = ax.pcolormesh(
            xs, ys, index, shading="auto", cmap=cmap, norm=BoundaryNorm(np.arange(n + 1) - 0.5, n)
        )
        _label_axes(ax, axes, names, low, high)
        _title(ax, "Greedy action", note, title)
        bar = fig.colorbar(mesh, ax=ax, ticks=np.arange(n))
        bar.set_ticklabels(labels)
        bar.set_label("action")
        return _finish(fig, path)
    dim = actions.shape[1]
    if action_names is None:
        action_labels = ["action"] if dim == 1 else [f"action[{k}]" for k in range(dim)]
    else:
        action_labels = [str(a) for a in action_names]
        if len(action_labels) != dim:
            raise ValueError(f"action_names must name each of the {dim} action dimensions")
    fig = _figure(6.4 if dim == 1 else 5.2 * dim, 4.8)
    for k in range(dim):
        ax = fig.add_subplot(1, dim, k + 1)
        a_low, a_high = float(policy.action_space.low[k]), float(policy.action_space.high[k])
        mesh = ax.pcolormesh(
            xs,
            ys,
            actions[:, k].reshape(len(ys), len(xs)),
            shading="auto",
            cmap="coolwarm",
            vmin=a_low,
            vmax=a_high,
        )
        _label_axes(ax, axes, names, low, high)
        if dim == 1:
            _title(ax, f"Greedy {action_labels[k]} (centre of sums)", note, title)
        else:
            ax.set_title(action_labels[k], fontsize=10)
        fig.colorbar(mesh, ax=ax).set_label(action_labels[k])
    if dim > 1:
        _title(fig, "Greedy action (centre of sums)", note, title)
    return _finish(fig, path)


def plot_learning_curve(
    log_dirs: str | os.PathLike | Sequence[str | os.PathLike],
    labels: Sequence[str] | None = None,
    window: int = 20,
    x_axis: str = "timesteps",
    path: str | os.PathLike | None = None,
    title: str | None = None,
):
    """Episode rewards from SB3 Monitor logs (``*.monitor.csv`` in each directory).

    :param log_dirs: one directory or several (one line each)
    :param window: episodes in the moving average drawn over the raw rewards
    :param x_axis: ``"timesteps"``, ``"episodes"`` or ``"walltime"`` (hours)
    """
    from stable_baselines3.common.monitor import load_results

    if x_axis not in ("timesteps", "episodes", "walltime"):
        raise ValueError(f"x_axis must be 'timesteps', 'episodes' or 'walltime', got {x_axis!r}")
    dirs = [log_dirs] if isinstance(log_dirs, (str, os.PathLike)) else list(log_dirs)
    if labels is not None and len(labels) != len(dirs):
        raise ValueError("labels must give one name per log directory")
    fig = _figure()
    ax = fig.add_subplot()
    from matplotlib import colormaps

    palette = colormaps["tab10"]
    for n, directory in enumerate(dirs):
        if not Path(directory).is_dir():
            raise FileNotFoundError(f"no Monitor log directory {directory}")
        try:
            frame = load_results(str(directory))
        except Exception as error:  # load_results raises LoadMonitorResultsError
            raise ValueError(f"no Monitor logs (*.monitor.csv) in {directory}: {error}") from None
        rewards = frame["r"].to_numpy(dtype=float)
        if x_axis == "timesteps":
            x = np.cumsum(frame["l"].to_numpy())
        elif x_axis == "episodes":
            x = np.arange(1, len(rewards) + 1)
        else:
            x = frame["t"].to_numpy(dtype=float) / 3600.0
        colour = palette(n % 10)
        name = labels[n] if labels is not None else Path(directory).name or str(directory)
        ax.plot(x, rewards, color=colour, alpha=0.25, linewidth=0.8)
        if len(rewards) >= 1:
            w = max(1, min(window, len(rewards)))
            smooth = np.convolve(rewards, np.ones(w) / w, mode="valid")
            ax.plot(x[w - 1 :], smooth, color=colour, linewidth=2, label=f"{name} ({w}-episode mean)")
    ax.set_xlabel({"timesteps": "timesteps", "episodes": "episodes", "walltime": "wall time (hours)"}[x_axis])
    ax.set_ylabel("episode reward")
    ax.set_title(title or "Learning curve (light: each episode)", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="best")
    return _finish(fig, path)


def plot_all(
    model: Any,
    output_dir: str | os.PathLike,
    monitor_dir: str | os.PathLike | None = None,
    dims: Sequence[int | str] = (0, 1),
    fixed: Mapping | None = None,
    input_names: Sequence[str] | None = None,
    action_names: Sequence[str] | None = None,
) -> dict[str, Path]:
    """Write partition.png, value.png, policy.png (and learning_curve.png) into ``output_dir``."""
    out = Path(output_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = {
        "partition": out / "partition.png",
        "value": out / "value.png",
        "policy": out / "policy.png",
    }
    plot_partition(model, dims, fixed, input_names, action_names, path=paths["partition"])
    plot_value(model, dims, fixed, input_names, path=paths["value"])
    plot_policy(model, dims, fixed, input_names, action_names, path=paths["policy"])
    if monitor_dir is not None:
        paths["learning_curve"] = out / "learning_curve.png"
        plot_learning_curve(monitor_dir, path=paths["learning_curve"])
    return paths


__all__ = [
    "greedy_actions",
    "plot_all",
    "plot_learning_curve",
    "plot_partition",
    "plot_policy",
    "plot_value",
    "state_values",
]
