"""Issue 20: configs that would run code, planted temporaries, saves during learn, and the other
ways to lose a model or run code (each test reproduces one case of the issue)."""

from __future__ import annotations

import importlib.util
import os
from pathlib import Path

import pytest

from sb3_hfql import HFQL

needs_zoo = pytest.mark.skipif(importlib.util.find_spec("rl_zoo3") is None, reason="needs rl_zoo3")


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


@needs_zoo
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


@needs_zoo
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


@needs_zoo
def test_zoo_config_fifo_is_refused(tmp_path, monkeypatch):
    from sb3_hfql.zoo import UntrustedConfigError

    if not hasattr(os, "mkfifo"):
        pytest.skip("no FIFOs on this OS")
    monkeypatch.chdir(tmp_path)
    fifo = tmp_path / "fifo.yml"
    os.mkfifo(fifo)
    with pytest.raises(UntrustedConfigError, match="not a regular file"):
        _zoo_train(tmp_path, fifo)


@needs_zoo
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


@needs_zoo
def test_zoo_trust_config_lets_rl_zoo3_run_it(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    marker = tmp_path / "ran"
    config = _config(tmp_path, CODE_ENTRIES["monitor_kwargs"].format(marker=marker))
    _zoo_train(tmp_path, config, "--trust-config")
    assert marker.exists()


@needs_zoo
def test_zoo_packaged_config_and_its_wrappers_still_train(tmp_path, monkeypatch):
    from sb3_hfql import zoo

    monkeypatch.chdir(tmp_path)
    zoo.main(["--env", "Pendulum-v1", "-n", "50", "-f", str(tmp_path / "logs"), "--eval-freq", "-1"])
    run = tmp_path / "logs" / "hfql" / "Pendulum-v1_1"
    assert (run / "Pendulum-v1.zip").is_file()
    zoo.enjoy_main(["--env", "Pendulum-v1", "-f", str(tmp_path / "logs"), "--no-render", "-n", "5"])


@needs_zoo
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


# -- 2. temporaries in shared folders ------------------------------------------------------------
NOBODY = 65534


@pytest.fixture(scope="module")
def pair():
    return (
        HFQL("MountainCarContinuous-v0", grid=5, q_init=1.0, seed=0),
        HFQL("MountainCarContinuous-v0", grid=5, q_init=2.0, seed=0),
    )


def _q(model) -> float:
    return float(model.policy.q.numpy().flat[0])


def _sticky_folder(tmp_path: Path) -> Path:
    folder = tmp_path / "shared"
    folder.mkdir()
    folder.chmod(0o1777)
    return folder


def _plant(folder: Path, source: Path, victim: Path, uid: int | None) -> Path:
    """A JSON temporary beside ``victim`` with its export id (as another user can write it)."""
    planted = folder / f".{victim.name}.999999.0123456789abcdef.tmp"
    planted.write_bytes(source.read_bytes())
    if uid is not None:
        try:
            os.chown(planted, uid, uid)
        except (PermissionError, AttributeError):
            pytest.skip("cannot create a file of another user here (needs root)")
    return planted


def _export_with_id_of(pair, folder: Path) -> tuple[Path, Path]:
    """victim.json (pair[0]) and an attacker's JSON with the victim's export id and pair[1]'s q."""
    import json

    from sb3_hfql.files.export import _canonical

    pair[0].export(folder / "victim")
    pair[1].export(folder / "attacker")
    victim_doc = json.loads((folder / "victim.json").read_text())
    document = json.loads((folder / "attacker.json").read_text())
    document["export_id"] = victim_doc["export_id"]
    document.pop("checksum")
    import hashlib

    document["checksum"] = hashlib.sha256(_canonical(document)).hexdigest()
    crafted = folder / "crafted.json"
    crafted.write_text(json.dumps(document))
    return folder / "victim.json", crafted


@pytest.mark.parametrize("sticky", [True, False])
def test_planted_temporary_of_another_user_never_replaces_an_export(pair, tmp_path, sticky):
    folder = _sticky_folder(tmp_path) if sticky else tmp_path
    victim, crafted = _export_with_id_of(pair, folder)
    before = victim.read_bytes()
    planted = _plant(folder, crafted, victim, NOBODY)
    pair[0].export(folder / "unrelated")  # the owner's next export cleans up the folder
    pair[0].save(folder / "unrelated.zip")
    assert victim.read_bytes() == before
    assert planted.exists()  # another user's file is not ours to remove either
    assert _q(HFQL.from_export(folder / "victim")) == _q(pair[0])


def test_own_temporary_with_other_arrays_is_not_renamed_into_place(pair, tmp_path):
    """Same owner, same export id, but the NPZ in place does not hold the manifest's arrays."""
    victim, crafted = _export_with_id_of(pair, tmp_path)
    before = victim.read_bytes()
    planted = _plant(tmp_path, crafted, victim, None)
    pair[0].save(tmp_path / "unrelated.zip")
    assert victim.read_bytes() == before
    assert not planted.exists()  # a dead writer's leftover of this user: removed


def test_nothing_is_renamed_into_place_in_a_sticky_shared_folder(pair, tmp_path):
    import json

    folder = _sticky_folder(tmp_path)
    pair[0].export(folder / "model")
    finished = folder / "finished.json"
    finished.write_bytes((folder / "model.json").read_bytes())
    pair[1].export(folder / "model")  # a newer export: its JSON is what a killed writer leaves
    newer = (folder / "model.json").read_bytes()
    (folder / "model.json").write_bytes(finished.read_bytes())  # the old JSON, the new NPZ
    planted = _plant(folder, folder / "finished.json", folder / "model.json", None)
    planted.write_bytes(newer)
    pair[0].save(folder / "other.zip")
    assert planted.exists()  # kept for readers, not renamed into place
    assert json.loads((folder / "model.json").read_text())["export_id"] != json.loads(newer)["export_id"]
    assert _q(HFQL.from_export(folder / "model")) == _q(pair[1])  # the reader finds it (same owner)


def test_folder_lock_wait_times_out_with_a_clear_error(pair, tmp_path, monkeypatch):
    import fcntl

    from sb3_hfql.files import atomic

    pair[0].export(tmp_path / "model")
    monkeypatch.setattr(atomic, "LOCK_TIMEOUT", 0.05)
    fd = os.open(tmp_path, os.O_RDONLY)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)  # as any user who can read the folder can
        with pytest.raises(TimeoutError, match=r"could not lock the folder .* within 0.05 s"):
            HFQL.from_export(tmp_path / "model")
        with pytest.raises(TimeoutError, match="another process holds its lock"):
            pair[1].export(tmp_path / "model")
    finally:
        os.close(fd)
    assert _q(HFQL.from_export(tmp_path / "model")) == _q(pair[0])


