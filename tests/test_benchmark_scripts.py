"""Each benchmark script's --quick mode runs end to end and writes its report (a smoke, not a figure)."""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
import yaml

ROOT = Path(__file__).resolve().parent.parent


def run_script(name: str, *args: str, timeout: int = 600) -> subprocess.CompletedProcess:
    return run_python(str(ROOT / "benchmarks" / name), *args, timeout=timeout)


def run_python(*args: str, timeout: int = 600) -> subprocess.CompletedProcess:
    """``python ARGS...`` in the repository's root, its output captured."""
    return subprocess.run(
        [sys.executable, *args],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=timeout,
        check=False,
    )


def test_paper_table1_quick(tmp_path):
    result = run_script("paper_table1.py", "--quick", "--output-dir", str(tmp_path))
    assert result.returncode == 0, result.stderr[-3000:]
    report = (tmp_path / "table1_quick.md").read_text()
    for row in ("| QL | 25 |", "| FQL | 100 |", "| HQL | 25 |", "| HFQL | 100 |", "91.19", "73.6"):
        assert row in report
    for section in (
        "% reward > 0",
        "## What growth did",
        "## Growth options, one at a time",
        "The paper's claim",
    ):
        assert section in report
    raw = json.loads((tmp_path / "table1_quick.json").read_text())
    assert len(raw["paper_rows"]) == 8 and raw["env_steps_per_second"] > 0
    for row in raw["paper_rows"]:  # both completion readings, and a summed reward > 0 needs the goal
        assert 0.0 <= row["positive"] <= row["completed"] <= 100.0
    grown = [row for row in raw["paper_rows"] if row["kwargs"].get("max_rules")]
    assert len(grown) == 4 and all(row["growth"]["distinct_rules"] == row["rules"] for row in grown)
    assert {r["row"] for r in raw["ablation_rows"]} >= {
        "HFQL 25: default growth",
        "HFQL 25: old growth (before issue 10)",
    }
    assert {r["row"] for r in raw["beyond_rows"]} >= {
        "HQL q=1 td_error",
        "HFQL q=1 disagreement",
        "HQL ±1 λ td_error",
    }
    assert raw["beyond_rows"][-2]["kwargs"]["trace_kind"] == "replacing"
    for figure in (
        "fig4_value_ql25_quick.png",
        "fig5_learning_curves_quick.png",
        "fig6_partition_hfql25_quick.png",
    ):
        assert (tmp_path / figure).stat().st_size > 1000


def test_sb3_quality_quick(tmp_path):
    result = run_script("sb3_quality.py", "--quick", "--workers", "1", "--output-dir", str(tmp_path))
    assert result.returncode == 0, result.stderr[-3000:]
    raw = json.loads((tmp_path / "sb3_quality_quick.json").read_text())
    assert len(raw["mountaincar_continuous"]) == 2 and len(raw["mountaincar"]) == 2
    speed = raw["speed"]
    assert speed["hfql_steps_per_s"] > 0 and speed["fixed_action_steps_per_s"] > 0
    assert speed["replayed_action_steps_per_s"] > 0
    assert speed["replayed_action_episodes"] == speed["hfql_episodes"]  # the replay retraced HFQL's episodes
    report = (tmp_path / "sb3_quality_quick.md").read_text()
    assert "HFQL.learn runs at" in report and "replaying its own actions" in report


def test_soak_quick(tmp_path):
    result = run_script("soak.py", "--quick", "--output-dir", str(tmp_path))
    assert result.returncode == 0, result.stderr[-3000:]
    assert "Verdict" in (tmp_path / "soak_quick.md").read_text()


def test_reference_policies_quick(tmp_path):
    result = run_script("reference_policies.py", "--quick", "--output-dir", str(tmp_path))
    assert result.returncode == 0, result.stderr[-3000:]
    rows = {
        r["policy"]: r for r in json.loads((tmp_path / "reference_policies_quick.json").read_text())["rows"]
    }
    # pushing along the velocity needs no grid: the same 51.8 steps at any resolution
    assert rows["push along the velocity"]["steps"] == pytest.approx(51.82)
    assert all(r["completed"] == 100.0 for r in rows.values())
    assert rows["minimum time"]["steps"] < rows["the paper's reward, gamma 0.98"]["steps"]


