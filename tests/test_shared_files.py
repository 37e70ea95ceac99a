"""Issue 20: configs that would run code, planted temporaries, saves during learn, and the other
ways to lose a model or run code (each test reproduces one case of the issue)."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

rl_zoo3 = pytest.importorskip("rl_zoo3")


# -- 1. zoo hyperparameter files are data ---------------------------------------------------------
def _zoo_train(tmp_path: Path, config: Path | str, *extra: str) -> None:
    from sb3_hfql import zoo

    zoo.main(
        ["--env", "MountainCar-v0", "-n", "100", "-f", str(tmp_path / "logs"), "--eval-freq", "-1"]
        + ["--verbose", "0", "--conf-file", str(config), *extra]
    )


def _config(tmp_path: Path, body: str) -> Path:
    path = tmp_path / "mine.yml"
    path.write_text("MountainCar-v0:\n  n_timesteps: 100\n  policy: FuzzyPolicy\n  grid: 4\n" + body)
    return path


CODE_ENTRIES = {
    "callback": "  callback:\n    - subprocess.Popen:\n        args: [touch, {marker}]\n",
    "env_wrapper": "  env_wrapper: [{{subprocess.Popen: {{args: [touch, {marker}]}}}}]\n",
    "vec_env_wrapper": "  vec_env_wrapper: subprocess.Popen\n",
    "policy_kwargs": "  policy_kwargs: \"__import__('os').system('touch {marker}')\"\n",
    "normalize": "  normalize: \"__import__('os').system('touch {marker}') or dict()\"\n",
    "monitor_kwargs": "  monitor_kwargs: \"__import__('os').system('touch {marker}') or dict()\"\n",
    "replay_buffer_class": "  replay_buffer_class: \"__import__('os').system('touch {marker}')\"\n",
    "policy": "  policy: os.system\n",
}


@pytest.mark.parametrize("key", sorted(CODE_ENTRIES))
def test_zoo_config_that_would_run_code_is_refused(tmp_path, monkeypatch, key):
    from sb3_hfql.zoo import UntrustedConfigError

    monkeypatch.chdir(tmp_path)
    marker = tmp_path / "ran"
    body = CODE_ENTRIES[key].format(marker=marker)
    if key == "policy":
        text = f"MountainCar-v0:\n  n_timesteps: 100\n  grid: 4\n{body}"
        config = tmp_path / "mine.yml"
        config.write_text(text)
    else:
        config = _config(tmp_path, body)
    with pytest.raises(UntrustedConfigError, match=rf"{key}=.*--trust-config"):
        _zoo_train(tmp_path, config)
    assert not marker.exists()


@pytest.mark.parametrize("suffix", [".py", ""])
def test_zoo_python_config_is_refused(tmp_path, monkeypatch, suffix):
    from sb3_hfql.zoo import UntrustedConfigError

    monkeypatch.chdir(tmp_path)
    marker = tmp_path / "ran"
    config = tmp_path / f"evil{suffix}"
    config.write_text(f"import pathlib; pathlib.Path({str(marker)!r}).touch()\nhyperparams = {{}}\n")
    name = str(config) if suffix else "evil"
    with pytest.raises(UntrustedConfigError, match="--conf-file .*(exec|import).*--trust-config"):
        _zoo_train(tmp_path, name)
    assert not marker.exists()


def test_zoo_config_fifo_is_refused(tmp_path, monkeypatch):
    from sb3_hfql.zoo import UntrustedConfigError

    if not hasattr(os, "mkfifo"):
        pytest.skip("no FIFOs on this OS")
    monkeypatch.chdir(tmp_path)
    fifo = tmp_path / "fifo.yml"
    os.mkfifo(fifo)
    with pytest.raises(UntrustedConfigError, match="not a regular file"):
        _zoo_train(tmp_path, fifo)


def test_zoo_literal_strings_are_read_as_data(tmp_path, monkeypatch):
    from sb3_hfql.zoo import data_only_hyperparameters

    checked = data_only_hyperparameters(
        {"normalize": "{'norm_obs': True, 'norm_reward': False}", "policy_kwargs": "dict()", "grid": 4},
        "test",
        trusted={"policy_kwargs"},
    )
    assert checked == {
        "normalize": {"norm_obs": True, "norm_reward": False},
        "policy_kwargs": "dict()",
        "grid": 4,
    }
    assert data_only_hyperparameters({"env_wrapper": "sb3_hfql.wrappers.AngleObservation"}, "t")


def test_zoo_trust_config_lets_rl_zoo3_run_it(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    marker = tmp_path / "ran"
    config = _config(tmp_path, CODE_ENTRIES["monitor_kwargs"].format(marker=marker))
    _zoo_train(tmp_path, config, "--trust-config")
    assert marker.exists()


def test_zoo_packaged_config_and_its_wrappers_still_train(tmp_path, monkeypatch):
    from sb3_hfql import zoo

    monkeypatch.chdir(tmp_path)
    zoo.main(["--env", "Pendulum-v1", "-n", "50", "-f", str(tmp_path / "logs"), "--eval-freq", "-1"])
    run = tmp_path / "logs" / "hfql" / "Pendulum-v1_1"
    assert (run / "Pendulum-v1.zip").is_file()
    zoo.enjoy_main(["--env", "Pendulum-v1", "-f", str(tmp_path / "logs"), "--no-render", "-n", "5"])


def test_zoo_enjoy_refuses_python_objects_in_the_run_folder(tmp_path, monkeypatch):
    from sb3_hfql import zoo

    monkeypatch.chdir(tmp_path)
    logs = tmp_path / "logs"
    zoo.main(["--env", "MountainCar-v0", "-n", "50", "-f", str(logs), "--eval-freq", "-1", "--verbose", "0"])
    marker = tmp_path / "ran"
    config = logs / "hfql" / "MountainCar-v0_1" / "MountainCar-v0" / "config.yml"
    config.write_text(f"!!python/object/apply:os.system ['touch {marker}']\n")
    with pytest.raises(zoo.UntrustedConfigError, match="Python object"):
        zoo.enjoy_main(["--env", "MountainCar-v0", "-f", str(logs), "--no-render", "-n", "5"])
    config.write_text("normalize: true\npolicy: FuzzyPolicy\n")
    (config.parent / "vecnormalize.pkl").write_bytes(b"not read")
    with pytest.raises(zoo.UntrustedConfigError, match="vecnormalize.pkl"):
        zoo.enjoy_main(["--env", "MountainCar-v0", "-f", str(logs), "--no-render", "-n", "5"])
    assert not marker.exists()