# -- 3. saves and exports from another thread while learn runs -----------------------------------
def test_saves_and_exports_during_learn_in_another_thread_are_whole(tmp_path, monkeypatch):
    """A save from another thread is a snapshot of one instant of learn (in the main thread): its
    first writes wait a moment for learn to change q, which it cannot while the save holds the
    lock, so the file holds the q of the moment the save began. Without the lock, the q the file
    holds is from later steps than its other parts (a torn snapshot)."""
    import threading

    import numpy as np
    import torch
    from stable_baselines3.common.callbacks import BaseCallback

    model = HFQL("MountainCarContinuous-v0", max_rules=400, seed=0)
    model.learn(200)  # compiled before the race starts
    real_save = torch.save
    began: dict[Path, np.ndarray] = {}

    class WaitingFile:
        """SB3's policy.pth stream; each of its first writes waits a moment for q to change."""

        def __init__(self, file, q):
            self.file, self.q, self.calls = file, q, 0

        def write(self, data):
            self.calls += 1
            pause = threading.Event()
            for _ in range(10 if self.calls <= 20 else 0):
                if not np.array_equal(model.policy.q.numpy(), self.q) or pause.wait(0.002):
                    break
            return self.file.write(data)

        def __getattr__(self, name):
            return getattr(self.file, name)

    def save_while_learning(obj, file, *args, **kwargs):
        q = model.policy.q.numpy().copy()
        began[current[0]] = q
        return real_save(obj, WaitingFile(file, q), *args, **kwargs)

    monkeypatch.setattr(torch, "save", save_while_learning)
    done = threading.Event()
    current: list[Path] = [tmp_path]
    written: list[tuple[str, Path]] = []
    errors: list[BaseException] = []

    def snapshot_until_done():
        try:
            for k in range(8):
                path = tmp_path / f"m{k}"
                if k % 2:
                    model.export(path)
                    written.append(("export", path))
                else:
                    current[0] = path.with_suffix(".zip")
                    model.save(current[0])
                    written.append(("save", current[0]))
        except BaseException as error:  # noqa: BLE001 - reported below
            errors.append(error)
        finally:
            done.set()

    class Until(BaseCallback):
        def _on_step(self) -> bool:
            return not done.is_set()

    thread = threading.Thread(target=snapshot_until_done)
    thread.start()
    try:
        model.learn(10**7, reset_num_timesteps=False, callback=Until())
    finally:
        done.set()
        thread.join()
    monkeypatch.undo()
    assert errors == []
    assert len(written) == 8
    for kind, path in written:
        loaded = HFQL.load(path) if kind == "save" else HFQL.from_export(path)  # validates the rule base
        action, _ = loaded.predict(np.zeros(2, dtype=np.float32), deterministic=True)
        assert np.isfinite(action).all()
        if kind == "save":
            assert np.array_equal(loaded.policy.q.numpy(), began[path]), f"{path.name} is torn"