def test_kernel_costs_quick(tmp_path):
    result = run_script("kernel_costs.py", "--quick", "--output-dir", str(tmp_path))
    assert result.returncode == 0, result.stderr[-3000:]
    rows = {r["rule_base"]: r for r in json.loads((tmp_path / "kernel_costs_quick.json").read_text())["rows"]}
    assert rows["QL 100 (crisp 10 x 10)"]["mean_match_set"] == 1.0
    assert rows["FQL 100 (triangular 10 x 10)"]["mean_match_set"] == 4.0  # 2 x 2 overlapping sets
    assert rows["HFQL 100 (triangular, grown)"]["rules"] == 100
    assert all(r["step_ns"] > 0 and r["match_set_ns"] > 0 for r in rows.values())


SCRIPTS = [
    "paper_table1.py",
    "sb3_quality.py",
    "soak.py",
    "reference_policies.py",
    "kernel_costs.py",
    "classic_control.py",
    "defaults_sweep.py",
    "first_use.py",
    "tabular.py",
    "lane_keeping_holdout.py",
    "coarse_start.py",
    "q_init_transfer.py",
    "episode_ends.py",
]


@pytest.mark.parametrize("script", SCRIPTS)
def test_scripts_explain_themselves(script, script_help):
    code, output = script_help[script]
    assert code == 0 and "--quick" in output, output[-2000:]


# Every script's --help in one fresh process (one import of torch, not one per script), each run
# as `python benchmarks/NAME --help` runs it: as __main__, with benchmarks/ first on sys.path.
HELP = textwrap.dedent(
    """
    import contextlib, io, json, runpy, sys
    folder, names = sys.argv[1], sys.argv[2:]
    sys.path.insert(0, folder)
    found = {}
    for name in names:
        sys.argv = [f"{folder}/{name}", "--help"]
        output = io.StringIO()
        code = 0
        with contextlib.redirect_stdout(output), contextlib.redirect_stderr(output):
            try:
                runpy.run_path(f"{folder}/{name}", run_name="__main__")
            except SystemExit as stop:
                code = stop.code if isinstance(stop.code, int) else (0 if stop.code is None else 1)
            except Exception as error:
                code, output = 1, io.StringIO(f"{type(error).__name__}: {error}")
        found[name] = (code, output.getvalue())
    print(json.dumps(found))
    """
)


@pytest.fixture(scope="module")
def script_help() -> dict[str, tuple[int, str]]:
    result = run_python("-c", HELP, str(ROOT / "benchmarks"), *SCRIPTS, timeout=300)
    assert result.returncode == 0, result.stderr[-3000:]
    return {name: tuple(value) for name, value in json.loads(result.stdout.strip().splitlines()[-1]).items()}


def test_first_use_quick(tmp_path):
    """The warm run of benchmarks/first_use.py (its cold run compiles for half a minute or more)."""
    output = tmp_path / "first_use_quick.md"
    result = run_script("first_use.py", "--quick", "--output", str(output))
    assert result.returncode == 0, result.stderr[-3000:]
    report = output.read_text()
    assert "| warm |" in report and "Quick smoke" in report
    runs = json.loads(output.with_suffix(".json").read_text())["runs"]
    assert runs["warm"]["learn"] > 0 and runs["warm"]["notice"] <= 1  # 1 if this run filled the cache


def test_zoo_tuning_quick(tmp_path):
    """The CI smoke of the search, starting from hfql.yml's section and sampling a lever."""
    from sb3_hfql.hyperparams import tuned_hyperparameters

    result = run_script(
        "zoo_tuning.py", "--env", "Pendulum-v1", "--quick", "--enqueue-shipped",
        "--levers", "replay,exploration_visits,q_average_steps",
        "--out-dir", str(tmp_path),
    )  # fmt: skip
    assert result.returncode == 0, result.stderr[-3000:]
    assert "| trial | value | per seed | HFQL arguments |" in result.stderr
    trials = {
        t["trial"]: t["hfql"] for t in json.loads((tmp_path / "zoo_Pendulum-v1.json").read_text())["trials"]
    }
    shipped = tuned_hyperparameters("Pendulum-v1")
    assert trials[0]["learning_rate"] == shipped["learning_rate"]
    assert trials[0]["replay_steps"] == shipped["replay_steps"] and "step_size_decay" not in trials[0]
    assert trials[0]["q_average_steps"] == shipped["q_average_steps"] == 2000


