"""Plots of the rule base and learning curves (sb3_hfql.plotting)."""

from __future__ import annotations

import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3.common.monitor import Monitor

import sb3_hfql  # noqa: F401
from sb3_hfql import HFQL, plotting

pytest.importorskip("matplotlib")

PNG = b"\x89PNG\r\n\x1a\n"
NAMES = ["position", "velocity"]


@pytest.fixture(scope="module")
def grown(tmp_path_factory):
    log_dir = tmp_path_factory.mktemp("monitor")
    env = Monitor(gym.make("sb3_hfql/PaperMountainCar-v0", max_episode_steps=200), str(log_dir / "0"))
    model = HFQL(env, grid=3, max_rules=25, expansion_policy="td_error", min_samples=5, seed=0).learn(3000)
    return model, log_dir


def _is_png(path) -> bool:
    return path.is_file() and path.read_bytes()[:8] == PNG


def test_core_import_does_not_need_matplotlib():
    code = "import sys, sb3_hfql, sb3_hfql.plotting, sb3_hfql.rules; print('matplotlib' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_partition_value_policy_box(grown, tmp_path):
    model, _ = grown
    fig = plotting.plot_partition(model, input_names=NAMES, action_names=["push"], path=tmp_path / "p.png")
    ax = fig.axes[0]
    assert ax.get_xlabel() == "position" and ax.get_ylabel() == "velocity"
    assert f"of {model.n_rules} rules" in ax.get_title()
    assert len(fig.axes) == 2 and fig.axes[1].get_ylabel() == "greedy push"  # the colorbar
    assert _is_png(tmp_path / "p.png")

    fig = plotting.plot_value(model, input_names=NAMES, resolution=21, path=tmp_path / "v.png")
    assert fig.axes[0].get_title().startswith("Value V(x)") and fig.axes[1].get_ylabel() == "V(x)"
    assert _is_png(tmp_path / "v.png")

    fig = plotting.plot_policy(
        model, input_names=NAMES, action_names=["push"], resolution=21, path=tmp_path / "a.png"
    )
    assert "Greedy push" in fig.axes[0].get_title() and fig.axes[1].get_ylabel() == "push"
    assert _is_png(tmp_path / "a.png")


def test_state_values_match_rule_values(grown):
    model, _ = grown
    rules = model.rules()
    low, high = model.policy.obs_low.numpy(), model.policy.obs_high.numpy()
    values = plotting.state_values(model, np.array([low, high]))
    assert np.isfinite(values).all()
    assert (
        min(r.value for r in rules) - 1e-9 <= values.min()
        and values.max() <= max(r.value for r in rules) + 1e-9
    )
    actions = plotting.greedy_actions(model, np.array([low, high]))
    assert actions.shape == (2, 1)


def test_discrete_and_slices(tmp_path):
    discrete = HFQL("MountainCar-v0", membership="crisp", grid=4, q_init=0.0, seed=0).learn(500)
    fig = plotting.plot_policy(discrete, action_names=["left", "none", "right"], resolution=15)
    labels = [t.get_text() for t in fig.axes[1].get_yticklabels()]
    assert labels == ["left", "none", "right"]
    plotting.plot_partition(discrete, action_names=["left", "none", "right"], path=tmp_path / "d.png")
    assert _is_png(tmp_path / "d.png")

    robot = HFQL("sb3_hfql/RobotNav-v0", grid=2, seed=0)
    fig = plotting.plot_policy(robot, dims=(0, 4), fixed={1: 0.2}, resolution=11)
    assert "slice at x1 = 0.2, x2 = 0.5, x3 = 0.5" in fig.texts[0].get_text()  # the suptitle
    assert len(fig.axes) == 4  # two action dimensions, each with a colorbar
    fig = plotting.plot_value(
        robot, dims=("a", "e"), fixed={"b": 0.9}, input_names=list("abcde"), resolution=11
    )
    assert "b = 0.9" in fig.axes[0].get_title()
    with pytest.raises(ValueError, match="two different inputs"):
        plotting.plot_value(robot, dims=(0, 0))
    with pytest.raises(ValueError, match="not an input"):
        plotting.plot_value(robot, dims=(0, 9))
    with pytest.raises(ValueError, match="cannot also be fixed"):
        plotting.plot_value(robot, fixed={0: 0.3})


def test_learning_curve_and_plot_all(grown, tmp_path):
    model, log_dir = grown
    fig = plotting.plot_learning_curve(log_dir, window=3, path=tmp_path / "c.png")
    ax = fig.axes[0]
    assert ax.get_xlabel() == "timesteps" and ax.get_ylabel() == "episode reward"
    assert len(ax.lines) == 2 and _is_png(tmp_path / "c.png")
    fig = plotting.plot_learning_curve([log_dir, log_dir], labels=["a", "b"], x_axis="episodes")
    assert len(fig.axes[0].lines) == 4
    with pytest.raises(FileNotFoundError):
        plotting.plot_learning_curve(tmp_path / "missing")
    with pytest.raises(ValueError, match="Monitor"):
        plotting.plot_learning_curve(tmp_path)
    paths = plotting.plot_all(model, tmp_path / "all", monitor_dir=log_dir, input_names=NAMES)
    assert sorted(paths) == ["learning_curve", "partition", "policy", "value"]
    assert all(_is_png(p) for p in paths.values())