# -- 4. every accepted file acts finitely -----------------------------------------------------------
class _SpacesEnv:
    """A one-step env with the given action space (and a 2-D unit-box observation)."""

    def __new__(cls, action_space):
        import gymnasium as gym
        import numpy as np

        class Env(gym.Env):
            observation_space = gym.spaces.Box(-1.0, 1.0, (2,), dtype=np.float32)

            def __init__(self):
                self.action_space = action_space

            def reset(self, *, seed=None, options=None):
                super().reset(seed=seed)
                return np.zeros(2, dtype=np.float32), {}

            def step(self, action):
                return np.zeros(2, dtype=np.float32), 0.0, True, False, {}

        return Env()


@pytest.mark.parametrize("bound", [1e308, 1e16])
def test_box_actions_of_insane_magnitude_are_refused_at_construction(bound):
    import gymnasium as gym
    import numpy as np

    env = _SpacesEnv(gym.spaces.Box(-bound, bound, (1,), dtype=np.float64))
    with pytest.raises(ValueError, match=r"exceed \+-1e\+15.*RescaleAction"):
        HFQL(env, grid=3)


def test_discrete_start_beyond_2_53_is_refused():
    import gymnasium as gym

    with pytest.raises(ValueError, match=r"beyond \+-2\*\*53.*Discrete\(3\)"):
        HFQL(_SpacesEnv(gym.spaces.Discrete(3, start=2**62)), grid=3)
    HFQL(_SpacesEnv(gym.spaces.Discrete(3, start=-(2**40))), grid=3)  # large but exact: fine


def test_denormal_observation_width_is_refused():
    with pytest.raises(ValueError, match=r"narrower than 1e-100.*rescale the input"):
        HFQL("MountainCarContinuous-v0", grid=3, observation_bounds=(0.0, 5e-324))


def test_subnormal_rule_weight_in_an_export_is_refused(tmp_path):
    from tests.crafting import export_arrays, resign

    model = HFQL("MountainCarContinuous-v0", grid=4, seed=0)
    json_path, npz_path = model.export(tmp_path / "m")
    arrays = export_arrays(npz_path)
    arrays["weight"][0] = 1e-310  # passed "positive, finite"; a Box predict then gave NaN
    resign(json_path, npz_path, arrays)
    with pytest.raises(ValueError, match="not subnormal"):
        HFQL.from_export(tmp_path / "m")


# -- 5. HFQL.load: non-regular files, total sizes, one unpickling ---------------------------------
def test_load_refuses_a_fifo_without_blocking(tmp_path):
    if not hasattr(os, "mkfifo"):
        pytest.skip("no FIFOs on this OS")
    fifo = tmp_path / "model.zip"
    os.mkfifo(fifo)
    with pytest.raises(ValueError, match="not a regular file"):
        HFQL.load(fifo)  # blocked for ever in open() before


def test_load_refuses_dev_zero():
    if not os.path.exists("/dev/zero"):
        pytest.skip("no /dev/zero on this OS")
    with pytest.raises(ValueError, match="not a regular file"):
        HFQL.load("/dev/zero")  # read until memory ran out before


def test_zip_members_are_capped_together(tmp_path, monkeypatch):
    """Members that inflate below the cap each but far above it together (16 x 2 GiB before)."""
    import zipfile

    model = HFQL("MountainCarContinuous-v0", grid=4, seed=0)
    model.save(tmp_path / "m.zip")
    bomb = tmp_path / "bomb.zip"
    with (
        zipfile.ZipFile(tmp_path / "m.zip") as source,
        zipfile.ZipFile(bomb, "w", zipfile.ZIP_DEFLATED) as out,
    ):
        for info in source.infolist():
            out.writestr(info.filename, source.read(info.filename))
        for k in range(8):
            out.writestr(f"junk{k}", bytes(900_000))
    assert bomb.stat().st_size < 100_000
    monkeypatch.setenv("SB3_HFQL_MEMORY_LIMIT", "1000000")
    with pytest.raises(ValueError, match=r"bomb\.zip.*members declare .* together, above the memory limit"):
        HFQL.load(bomb)