def test_zoo_tuning_wrapper_and_recheck(tmp_path):
    """--env-wrapper puts the wrapper in the base section; --recheck scores the best trial, the base
    section alone and hfql.yml's section on seeds 0-4 and writes the best one as a candidate section."""
    wrapper = "sb3_hfql.wrappers.AngleObservation"
    search = run_script(
        "zoo_tuning.py",
        "--env",
        "Pendulum-v1",
        "--quick",
        "--env-wrapper",
        "none",
        "--out-dir",
        str(tmp_path),
    )
    assert search.returncode == 0, search.stderr[-3000:]
    assert "env_wrapper" not in json.loads((tmp_path / "zoo_Pendulum-v1.json").read_text())["section"]
    recheck = run_script(
        "zoo_tuning.py", "--env", "Pendulum-v1", "--recheck", "1", "--out-dir", str(tmp_path)
    )
    assert recheck.returncode == 0, recheck.stderr[-3000:]
    report = (tmp_path / "zoo_Pendulum-v1_recheck.md").read_text()
    # header, the best trial, base, and hfql.yml's section
    assert "| base | - |" in report and "| shipped | - |" in report and report.count("\n| ") == 4
    rechecked = yaml.safe_load((tmp_path / "zoo_Pendulum-v1_rechecked.yml").read_text())
    candidate = rechecked["Pendulum-v1"]
    assert candidate["policy"] == "FuzzyPolicy" and "n_timesteps" in candidate
    import zoo_tuning  # pyproject's pythonpath holds benchmarks/

    acrobot = zoo_tuning.parse_args(["--env", "Acrobot-v1", "--env-wrapper", wrapper])
    assert zoo_tuning.base_section(acrobot) == {
        "policy": "FuzzyPolicy",
        "n_timesteps": 100_000,
        "env_wrapper": wrapper,
    }
    pendulum = zoo_tuning.parse_args(["--env", "Pendulum-v1", "--env-wrapper", "none"])
    assert "env_wrapper" not in zoo_tuning.base_section(pendulum)


def test_zoo_tuning_levers_flag(capsys):
    import zoo_tuning  # pyproject's pythonpath holds benchmarks/

    args = zoo_tuning.parse_args(["--env", "Pendulum-v1", "--levers", "replay,action_centres"])
    assert args.levers == "replay,action_centres"
    for levers, message in [
        ("action_centres", "action_centres is for Box actions"),
        ("replay,tiles", "SB3_HFQL_ZOO_LEVERS must name some of"),
    ]:
        with pytest.raises(SystemExit):
            zoo_tuning.parse_args(["--env", "CartPole-v1", "--levers", levers])
        assert message in capsys.readouterr().err


def test_classic_control_quick(tmp_path):
    """Every task and configuration of classic_control.py at tiny budgets (the CI smoke of issue 11)."""
    result = run_script(
        "classic_control.py",
        "--quick",
        "--workers",
        "1",
        "--seeds",
        "1",
        "--out-dir",
        str(tmp_path),
        timeout=900,
    )
    assert result.returncode == 0, result.stderr[-3000:]
    report = (tmp_path / "classic_control_quick.md").read_text()
    for env_id in ("CartPole-v1", "Acrobot-v1", "MountainCar-v0", "Pendulum-v1", "LunarLander-v3"):
        assert env_id in report
    runs = json.loads((tmp_path / "classic_control_quick.json").read_text())["runs"]
    assert {run["config"] for run in runs} >= {"default", "baseline"}
    assert all(np.isfinite(run["final_return"]) for run in runs)


def test_defaults_sweep_quick(tmp_path):
    result = run_script(
        "defaults_sweep.py",
        "--quick",
        "--workers",
        "1",
        "--seeds",
        "1",
        "--envs",
        "CartPole,Pendulum",
        "--candidates",
        "current;uniform",
        "--out-dir",
        str(tmp_path),
    )
    assert result.returncode == 0, result.stderr[-3000:]
    report = (tmp_path / "defaults_sweep_quick.md").read_text()
    assert "| current |" in report and "| uniform |" in report
    rows = json.loads((tmp_path / "defaults_sweep_quick.json").read_text())["rows"]
    for row in rows:  # the rules each run ended with, and their median in the table's cell
        assert len(row["rules"]) == len(row["finals"]) == 1 and row["rules"][0] > 0
        assert f"{row['rules'][0]:,} rules)" in report


