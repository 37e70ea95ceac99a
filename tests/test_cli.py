"""The sb3-hfql command line (sb3_hfql.cli) and the RL Zoo entry point (sb3_hfql.zoo)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from sb3_hfql import HFQL
from sb3_hfql.cli import main

ROOT = Path(__file__).resolve().parent.parent
SCRIPT = Path(sys.executable).parent / "sb3-hfql"


def run(capsys, *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    """A small model trained through the CLI: (directory, output stem)."""
    directory = tmp_path_factory.mktemp("cli")
    output = directory / "mcc"
    code = main(
        [
            "train",
            "MountainCarContinuous-v0",
            "--grid",
            "5",
            "--q-init",
            "50",
            "--learning-rate",
            "0.2",
            "--steps",
            "2000",
            "--seed",
            "0",
            "--checkpoint-freq",
            "1000",
            "--output",
            str(output),
        ]
    )
    assert code == 0
    return directory, output


def test_console_script_help():
    if not SCRIPT.exists():
        pytest.skip("console script not installed (pip install -e .)")
    result = subprocess.run([str(SCRIPT), "--help"], capture_output=True, text=True, timeout=120)
    assert result.returncode == 0
    assert "examples:" in result.stdout and "sb3-hfql train" in result.stdout
    for command in ("train", "evaluate", "rules", "plot", "export", "compile"):
        assert command in result.stdout


def test_help_in_process(capsys):
    code, out, _ = run(capsys, "--help")
    assert code == 0 and "examples:" in out
    code, out, _ = run(capsys, "train", "--help")
    assert code == 0 and "--learning-rate" in out and "--config" in out and "--checkpoint-freq" in out


def test_train_writes_model_monitor_and_checkpoints(trained, capsys):
    directory, output = trained
    model = HFQL.load(f"{output}.zip")
    assert model.num_timesteps == 2000 and model.learning_rate == 0.2 and model.q_init == 50.0
    assert model.policy.grid == (5, 5)
    assert list((directory / "mcc_monitor").glob("*.monitor.csv"))
    assert sorted(p.name for p in (directory / "mcc_checkpoints").iterdir()) == [
        "mcc_1000_steps.zip",
        "mcc_2000_steps.zip",
    ]


def test_evaluate_rules_export_plot(trained, capsys, tmp_path):
    _, output = trained
    code, out, _ = run(capsys, "evaluate", f"{output}.zip", "MountainCarContinuous-v0", "--episodes", "1")
    assert code == 0 and "mean reward" in out and "+/-" in out and "success rate" in out

    code, out, _ = run(
        capsys,
        "rules",
        str(output),
        "--sort-by",
        "visits",
        "--top",
        "3",
        "--input-names",
        "position,velocity",
        "--action-names",
        "push",
    )
    assert code == 0 and "showing 3 of 25 rules" in out
    assert out.count("IF position is") == 3 and "THEN push" in out

    code, out, _ = run(capsys, "rules", f"{output}.zip", "--markdown")
    assert code == 0 and "| rule | IF x0 | x1 | THEN |" in out

    export = tmp_path / "exported"
    code, out, _ = run(capsys, "export", f"{output}.zip", str(export))
    assert code == 0 and (tmp_path / "exported.json").is_file() and (tmp_path / "exported.npz").is_file()
    code, out, _ = run(capsys, "rules", f"{export}.json", "--top", "2")
    assert code == 0 and "showing 2 of 25" in out
    code, out, _ = run(capsys, "evaluate", str(export), "MountainCarContinuous-v0", "--episodes", "1")
    assert code == 0

    pytest.importorskip("matplotlib")
    plots = tmp_path / "plots"
    code, out, _ = run(
        capsys, "plot", f"{output}.zip", "--output-dir", str(plots), "--input-names", "position,velocity"
    )
    assert code == 0
    assert sorted(p.name for p in plots.iterdir()) == [
        "learning_curve.png",
        "partition.png",
        "policy.png",
        "value.png",
    ]


def test_config_file_sections_and_flags_win(tmp_path, capsys):
    config = tmp_path / "hfql.yml"
    config.write_text(
        "MountainCar-v0:\n  n_timesteps: 300\n  policy: FuzzyPolicy\n  grid: 4\n  gamma: 0.9\n  membership: crisp\n"
        "other-v0:\n  grid: 9\n"
    )
    out_path = tmp_path / "mc"
    code, _, err = run(
        capsys,
        "train",
        "MountainCar-v0",
        "--config",
        str(config),
        "--gamma",
        "0.95",
        "--set",
        "q_init=0.0",
        "--output",
        str(out_path),
    )
    assert code == 0, err
    model = HFQL.load(out_path)
    assert model.num_timesteps == 300 and model.policy.grid == (4, 4) and model.membership == "crisp"
    assert model.gamma == 0.95 and model.q_init == 0.0


def test_a_box_with_infinite_entries_trains_from_the_command_line(tmp_path, capsys):
    # YAML's .inf leaves an input to the warm-up: the settings check must not refuse it
    bounds = "observation_bounds=[[-2.4, -.inf, -0.21, -.inf], [2.4, .inf, 0.21, .inf]]"
    code, _, err = run(
        capsys, "train", "CartPole-v1", "--set", bounds, "--steps", "200", "--output", str(tmp_path / "m")
    )
    assert code == 0, err
    model = HFQL.load(tmp_path / "m")
    low, high = model.policy.obs_low.numpy(), model.policy.obs_high.numpy()
    np.testing.assert_array_equal(low[[0, 2]], [-2.4, -0.21])
    assert np.isfinite(low).all() and np.isfinite(high).all()


def test_every_hyperparameter_flag_reaches_hfql(tmp_path, capsys):
    code, _, err = run(
        capsys,
        "train",
        "MountainCar-v0",
        "--trace-lambda",
        "0.9",
        "--trace-kind",
        "replacing",
        "--split-dims",
        "widest",
        "--exploration-final-eps",
        "0.02",
        "--steps",
        "100",
        "--output",
        str(tmp_path / "m"),
    )
    assert code == 0, err
    model = HFQL.load(tmp_path / "m")
    assert model.trace_kind == "replacing" and model.trace_lambda == 0.9
    assert model.split_dims == "widest" and model.exploration_final_eps == 0.02


def test_flag_choices_are_the_librarys():
    from sb3_hfql.cli import _HYPER_OPTIONS
    from sb3_hfql.config import (
        EXPANSION_POLICIES,
        MEMBERSHIPS,
        SPLIT_GEOMETRIES,
        SPLIT_MODES,
        SPLIT_TIMINGS,
        TRACE_KINDS,
        VARIANTS,
    )

    library = {
        "variant": set(VARIANTS),
        "membership": set(MEMBERSHIPS),
        "trace_kind": set(TRACE_KINDS),
        "expansion_policy": set(EXPANSION_POLICIES),
        "split_dims": {*SPLIT_MODES, "auto"},
        "split_timing": set(SPLIT_TIMINGS),
        "split_geometry": set(SPLIT_GEOMETRIES),
    }
    assert {dest for dest, options in _HYPER_OPTIONS.items() if "choices" in options} == set(library)
    for dest, values in library.items():
        assert set(_HYPER_OPTIONS[dest]["choices"]) == values, dest


@pytest.mark.parametrize("source", ["--tuned", "--config"])
def test_shipped_hyperparameters_work_for_cli_train(source, tmp_path, capsys):
    from sb3_hfql.hyperparams import HYPERPARAMS_FILE, tuned_hyperparameters

    flags = ["--tuned"] if source == "--tuned" else ["--config", str(HYPERPARAMS_FILE)]
    code, _, err = run(
        capsys, "train", "MountainCar-v0", *flags, "--steps", "200", "--output", str(tmp_path / "m")
    )
    assert code == 0, err
    model = HFQL.load(tmp_path / "m")
    tuned = tuned_hyperparameters("MountainCar-v0")
    assert model.policy.grid == (tuned["grid"],) * 2 and model.trace_lambda == tuned["trace_lambda"]


def test_tuned_without_a_section_names_the_tuned_envs(capsys):
    code, _, err = run(capsys, "train", "FrozenLake-v1", "--tuned", "--steps", "10")
    assert code == 2 and "no tuned HFQL settings for 'FrozenLake-v1'" in err and "MountainCar-v0" in err


def test_train_from_rules_spec(tmp_path, capsys):
    spec = tmp_path / "rules.yml"
    spec.write_text("grid: 3\ndefault: 1\nrules:\n  - if: {x1: NEGATIVE}\n    then: -1\n")
    code, _, err = run(
        capsys,
        "train",
        "MountainCarContinuous-v0",
        "--rules-spec",
        str(spec),
        "--steps",
        "100",
        "--q-init",
        "0",
        "--output",
        str(tmp_path / "m"),
    )
    assert code == 0, err
    assert HFQL.load(tmp_path / "m").policy.grid == (3, 3)


@pytest.mark.parametrize(
    "argv, fragment",
    [
        (["train", "NoSuchEnv-v0"], "unknown environment 'NoSuchEnv-v0'"),
        (["train", "MountainCar-v1", "--steps", "10"], "did you mean MountainCar-v0"),
        (["evaluate", "missing.zip", "MountainCar-v0"], "no model at missing.zip"),
        (["rules", "nothere"], "no model at nothere"),
        (["train", "MountainCar-v0", "--grid", "x"], "--grid"),
        (["train", "MountainCar-v0", "--learning-rate"], "expected one argument"),
        (["train", "MountainCar-v0", "--bogus", "3"], "unrecognized arguments"),
        (["frobnicate"], "invalid choice"),
        (["train", "MountainCar-v0", "--trace-kind", "dutch"], "invalid choice: 'dutch'"),
        ([], "required"),
        (
            ["train", "MountainCar-v0", "--grid", "1", "--steps", "10"],
            "grid must be a whole number >= 2, got 1",
        ),
        (["train", "MountainCar-v0", "--set", "colour=1"], "unknown hyperparameter"),
        (["train", "MountainCar-v0", "--config", "nope.yml"], "config file nope.yml does not exist"),
        (["plot", "model.zip"], "--output-dir"),
    ],
)
def test_errors_are_one_line_exit_2(argv, fragment, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code, out, err = run(capsys, *argv)
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and fragment in lines[0] and "Traceback" not in err
    assert lines[0].startswith("sb3-hfql")


def test_evaluate_rejects_wrong_env(trained, capsys):
    _, output = trained
    code, _, err = run(capsys, "evaluate", f"{output}.zip", "MountainCar-v0")
    assert code == 2 and "was trained on" in err


# -- RL Baselines3 Zoo ---------------------------------------------------------------------------
def test_zoo_argv_defaults():
    from sb3_hfql.zoo import default_config, zoo_argv

    assert default_config() == ROOT / "sb3_hfql" / "hyperparams" / "hfql.yml"
    assert zoo_argv(["--env", "MountainCar-v0"]) == [
        "--algo",
        "hfql",
        "--env",
        "MountainCar-v0",
        "--conf-file",
        str(default_config()),
    ]
    assert zoo_argv(["--env", "X", "--conf-file", "mine.yml"])[-2:] == ["--conf-file", "mine.yml"]


def test_zoo_training_run_writes_a_model(tmp_path, monkeypatch):
    pytest.importorskip("rl_zoo3")
    from sb3_hfql import zoo

    monkeypatch.chdir(tmp_path)
    zoo.main(
        [
            "--env",
            "MountainCar-v0",
            "-n",
            "300",
            "-f",
            str(tmp_path / "logs"),
            "--eval-freq",
            "-1",
            "--seed",
            "0",
            "--verbose",
            "0",
        ]
    )
    from rl_zoo3.utils import ALGOS

    assert ALGOS["hfql"] is HFQL
    saved = tmp_path / "logs" / "hfql" / "MountainCar-v0_1" / "MountainCar-v0.zip"
    assert saved.is_file()
    model = HFQL.load(saved)
    from sb3_hfql.hyperparams import tuned_hyperparameters

    section = tuned_hyperparameters("MountainCar-v0")  # the packaged section's settings
    assert model.num_timesteps == 300 and model.policy.grid == (section["grid"],) * 2
    assert model.trace_lambda == section["trace_lambda"]


def test_zoo_enjoy_replays_the_trained_model(tmp_path, monkeypatch, capsys):
    pytest.importorskip("rl_zoo3")
    from sb3_hfql import zoo

    monkeypatch.chdir(tmp_path)
    logs = str(tmp_path / "logs")
    zoo.main(["--env", "MountainCar-v0", "-n", "300", "-f", logs, "--eval-freq", "-1", "--verbose", "0"])
    zoo.enjoy_main(["--env", "MountainCar-v0", "-f", logs, "--no-render", "-n", "250", "--exp-id", "1"])
    out = capsys.readouterr().out
    assert "Episode Reward:" in out and "Episode Length 200" in out  # enjoy loaded HFQL and ran it


def test_zoo_record_video_of_the_trained_model(tmp_path, monkeypatch):
    pytest.importorskip("rl_zoo3")
    pytest.importorskip("moviepy")
    from sb3_hfql import zoo

    monkeypatch.chdir(tmp_path)
    logs = str(tmp_path / "logs")
    zoo.main(["--env", "MountainCar-v0", "-n", "300", "-f", logs, "--eval-freq", "-1", "--verbose", "0"])
    videos = tmp_path / "videos"
    arguments = ["--env", "MountainCar-v0", "-f", logs, "-n", "20", "--exp-id", "1", "-o", str(videos)]
    with pytest.raises(SystemExit, match="UnsafeLoader.*--trust-config"):  # it reads the folder unsafely
        zoo.record_video_main(arguments)
    assert not videos.exists()
    zoo.record_video_main([*arguments, "--trust-config"])
    assert [path.suffix for path in videos.iterdir()] == [".mp4"]


def test_zoo_optimize_samples_hfql_settings(tmp_path, monkeypatch):
    optuna = pytest.importorskip("optuna")
    from sb3_hfql import zoo

    monkeypatch.chdir(tmp_path)
    storage = f"sqlite:///{tmp_path / 'study.db'}"
    zoo.main(
        [
            "--env",
            "MountainCar-v0",
            "-optimize",
            "--n-trials",
            "2",
            "-n",
            "400",
            "--n-evaluations",
            "1",
            "--eval-episodes",
            "11",
            "--sampler",
            "random",
            "--pruner",
            "none",
            "--storage",
            storage,
            "--study-name",
            "hfql_smoke",
            "-f",
            str(tmp_path / "logs"),
            "--seed",
            "0",
            "--verbose",
            "0",
        ]
    )
    study = optuna.load_study(study_name="hfql_smoke", storage=storage)
    assert len(study.trials) == 2
    params = zoo.convert_hfql_params(study.trials[0].params)
    assert 0.8 <= params["gamma"] < 1.0 and "one_minus_gamma" not in params and "rule_base" not in params
    assert HFQL("MountainCarContinuous-v0", **params).learning_rate == params["learning_rate"]


def test_rules_into_a_closed_pipe_is_quiet(tmp_path):
    HFQL("MountainCarContinuous-v0", grid=40, seed=0).save(tmp_path / "big")  # 1,600 rules: > a pipe's buffer
    command = f"{sys.executable} -m sb3_hfql.cli rules {tmp_path / 'big.zip'} | head -n 1"
    result = subprocess.run(command, shell=True, capture_output=True, text=True, timeout=120)
    assert result.stdout.count("\n") == 1 and "Traceback" not in result.stderr, result.stderr


def test_growth_flags_reach_the_model(tmp_path, capsys):
    code, _, err = run(
        capsys,
        "train",
        "MountainCarContinuous-v0",
        "--variant",
        "HFQL",
        "--max-rules",
        "auto",
        "--split-maturity",
        "yes",
        "--split-margin",
        "1.5",
        "--split-interval",
        "3",
        "--split-timing",
        "step",
        "--split-geometry",
        "replace",
        "--raw-score-window",
        "100",
        "--steps",
        "300",
        "--output",
        str(tmp_path / "m"),
    )
    assert code == 0, err
    model = HFQL.load(tmp_path / "m")
    assert model.max_rules == 25 and model.split_maturity is True and model.split_margin == 1.5
    assert (model.split_interval, model.split_timing, model.split_geometry) == (3, "step", "replace")
    assert model.raw_score_window == 100


@pytest.mark.parametrize(
    "flag, value, message",
    [
        ("--split-maturity", "maybe", "expected yes or no, got 'maybe'"),
        ("--max-rules", "lots", "expected an integer, 'none' or 'auto', got 'lots'"),
        ("--split-interval", "0", "split_interval must be a whole number >= 1"),
    ],
)
def test_bad_growth_flags_are_one_line_errors(flag, value, message, tmp_path, capsys):
    code, _, err = run(
        capsys,
        "train",
        "MountainCarContinuous-v0",
        flag,
        value,
        "--steps",
        "10",
        "--output",
        str(tmp_path / "m"),
    )
    assert code == 2 and message in err and "Traceback" not in err


def test_zoo_sampler_rule_base_kinds_follow_the_variable(monkeypatch):
    optuna = pytest.importorskip("optuna")
    from sb3_hfql import zoo

    monkeypatch.setenv(zoo.RULE_BASES_VARIABLE, "grown")
    study = optuna.create_study(sampler=optuna.samplers.RandomSampler(seed=0))
    for _ in range(8):
        params = zoo.sample_hfql_params(study.ask(), 3, 1, {})
        assert params["max_rules"] in zoo.SAMPLED_BUDGETS and "grid" not in params
    monkeypatch.setenv(zoo.RULE_BASES_VARIABLE, "uniform,tiles")
    with pytest.raises(ValueError, match=r"SB3_HFQL_ZOO_RULE_BASES must name some of \['uniform', 'grown'\]"):
        zoo.sample_hfql_params(study.ask(), 3, 1, {})


def test_zoo_sampler_tries_the_levers_the_variable_names(monkeypatch):
    optuna = pytest.importorskip("optuna")
    from sb3_hfql import zoo

    study = optuna.create_study(sampler=optuna.samplers.RandomSampler(seed=0))
    monkeypatch.delenv(zoo.LEVERS_VARIABLE, raising=False)
    params = zoo.sample_hfql_params(study.ask(), 3, 1, {})
    assert not {"step_size_decay", "exploration_visits", "replay_steps", "action_centres"} & set(params)
    monkeypatch.setenv(zoo.LEVERS_VARIABLE, "replay, step_size_decay,exploration_visits,action_centres")
    seen_replay = set()
    for _ in range(24):
        params = zoo.sample_hfql_params(study.ask(), 1, 1, {})
        assert params["step_size_decay"] in zoo.SAMPLED_LEVERS["step_size_decay"]["step_size_decay"]
        assert params["exploration_visits"] in zoo.SAMPLED_LEVERS["exploration_visits"]["exploration_visits"]
        assert params["action_centres"] in (3, 5, 7)
        # Replay off leaves HFQL's defaults; on, it comes with a buffer size.
        seen_replay.add("replay_steps" in params)
        assert ("replay_steps" in params) == ("replay_buffer_size" in params)
        assert params.get("replay_steps", 1) in (1, 2, 4)
    assert seen_replay == {True, False}
    model = HFQL("Pendulum-v1", **{**params, "replay_steps": 2, "replay_buffer_size": 1000})
    assert model.replay_steps == 2 and model.action_centres == params["action_centres"]


@pytest.mark.parametrize("text", ["replay,tiles", "replay,replay", "grid"])
def test_zoo_sampler_refuses_unknown_or_repeated_levers(text, monkeypatch):
    optuna = pytest.importorskip("optuna")
    from sb3_hfql import zoo

    monkeypatch.setenv(zoo.LEVERS_VARIABLE, text)
    study = optuna.create_study()
    with pytest.raises(ValueError, match=r"SB3_HFQL_ZOO_LEVERS must name some of \['step_size_decay'"):
        zoo.sample_hfql_params(study.ask(), 3, 1, {})


def test_zoo_converter_turns_replay_off_into_the_defaults():
    from sb3_hfql import zoo

    params = zoo.convert_hfql_params({"rule_base": "grown", "max_rules": 100, "replay_steps": 0})
    assert "replay_steps" not in params and "replay_buffer_size" not in params
    params = zoo.convert_hfql_params({"replay_steps": 4, "replay_buffer_size": 5000})
    assert (params["replay_steps"], params["replay_buffer_size"]) == (4, 5000)


PENDULUM_LIKE = dict(
    learning_rate=0.3, gamma=0.98, trace_lambda=0.9, trace_kind="replacing", q_init=10.0,
    exploration_initial_eps=0.2, exploration_fraction=0.25, max_rules=3000, expansion_policy="variance",
)  # fmt: skip


@pytest.mark.parametrize(
    "section, levers",
    [
        (PENDULUM_LIKE, []),
        (
            {**PENDULUM_LIKE, "replay_buffer_size": 5000, "replay_steps": 2, "step_size_decay": 0.5},
            ["replay", "step_size_decay"],
        ),
        (
            {
                **{k: v for k, v in PENDULUM_LIKE.items() if k != "expansion_policy"},
                "max_rules": None,
                "grid": 7,
            },
            ["replay", "action_centres"],
        ),
    ],
)
def test_zoo_sampler_params_invert_the_converter(section, levers):
    """A section enqueued as sampler parameters comes back from the sampler as the same HFQL arguments."""
    optuna = pytest.importorskip("optuna")
    from sb3_hfql import zoo

    raw = zoo.sampler_params(section, levers)
    back = zoo.convert_hfql_params(zoo._sample(optuna.trial.FixedTrial(raw), levers))
    for key, value in section.items():
        assert back[key] == pytest.approx(value) if isinstance(value, float) else back[key] == value, key


@pytest.mark.parametrize(
    "change, message",
    [
        ({"q_init": 5.0}, "outside the sampler's space: '5.0' not in"),
        (
            {"learning_rate": 0.9},
            "outside the sampler's space: The value 0.9 of the parameter 'learning_rate'",
        ),
        ({"max_rules": 250}, "outside the sampler's space"),
        ({"tilings": 2}, "the section sets ['tilings'], which the sampler does not sample"),
        ({"replay_buffer_size": 5000}, "the section sets ['replay_buffer_size']"),
        ({"gamma": None}, "must give ['gamma'] explicitly"),
        ({"grid": 5}, "the section sets ['grid']"),  # a grown section's start grid is not sampled
    ],
)
def test_zoo_sampler_params_refuse_what_the_sampler_cannot_draw(change, message):
    pytest.importorskip("optuna")
    from sb3_hfql import zoo

    section = {key: value for key, value in {**PENDULUM_LIKE, **change}.items() if value is not None}
    with pytest.raises(ValueError) as error:
        zoo.sampler_params(section)
    assert message in str(error.value)


def test_zoo_uniform_trials_stay_uniform_past_two_inputs():
    from sb3_hfql import zoo

    params = zoo.convert_hfql_params({"rule_base": "uniform", "grid": 5, "one_minus_gamma": 0.01})
    assert params["max_rules"] is None and params["grid"] == 5
    model = HFQL("CartPole-v1", **params, observation_bounds=([-4.8, -5, -0.42, -5], [4.8, 5, 0.42, 5]))
    assert model.n_rules == 5**4 and not model.hierarchical


def _packaged_ids() -> list[str]:
    from sb3_hfql.hyperparams import tuned_env_ids

    return [env_id for env_id in tuned_env_ids() if "LaneKeeping" not in env_id and "Racetrack" not in env_id]


@pytest.mark.parametrize("env_id", _packaged_ids())
def test_every_packaged_section_trains_on_its_env(env_id):
    """Each tuned section of hfql.yml builds and trains a model on its env (with its wrapper)."""
    import gymnasium as gym

    from sb3_hfql.hyperparams import tuned_hyperparameters

    section = tuned_hyperparameters(env_id, with_run_keys=True)
    env = gym.make(env_id)
    if "env_wrapper" in section:
        module, _, name = section["env_wrapper"].rpartition(".")
        env = getattr(__import__(module, fromlist=[name]), name)(env)
    model = HFQL(env, seed=0, **tuned_hyperparameters(env_id)).learn(300)
    assert model.n_rules <= (model.max_rules or model.n_rules)


def test_train_tuned_reads_pendulums_angle_without_a_wrapper(tmp_path, capsys):
    """Pendulum's tuned section reads its (cos, sin) pair as the angle (angle_inputs): the model
    takes the env's own 3 inputs, its rule base has 2, and evaluate needs nothing more."""
    code, out, err = run(
        capsys, "train", "Pendulum-v1", "--tuned", "--steps", "10", "--output", str(tmp_path / "m")
    )
    assert code == 0, err
    model = HFQL.load(tmp_path / "m.zip")
    assert model.observation_space.shape == (3,) and model.policy.layout.n_dims == 2
    code, out, err = run(capsys, "evaluate", str(tmp_path / "m.zip"), "Pendulum-v1", "--episodes", "1")
    assert code == 0 and "mean reward" in out, err