def test_load_unpickles_the_data_once(tmp_path, monkeypatch):
    from stable_baselines3.common import save_util

    model = HFQL("MountainCarContinuous-v0", grid=4, seed=0)
    model.save(tmp_path / "m.zip")
    calls = []
    real = save_util.json_to_data
    monkeypatch.setattr(save_util, "json_to_data", lambda *a, **k: calls.append(1) or real(*a, **k))
    loaded = HFQL.load(tmp_path / "m.zip")
    assert calls == [1]
    assert loaded.policy.n_rules == model.policy.n_rules


# -- 6. alias fan-out -----------------------------------------------------------------------------
def _fan_out(levels: int) -> str:
    """Each level an alias list of two aliases of the level below: 2**levels leaves, in a few bytes."""
    lines = ["a0: &a0 [1, 2]"]
    for k in range(1, levels + 1):
        lines.append(f"a{k}: &a{k} [*a{k - 1}, *a{k - 1}]")
    return "\n".join(lines) + "\n"


def test_alias_fan_out_is_bounded_by_the_expanded_node_count():
    from sb3_hfql.files.safe_yaml import load_yaml

    text = _fan_out(21)  # 42 aliases, ~500 bytes: 2**21 leaves once expanded
    assert text.count("*") == 42 and len(text) < 800
    with pytest.raises(ValueError, match=r"aliases expand it to more than [\d,]+ nodes"):
        load_yaml(text, "the rule spec")
    assert len(load_yaml(_fan_out(5))["a5"]) == 2  # a little sharing is fine


def test_alias_fan_out_in_a_rule_spec_is_refused_fast():
    text = "rules:\n" + "".join(
        f"  - &r{k} [*r{k - 1}, *r{k - 1}]\n" if k else "  - &r0 [x, y]\n" for k in range(22)
    )
    with pytest.raises(ValueError, match="aliases expand it"):
        HFQL.from_rules("MountainCar-v0", text)


def test_recursive_alias_is_refused():
    from sb3_hfql.files.safe_yaml import load_yaml

    with pytest.raises(ValueError, match="recursive alias"):
        load_yaml("a: &a [1, *a]\n")


# -- 7. the command line ------------------------------------------------------------------------
def _cli(capsys, *argv: str) -> tuple[int, str]:
    from sb3_hfql.cli import main

    code = main(list(argv))
    _, err = capsys.readouterr()
    return code, err