def test_episode_ends_quick(tmp_path, capsys):
    """How CartPole's greedy episodes end: every early end named by the bound that ended it."""
    result = run_script("episode_ends.py", "--quick", "--config", "tuned,default", "--out-dir", str(tmp_path))
    assert result.returncode == 0, result.stderr[-3000:]
    report = (tmp_path / "episode_ends_quick.md").read_text()
    assert "| config | seed | mean return | early ends | by the cart | by the pole |" in report
    runs = json.loads((tmp_path / "episode_ends_quick.json").read_text())["rows"]
    assert {r["config"] for r in runs} == {"tuned", "default"}
    for run in runs:
        assert (
            len(run["returns"]) == 2
            and run["n_rules"] > 0
            and run["cart_range"] == pytest.approx([-4.8, 4.8])
        )
        assert all(end["cause"] in ("cart", "pole") and 0 < end["step"] < 200 for end in run["ends"])
        early = sum(r < 200 for r in run["returns"])  # the smoke's episodes end at 200 steps
        assert len(run["ends"]) == early
    import episode_ends  # pyproject's pythonpath holds benchmarks/

    with pytest.raises(SystemExit):
        episode_ends.main(["--config", "best"])
    assert "unknown config(s) ['best']; choose from ['tuned', 'default']" in capsys.readouterr().err


def test_q_init_transfer_quick(tmp_path, capsys):
    """q_init's rule against the old 100 on RobotNav and LaneKeeping, at tiny budgets."""
    pytest.importorskip("highway_env")
    result = run_script("q_init_transfer.py", "--quick", "--workers", "1", "--out-dir", str(tmp_path))
    assert result.returncode == 0, result.stderr[-3000:]
    report = (tmp_path / "q_init_transfer_quick.md").read_text()
    assert "| sb3_hfql/RobotNav-v0 | the rule: 0 |" in report
    assert "| sb3_hfql/RobotNav-v0 | q_init 100 (before) |" in report
    raw = json.loads((tmp_path / "q_init_transfer_quick.json").read_text())["rows"]
    assert (
        raw["resolved_q_init"]["RobotNav"] == [0.0] and 0.0 < raw["resolved_q_init"]["LaneKeeping"][0] < 100.0
    )
    assert raw["finite"] and {r["config"] for r in raw["runs"]} == {
        "the rule (default)",
        "q_init 100 (before)",
    }
    import q_init_transfer  # pyproject's pythonpath holds benchmarks/

    with pytest.raises(SystemExit):
        q_init_transfer.main(["--tasks", "Nope"])
    assert "unknown task(s) ['Nope']; choose from ['RobotNav', 'LaneKeeping']" in capsys.readouterr().err


def test_lane_keeping_holdout_quick():
    pytest.importorskip("highway_env")
    result = run_script("lane_keeping_holdout.py", "--quick")
    assert result.returncode == 0, result.stderr[-3000:]
    assert "| seed | mean return | min episode return | early failures |" in result.stderr
    assert "Early failures: **" in result.stderr and "Worst seed: " in result.stderr


def test_lane_keeping_holdout_refuses_bad_counts():
    result = run_script("lane_keeping_holdout.py", "--episodes", "0", timeout=120)
    assert result.returncode == 2 and "--episodes and --early-step must be at least 1" in result.stderr


def test_coarse_start_quick():
    result = run_script("coarse_start.py", "--quick")
    assert result.returncode == 0, result.stderr[-3000:]
    assert "| row | settings over the base | steps | reached the goal (of 20), per seed |" in result.stderr
    bad = run_script("coarse_start.py", "--only", "no such row", timeout=120)
    assert bad.returncode == 2 and "unknown row(s) ['no such row']" in bad.stderr


def test_the_hierarchical_example_grows_from_2_x_2_and_reaches_the_goal():
    """examples/hierarchical_rule_base.py: issue 18's goal, >= 18 of 20 starts from a coarse start."""
    import re

    result = run_python(str(ROOT / "examples" / "hierarchical_rule_base.py"))
    assert result.returncode == 0, result.stderr[-3000:]
    assert "4 rules before training (budget 100)" in result.stdout
    reached = int(re.search(r"reached the goal from (\d+) of 20 starts", result.stdout).group(1))
    assert reached >= 18, result.stdout