def test_train_without_tuned_says_once_that_env_has_a_tuned_section(tmp_path, capsys):
    hint = "training Pendulum-v1 with HFQL's defaults; it has tuned settings in sb3_hfql/hyperparams/hfql.yml: pass --tuned"
    code, _, err = run(capsys, "train", "Pendulum-v1", "--steps", "10", "--output", str(tmp_path / "a"))
    assert code == 0 and err.count(hint) == 1, err
    code, _, err = run(
        capsys, "train", "Pendulum-v1", "--tuned", "--steps", "10", "--output", str(tmp_path / "b")
    )
    assert code == 0 and "tuned settings" not in err, err
    code, _, err = run(capsys, "train", "FrozenLake-v1", "--steps", "10", "--output", str(tmp_path / "c"))
    assert code == 0 and "tuned settings" not in err, err  # no section: nothing to say


def test_train_config_applies_its_env_wrapper(tmp_path, capsys):
    """A config's env_wrapper wraps each env, as the zoo does (3 raw inputs; the angle and the
    velocity: 2); evaluating on the bare env names the mismatch."""
    config = tmp_path / "pendulum.yml"
    config.write_text("Pendulum-v1:\n  env_wrapper: sb3_hfql.wrappers.AngleObservation\n  grid: 3\n")
    code, out, err = run(
        capsys,
        "train",
        "Pendulum-v1",
        "--config",
        str(config),
        "--steps",
        "10",
        "--output",
        str(tmp_path / "m"),
    )
    assert code == 0, err
    model = HFQL.load(tmp_path / "m.zip")
    assert model.observation_space.shape == (2,) and model.num_timesteps == 10
    code, _, err = run(capsys, "evaluate", str(tmp_path / "m.zip"), "Pendulum-v1", "--episodes", "1")
    assert code == 2 and "was trained on observation Box" in err


@pytest.mark.parametrize(
    "wrapper,message",
    [
        ("os.system", "names a module a config file may not import"),  # importing runs its code
        ("no_such_module.Wrapper", "names a module a config file may not import"),
        ("gymnasium.wrappers.FlattenObservationX", "could not be imported"),
        ("gymnasium.wrappers.vector", "not a gymnasium.Wrapper subclass"),
        ("AngleObservation", "must be 'module.Class'"),
        ({"sb3_hfql.wrappers.AngleObservation": [1]}, "must be 'module.Class'"),
    ],
)
def test_train_config_env_wrapper_errors(tmp_path, capsys, wrapper, message):
    import yaml

    config = tmp_path / "c.yml"
    config.write_text(yaml.safe_dump({"Pendulum-v1": {"env_wrapper": wrapper}}))
    code, _, err = run(capsys, "train", "Pendulum-v1", "--config", str(config), "--steps", "10")
    assert code == 2 and "env_wrapper" in err and message in err