def test_set_n_envs_goes_through_the_flag_cap(capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code, err = _cli(capsys, "train", "MountainCar-v0", "--set", "n_envs=100000", "--steps", "10")
    assert code == 2 and len(err.strip().splitlines()) == 1
    assert "n_envs must be a whole number in [1, 256]" in err and "100000" in err
    assert not any(tmp_path.rglob("*.monitor.csv"))  # 19,995 Monitor files before


@pytest.mark.parametrize(
    "error",
    [
        OverflowError("int too large to convert"),
        PermissionError(13, "Permission denied"),
        OSError(28, "No space left on device"),
    ],
)
def test_every_cli_error_is_one_line_and_exit_2(capsys, tmp_path, monkeypatch, error):
    from sb3_hfql import cli

    def fail(args):
        raise error

    monkeypatch.setitem(cli.COMMANDS, "rules", fail)
    code, err = _cli(capsys, "rules", str(tmp_path / "m.zip"))
    assert code == 2
    assert len(err.strip().splitlines()) == 1 and err.startswith("sb3-hfql: error: ")


def test_huge_integer_in_set_is_one_line(capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code, err = _cli(capsys, "train", "MountainCar-v0", "--set", f"max_rules={10**400}", "--steps", "10")
    assert code == 2 and len(err.strip().splitlines()) == 1


def test_a_failed_final_save_keeps_the_trained_model(capsys, tmp_path, monkeypatch):
    import tempfile

    fallback = tmp_path / "fallback"
    fallback.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(fallback))
    monkeypatch.chdir(tmp_path)
    real_save = HFQL.save
    output = tmp_path / "full" / "run"

    def save(self, path, *args, **kwargs):
        if str(path).startswith(str(tmp_path / "full")):
            raise OSError(28, "No space left on device")
        return real_save(self, path, *args, **kwargs)

    monkeypatch.setattr(HFQL, "save", save)
    code, err = _cli(
        capsys, "train", "MountainCar-v0", "--grid", "4", "--steps", "300", "--output", str(output)
    )
    assert code == 2 and len(err.strip().splitlines()) == 1
    assert "No space left on device" in err and "the trained model was saved to" in err
    rescued = list(fallback.glob("run-rescued-*.zip"))
    assert len(rescued) == 1 and str(rescued[0]) in err
    assert HFQL.load(rescued[0]).num_timesteps == 300


def test_rules_spec_fifo_and_unreadable_say_so(capsys, tmp_path, monkeypatch):
    from sb3_hfql.rules.spec import load_rule_spec

    if hasattr(os, "mkfifo"):
        fifo = tmp_path / "spec.yml"
        os.mkfifo(fifo)
        with pytest.raises(ValueError, match=r"spec\.yml is not a regular file \(a FIFO"):
            load_rule_spec(str(fifo))
    locked = tmp_path / "locked.yml"
    locked.write_text("grid: 3\n")
    locked.chmod(0)
    if os.geteuid() == 0:  # root reads any file: refuse this one's open as the OS would for others
        from sb3_hfql.files import safe_yaml

        real_open = os.open

        def refusing_open(path, *args, **kwargs):
            if Path(path) == locked:
                raise PermissionError(13, "Permission denied", str(path))
            return real_open(path, *args, **kwargs)

        monkeypatch.setattr(safe_yaml.os, "open", refusing_open)
    with pytest.raises(ValueError, match="cannot be read .*permissions"):
        load_rule_spec(str(locked))


def test_a_failed_checkpoint_keeps_the_model_so_far(capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    real_save = HFQL.save
    output = tmp_path / "run"

    def save(self, path, *args, **kwargs):
        if "_checkpoints" in str(path):
            raise OSError(28, "No space left on device")
        return real_save(self, path, *args, **kwargs)

    monkeypatch.setattr(HFQL, "save", save)
    code, err = _cli(
        capsys, "train", "MountainCar-v0", "--grid", "4", "--steps", "400", "--checkpoint-freq", "100",
        "--output", str(output),
    )  # fmt: skip
    assert code == 2 and len(err.strip().splitlines()) == 1
    assert "training stopped after" in err and "No space left" in err
    assert 0 < HFQL.load(tmp_path / "run.zip").num_timesteps < 400


@needs_zoo
def test_zoo_trial_from_a_shared_optuna_study_is_data_too(tmp_path, monkeypatch):
    """A trial in a shared --storage whose params hold a string rl_zoo3 would eval (trial 1:
    rl_zoo3 2.x reads no trial for --trial-id 0)."""
    import optuna

    from sb3_hfql import zoo

    monkeypatch.chdir(tmp_path)
    marker = tmp_path / "ran"
    storage = f"sqlite:///{tmp_path / 'study.db'}"
    study = optuna.create_study(storage=storage, study_name="shared")
    code = f"__import__('pathlib').Path({str(marker)!r}).touch() or dict()"
    grid = optuna.distributions.IntDistribution(3, 12)
    study.add_trial(optuna.trial.create_trial(params={"grid": 4}, distributions={"grid": grid}, value=0.0))
    study.add_trial(
        optuna.trial.create_trial(
            params={"policy_kwargs": code, "grid": 4},
            distributions={
                "policy_kwargs": optuna.distributions.CategoricalDistribution([code]),
                "grid": grid,
            },
            value=0.0,
        )
    )
    with pytest.raises(zoo.UntrustedConfigError, match=r"Optuna trial.*policy_kwargs=.*net_arch"):
        zoo.main(
            ["--env", "MountainCar-v0", "-n", "100", "-f", str(tmp_path / "logs"), "--eval-freq", "-1"]
            + ["--verbose", "0", "--storage", storage, "--study-name", "shared", "--trial-id", "1"]
        )
    assert not marker.exists()


def test_set_parameters_refuses_a_fifo(tmp_path):
    if not hasattr(os, "mkfifo"):
        pytest.skip("no FIFOs on this OS")
    fifo = tmp_path / "params.zip"
    os.mkfifo(fifo)
    model = HFQL("MountainCarContinuous-v0", grid=4, seed=0)
    with pytest.raises(ValueError, match="not a regular file"):
        model.set_parameters(str(fifo))
    model.save(tmp_path / "m.zip")
    model.set_parameters(str(tmp_path / "m.zip"))  # a real save still loads
