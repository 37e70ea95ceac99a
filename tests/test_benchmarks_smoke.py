"""A fast smoke of benchmarks/harness.py and vs_baselines.py: the helpers, and --quick end to end.

pytest finds the benchmark modules through ``pythonpath = ["benchmarks"]`` in pyproject.toml.
"""

from __future__ import annotations

import json
import math
import os
import socket
import subprocess
import sys

import gymnasium as gym
import harness
import numpy as np
import pytest
import vs_baselines

import sb3_hfql  # noqa: F401  (registers the sb3_hfql/ env ids)
from sb3_hfql.hyperparams import tuned_hyperparameters


def test_discretised_action_lists_every_combination():
    env = harness.DiscretisedAction(gym.make("sb3_hfql/RobotNav-v0"), bins=3)
    assert env.action_space.n == 9
    assert set(map(tuple, env.table.tolist())) == {(a, b) for a in (-1, 0, 1) for b in (-1, 0, 1)}
    env.reset(seed=0)
    env.step(4)  # (0, 0)
    with pytest.raises(ValueError, match="1-D Box"):
        harness.DiscretisedAction(gym.make("MountainCar-v0"))


def test_statistics():
    mean, half = harness.interval95([1.0, 2.0, 3.0])
    assert mean == 2.0 and half == pytest.approx(4.303 / math.sqrt(3), rel=1e-3)
    assert harness.median_or_none([10, None, 30]) == 30
    assert harness.median_or_none([10, None, None]) is None
    assert harness.median_or_none([10, 20]) == 15


def test_evaluate_uses_held_out_seeds_through_evaluate_policy(monkeypatch):
    task = vs_baselines.quick_task(vs_baselines.TASKS["PaperMountainCar"])

    class Push:  # always full throttle: a predict() with SB3's signature, on the VecEnv's batch
        def predict(self, obs, state=None, episode_start=None, deterministic=True):
            assert obs.ndim == 2 and deterministic
            return np.ones((len(obs), 1), dtype=np.float32), None

    calls = []
    real = harness.evaluate_policy
    monkeypatch.setattr(harness, "evaluate_policy", lambda *a, **k: calls.append(1) or real(*a, **k))
    envs = [harness.make_env(task, "hfql", evaluation=True) for _ in range(3)]
    first = harness.evaluate(Push(), envs)
    again = harness.evaluate(Push(), envs)
    assert first == again  # the same held-out starts every time
    assert len(calls) == 2 and len(first[2]) == 3  # SB3's evaluate_policy, one episode per env
    starts = [env.reset(seed=harness.EVAL_SEED_BASE + k)[0] for k, env in enumerate(envs)]
    assert len({tuple(start) for start in starts}) == 3  # each env its own held-out seed
    assert envs[0].spec.max_episode_steps == task.eval_max_steps


def test_quick_run_writes_table_json_and_plots(tmp_path):
    out = vs_baselines.main(
        ["--quick", "--tasks", "MountainCarContinuous,RobotNav", "--workers", "1", "--out-dir", str(tmp_path)]
    )
    assert {r["algo"] for r in out["results"]} == {"hfql", "dqn", "sac"}
    assert len(out["results"]) == 2 * 3 * 2  # tasks x algorithms x seeds
    data = json.loads((tmp_path / "vs_baselines_quick.json").read_text())
    assert data["summary"]["RobotNav"]["hfql"]["parameters"] > 0
    for run in out["results"]:
        if run["task"] == "RobotNav" and run["algo"] == "hfql":  # 3 x 3 candidate (speed, turn) actions
            assert run["parameters"] == run["n_rules"] * 9
    table = (tmp_path / "vs_baselines_quick.md").read_text()
    assert "| RobotNav (success >= 90%) | HFQL |" in table and "## Goals" in table
    for name in ("MountainCarContinuous", "RobotNav"):
        assert (tmp_path / f"vs_baselines_quick_{name}.png").stat().st_size > 0


def test_worker_processes(tmp_path):
    out = vs_baselines.main(
        ["--quick", "--tasks", "MountainCar", "--algos", "hfql", "--workers", "2", "--out-dir", str(tmp_path)]
    )
    assert sorted(r["seed"] for r in out["results"]) == [0, 1]


def test_ray_backend_missing_is_a_clear_error(monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray raises ImportError
    with pytest.raises(SystemExit, match="pip install 'sb3-hfql\\[ray\\]'"):
        harness.run_jobs(vs_baselines.run_job, [("MountainCar", "hfql", 0, True)], 1, "ray", None)


def _free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def test_ray_backend_on_a_local_cluster(tmp_path):
    """--backend ray --ray-address on a real (one-node) Ray cluster gives the process backend's numbers."""
    pytest.importorskip("ray")
    ray_cli = os.path.join(os.path.dirname(sys.executable), "ray")
    env = dict(os.environ, RAY_AUTH_MODE="disabled", RAY_USAGE_STATS_ENABLED="0")
    port = _free_port()
    head = [ray_cli, "start", "--head", f"--port={port}", "--num-cpus=2", "--include-dashboard=false"]
    subprocess.run([*head, "--disable-usage-stats"], env=env, check=True, capture_output=True, timeout=180)
    script = os.path.join(os.path.dirname(vs_baselines.__file__), "vs_baselines.py")
    common = ["--quick", "--tasks", "PaperMountainCar", "--algos", "hfql"]
    try:
        done = subprocess.run(
            [sys.executable, script, *common, "--backend", "ray", "--ray-address", f"127.0.0.1:{port}"]
            + ["--out-dir", str(tmp_path / "ray")],
            env=env,
            capture_output=True,
            text=True,
            timeout=600,
        )
    finally:
        subprocess.run([ray_cli, "stop", "--force"], env=env, capture_output=True, timeout=120)
    assert done.returncode == 0, done.stderr[-3000:]
    assert "Connected to Ray cluster" in done.stderr
    on_ray = json.loads((tmp_path / "ray" / "vs_baselines_quick.json").read_text())
    assert on_ray["meta"]["workers"] == f"ray (127.0.0.1:{port})"
    local = vs_baselines.main([*common, "--workers", "1", "--out-dir", str(tmp_path / "local")])

    def learned(runs):
        return sorted((r["seed"], r["final_returns"], [p["ret"] for p in r["curve"]]) for r in runs)

    assert learned(on_ray["runs"]) == learned(local["results"])


def test_merge_reruns_only_the_chosen_cells(tmp_path):
    out = str(tmp_path)
    with pytest.raises(SystemExit, match="--merge needs an earlier run to merge into"):
        vs_baselines.main(
            ["--quick", "--tasks", "MountainCar", "--algos", "hfql", "--merge", "--out-dir", out]
        )
    vs_baselines.main(
        ["--quick", "--tasks", "MountainCar,PaperMountainCar", "--algos", "hfql", "--out-dir", out]
    )
    first = json.loads((tmp_path / "vs_baselines_quick.json").read_text())
    vs_baselines.main(
        [
            "--quick",
            "--tasks",
            "PaperMountainCar",
            "--algos",
            "hfql",
            "--workers",
            "1",
            "--merge",
            "--out-dir",
            out,
        ]
    )
    merged = json.loads((tmp_path / "vs_baselines_quick.json").read_text())
    assert sorted(merged["tasks"]) == ["MountainCar", "PaperMountainCar"]
    assert len(merged["runs"]) == len(first["runs"]) == 4
    kept = [r for r in merged["runs"] if r["task"] == "MountainCar"]
    assert kept == [r for r in first["runs"] if r["task"] == "MountainCar"]
    (rerun,) = merged["meta"]["reruns"]
    assert rerun["cells"] == ["PaperMountainCar hfql"] and "--merge" in rerun["command"]
    assert merged["meta"]["command"] == first["meta"]["command"]
    assert (
        "Then rerun with `python benchmarks/vs_baselines.py --quick --tasks PaperMountainCar"
        in (tmp_path / "vs_baselines_quick.md").read_text()
    )


def test_classic_control_merges_runs_by_task_configuration_and_seed():
    import classic_control

    def run(task, config, seed, value):
        return dict(task=task, config=config, seed=seed, final_return=value)

    stored = [run("MountainCar", "baseline", s, 0.0) for s in (100, 101)] + [
        run("CartPole", "default", 100, 1.0)
    ]
    more_seeds = [run("MountainCar", "baseline", s, 2.0) for s in (101, 102)]
    merged = classic_control.with_runs_replaced(stored, more_seeds)
    assert sorted((r["task"], r["seed"], r["final_return"]) for r in merged) == [
        ("CartPole", 100, 1.0),
        ("MountainCar", 100, 0.0),
        ("MountainCar", 101, 2.0),  # the rerun replaced it
        ("MountainCar", 102, 2.0),  # a seed added to the cell
    ]
    assert classic_control.cells_of(more_seeds) == ["MountainCar baseline (seeds 101, 102)"]


def test_tabular_quick_run_writes_table_and_json(tmp_path):
    import tabular

    out = tabular.main(["--quick", "--out", str(tmp_path)])
    assert set(out["tasks"]) == set(tabular.TASKS)
    data = json.loads((tmp_path / "tabular_quick.json").read_text())
    for entry in data["tasks"].values():
        assert set(entry["learners"]) == set(tabular.LEARNERS)
        assert len(entry["runs"]) == len(tabular.LEARNERS)  # one seed in --quick
        assert all(run["wall_s"] > 0 and math.isfinite(run["return"]) for run in entry["runs"])
    table = (tmp_path / "tabular_quick.md").read_text()
    assert "| Taxi-v4 | 300 | HFQL QL, 1 env |" in table and "python benchmarks/tabular.py --quick" in table


def test_tabular_defaults_quick_report_adds_the_defaults_row_and_refuses_unknown_candidates(tmp_path):
    import tabular_defaults

    record = tabular_defaults.main(
        [
            "--quick",
            "--phase",
            "report",
            "--candidates",
            "q100 (0.2's default)",
            "--workers",
            "1",
            "--out-dir",
            str(tmp_path),
        ]
    )
    assert record["candidates"] == ["q100 (0.2's default)", "defaults"] and record["seeds"] == [100]
    assert {(run["candidate"], run["q_init"]) for run in record["runs"]} == {
        ("q100 (0.2's default)", 100.0),
        ("defaults", 1.0),  # what HFQL(env) builds over a tabular space
    }
    table = (tmp_path / "tabular_defaults_report_quick.md").read_text()
    assert "| defaults |" in table and "env seeds 10000+" in table
    with pytest.raises(SystemExit):
        tabular_defaults.main(["--quick", "--candidates", "q2", "--out-dir", str(tmp_path)])


def test_tabular_reference_is_q_learning():
    """The numpy reference learns the deterministic 4x4 FrozenLake (a check on the baseline itself)."""
    import tabular

    task = tabular.Task("FrozenLake-v1", 5_000, {"is_slippery": False}, alpha=0.5, gamma=0.95, q_init=1.0)
    task = tabular.Task(**{**tabular.asdict(task), "eps_initial": 0.1, "eps_final": 0.1})
    q = tabular.reference_q_learning(task, 0, task.steps)
    assert tabular.evaluate(task, lambda s: int(np.argmax(q[s])), 3) == 1.0


def _cell(per_seed):
    mean, half = harness.interval95(per_seed)
    return dict(
        final_mean=mean, final_ci95=half, per_seed=list(per_seed), seeds=[100, 101], worst=min(per_seed)
    )


def _without_section(monkeypatch, env_id: str) -> None:
    """The packaged hfql.yml as if it shipped no section for ``env_id`` (today every task has one)."""
    import classic_control
    import tasks

    def lookup(name, *args, **kwargs):
        if name == env_id:
            raise KeyError(name)
        return tuned_hyperparameters(name, *args, **kwargs)

    monkeypatch.setattr(classic_control, "tuned_hyperparameters", lookup)
    monkeypatch.setattr(tasks, "tuned_hyperparameters", lookup)


def test_the_shipping_rule_flags_a_shipped_section_that_loses(monkeypatch):
    import classic_control

    loses = {"tuned": _cell([1.0, 2.0]), "default": _cell([3.0, 4.0])}
    verdict = classic_control.shipping_verdict("MountainCar", loses)  # MountainCar-v0 ships a section
    assert verdict["broken"] and verdict["short"] == "no: -2.0 (shipped)"
    beats = {"tuned": _cell([5.0, 6.0]), "default": _cell([3.0, 4.0])}
    assert not classic_control.shipping_verdict("MountainCar", beats)["broken"]
    tie = {"tuned": _cell([3.0, 4.0]), "default": _cell([3.0, 4.0])}
    assert classic_control.shipping_verdict("MountainCar", tie)["short"].startswith("tie")
    _without_section(monkeypatch, "CartPole-v1")
    assert not classic_control.shipping_verdict("CartPole", loses)["broken"]  # a task that ships none
    assert classic_control.shipping_verdict("CartPole", {"default": _cell([1.0, 2.0])}) is None


def test_every_shipped_section_beats_the_defaults_on_the_reporting_seeds():
    """The committed classic_control.json against the packaged hfql.yml: no shipped section loses."""
    import classic_control

    stored = json.loads((classic_control.OUT_DIR / "classic_control.json").read_text())
    for name, cells in stored["summary"].items():
        if not classic_control.ships(name):
            continue
        assert "tuned" in cells and "default" in cells, f"{name}'s shipped section was never measured"
        assert cells["tuned"]["seeds"] == [100, 101, 102, 103, 104]
        verdict = classic_control.shipping_verdict(name, cells)
        assert not verdict["broken"], verdict["text"]
    assert classic_control.ships("CartPole") and classic_control.ships("Acrobot")


def test_a_task_without_a_shipped_section_runs_its_rejected_one(monkeypatch):
    import classic_control

    _without_section(monkeypatch, "CartPole-v1")
    assert not classic_control.ships("CartPole")
    rejected = classic_control.tuned_section("CartPole-v1")  # not_shipped.yml's, which lost in 2026-12
    assert rejected is not None and rejected["expansion_policy"] == "variance" and "max_rules" in rejected
    assert classic_control.tuned_label("CartPole") == "tuned, not shipped"


def test_a_candidate_file_comes_before_the_packaged_sections(tmp_path, monkeypatch):
    import classic_control

    candidate = tmp_path / "best.yml"
    candidate.write_text("CartPole-v1:\n  n_timesteps: 1000\n  policy: FuzzyPolicy\n  grid: 4\n")
    monkeypatch.setenv(classic_control.TUNED_FILE_VARIABLE, str(candidate))
    assert classic_control.tuned_section("CartPole-v1")["grid"] == 4
    _, budgets, settings = classic_control.task_for("CartPole", quick=False)
    assert budgets["tuned"] == 1000 and settings["tuned"] == {"grid": 4}
    packaged = tuned_hyperparameters("MountainCar-v0", with_run_keys=True)
    assert classic_control.tuned_section("MountainCar-v0") == packaged  # not in the file: hfql.yml's
    assert classic_control.ships("CartPole")  # hfql.yml's section, which the candidate replaces here
    loses = {"tuned": _cell([1.0, 2.0]), "default": _cell([3.0, 4.0])}
    verdict = classic_control.shipping_verdict("CartPole", loses)
    assert not verdict["broken"] and verdict["short"] == "no: -2.0 (candidate: would not ship)"
    assert classic_control.tuned_label("CartPole") == "tuned, candidate"
    assert classic_control.tuned_label("MountainCar") == "tuned"  # hfql.yml's, the file has none
    both = tmp_path / "mc.yml"  # a candidate for a task hfql.yml ships a section for
    both.write_text("MountainCar-v0:\n  n_timesteps: 1000\n  policy: FuzzyPolicy\n  grid: 16\n")
    monkeypatch.setenv(classic_control.TUNED_FILE_VARIABLE, str(both))
    verdict = classic_control.shipping_verdict("MountainCar", loses)
    assert not verdict["broken"] and verdict["text"].endswith("candidate: would not ship")
    beats = {"tuned": _cell([5.0, 6.0]), "default": _cell([3.0, 4.0])}
    assert (
        classic_control.shipping_verdict("MountainCar", beats)["short"] == "yes: +2.0 (candidate: would ship)"
    )
    with pytest.raises(SystemExit, match="--tuned-file .*: no such file"):
        classic_control.main(["--tuned-file", str(tmp_path / "none.yml")])


def test_no_script_imports_another_and_importing_reads_no_yaml():
    """The scripts share benchmarks/harness.py, tasks.py and paper_protocol.py only, and importing
    any of them reads no hyperparameter file (the zoo's settings are read when a run needs them)."""
    import ast
    import subprocess
    import sys
    from pathlib import Path

    folder = Path(__file__).resolve().parent.parent / "benchmarks"
    shared = {"harness", "tasks", "paper_protocol"}
    scripts = sorted(path.stem for path in folder.glob("*.py") if path.stem not in shared)
    for name in scripts:
        tree = ast.parse((folder / f"{name}.py").read_text())
        imported = {
            node.module for node in ast.walk(tree) if isinstance(node, ast.ImportFrom) and node.module
        }
        imported |= {
            alias.name for node in ast.walk(tree) if isinstance(node, ast.Import) for alias in node.names
        }
        assert not imported & set(scripts), (
            f"{name}.py imports the script(s) {sorted(imported & set(scripts))}"
        )
    code = (
        "import sys, yaml\n"
        "reads = []\n"
        "for name in ('safe_load', 'load'):\n"
        "    real = getattr(yaml, name)\n"
        "    setattr(yaml, name, lambda *a, _real=real, **k: reads.append(1) or _real(*a, **k))\n"
        f"sys.path.insert(0, {str(folder)!r})\n"
        f"for name in {scripts + sorted(shared)!r}:\n"
        "    __import__(name)\n"
        "assert not reads, f'{len(reads)} YAML reads at import time'\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True, timeout=300)


def test_paper_table1_start_grid_changes_only_the_hierarchical_rows():
    import paper_table1

    grown = paper_table1.start_grid(dict(paper_table1.RULE_BASES[("HFQL", 25)]), 2)
    assert grown["grid"] == 2 and grown["max_rules"] == 25
    assert paper_table1.start_grid(dict(paper_table1.RULE_BASES[("QL", 25)]), 2)["grid"] == 5
    assert (
        paper_table1.start_grid(dict(paper_table1.RULE_BASES[("HQL", 100)]), None)["grid"]
        == (paper_table1.START_GRID[("HQL", 100)])
    )


def test_growth_tuning_coarse_rows_grow_from_two_sets_and_are_judged_against_their_uniform_grid(tmp_path):
    import growth_tuning

    budget, kwargs = growth_tuning.CONFIGS["coarse HFQL 100 default"]
    assert budget == 100 and kwargs["grid"] == 2 and kwargs["max_rules"] == 100
    assert not set(kwargs) & set(growth_tuning.COARSE_START["i10"])  # "default": HFQL's own growth
    assert growth_tuning.CONFIGS["coarse HQL 25 i10"][1]["split_interval"] == 10
    row = {"steps": 1.0, "steps_ci": 0.0, "completed_ci": 0.0, "positive_ci": 0.0, "rules": 25.0}
    rows = [
        dict(row, row="QL 25", completed=90.0, positive=70.0, env_steps_per_second=1e6),
        dict(row, row="coarse HQL 25 i5", completed=91.0, positive=70.0, env_steps_per_second=1e6),
        dict(row, row="coarse HQL 25 i10", completed=95.0, positive=69.5, env_steps_per_second=1e6),
        dict(row, row="coarse HFQL 25 i5", completed=99.0, positive=99.0, env_steps_per_second=1e6),
    ]
    lines = growth_tuning.claim_lines(rows)
    assert any(
        "coarse HQL 25 i5 against QL 25: reached +1.0, reward > 0 +0.0" in line and "beats" in line
        for line in lines
    )
    assert any("coarse HQL 25 i10" in line and line.endswith("not met") for line in lines)
    assert not any("HFQL 25" in line for line in lines)  # its reference row (FQL 25) was not run
    assert growth_tuning.claim_lines(rows[:1]) == []


def test_levers_quick_tunes_then_reports_and_keeps_the_other_levers(tmp_path):
    import levers

    common = ["--quick", "--envs", "MountainCarContinuous", "--workers", "1", "--out-dir", str(tmp_path)]
    levers.main([*common, "--levers", "step_size_decay"])
    levers.main([*common, "--levers", "action_centres"])  # merges with the step-size runs
    tuning = json.loads((tmp_path / "levers_tuning_quick.json").read_text())["rows"]
    assert set(tuning["choices"]) == {"step_size_decay", "action_centres"}
    assert {run["seed"] for run in tuning["runs"]} == set(levers.TUNE_SEEDS[:2])  # tuning seeds only
    report = json.loads((tmp_path / "levers_quick.json").read_text())["rows"]
    assert {run["seed"] for run in report["runs"]} <= set(levers.REPORT_SEEDS)
    assert all(run["phase"] == "report" for run in report["runs"])
    table = (tmp_path / "levers_quick.md").read_text()
    assert "| shipped settings | - |" in table and "python benchmarks/levers.py --quick" in table
    for lever, choice in tuning["choices"].items():
        chosen_is_off = repr(choice["chosen"]) == repr(choice["off"])
        assert (f"| {lever} | off (chosen" in table) == chosen_is_off


def test_levers_apply_where_they_mean_something():
    import levers

    assert levers.applies("angle_inputs", "Acrobot") and not levers.applies("angle_inputs", "Pendulum")
    assert levers.applies("action_centres", "Pendulum") and not levers.applies("action_centres", "CartPole")
    assert all(levers.applies("replay", name) for name in levers.TARGETS)


def test_levers_refuses_unknown_names(tmp_path):
    import levers

    with pytest.raises(SystemExit):
        levers.main(["--quick", "--levers", "warp_drive", "--out-dir", str(tmp_path)])
    with pytest.raises(SystemExit):
        levers.main(["--quick", "--envs", "Pong", "--out-dir", str(tmp_path)])


def test_external_tasks_quick_writes_table_and_json(tmp_path):
    import external_tasks

    external_tasks.main(
        ["--quick", "--tasks", "InvertedPendulum", "--workers", "1", "--out-dir", str(tmp_path)]
    )
    data = json.loads((tmp_path / "external_tasks_quick.json").read_text())
    assert {(run["algo"], run["seed"]) for run in data["rows"]["runs"]} == {("hfql", 100), ("sac", 100)}
    table = (tmp_path / "external_tasks_quick.md").read_text()
    assert "| InvertedPendulum-v5 | HFQL (defaults) | 600 |" in table
    assert "chosen on 2026-12-18" in table


def test_external_tasks_known_ranges_are_the_tasks_own_and_reach_hfql(tmp_path, monkeypatch):
    import external_tasks

    inf = float("inf")
    assert external_tasks.known_ranges("InvertedPendulum") == ([-1.0, -0.2, -inf, -inf], [1.0, 0.2, inf, inf])
    low, high = external_tasks.known_ranges("InvertedDoublePendulum")
    assert low[:5] == [-1.0] * 5 and high[:5] == [1.0] * 5 and set(low[5:]) == {-inf}
    external_tasks.main(
        ["--quick", "--tasks", "InvertedPendulum", "--algos", "hfql", "--known-ranges", "--workers", "1"]
        + ["--hfql-section", "CartPole-v1", "--out-dir", str(tmp_path)]
    )
    table = (tmp_path / "external_tasks_known_ranges_cartpole_section_quick.md").read_text()
    assert "| InvertedPendulum-v5 | HFQL (CartPole-v1's section, the known ranges) | 600 |" in table
    assert "no SAC row" in table and "([-1.0, -0.2, -inf, -inf], [1.0, 0.2, inf, inf])" in table
    given: dict = {}  # what HFQL and SAC are built with, and the env seeds they are scored on
    monkeypatch.setattr(
        external_tasks,
        "run",
        lambda task, algo, seed, hyperparams, clock, eval_seed_base: given.update(
            {algo: hyperparams, "eval": eval_seed_base}
        ),
    )
    external_tasks.run_job(("InvertedPendulum", "hfql", 100, True, True, None))
    external_tasks.run_job(("InvertedPendulum", "sac", 100, True, True, "CartPole-v1"))
    assert given["hfql"]["observation_bounds"] == external_tasks.known_ranges("InvertedPendulum")
    assert "observation_bounds" not in given["sac"] and "expansion_policy" not in given["sac"]
    assert given["eval"] == 1000  # a reporting seed: the held-out env seeds
    external_tasks.run_job(("InvertedPendulum", "hfql", 4, True, False, "CartPole-v1"))
    assert "observation_bounds" not in given["hfql"]  # without --known-ranges: the measured box
    assert given["hfql"] == tuned_hyperparameters("CartPole-v1")  # CartPole's section, nothing else
    assert given["eval"] == 500  # a tuning seed: the tuning env seeds
    for bad in (["--seed-offset", "98"], ["--seed-offset", "-1"], ["--hfql-section", "Pong-v5"]):
        with pytest.raises(SystemExit):  # five seeds on one side of 100; a section hfql.yml has
            external_tasks.main(["--quick", *bad, "--out-dir", str(tmp_path)])
    assert external_tasks.training_seeds(105, False) == (105, 106, 107, 108, 109)
    assert external_tasks.training_seeds(0, True) == (0,)


def test_defaults_sweep_seed_lists_refuse_reporting_seeds():
    import argparse

    import defaults_sweep

    assert defaults_sweep.seed_list("0-4,10-14") == [0, 1, 2, 3, 4, 10, 11, 12, 13, 14]
    assert defaults_sweep.seed_list("3") == [3]
    assert defaults_sweep.seed_text([0, 1, 2, 3, 4, 10, 11, 12, 13, 14]) == "0-4, 10-14"
    assert defaults_sweep.seed_text([0, 2]) == "0, 2"
    for text, match in (
        ("0-4,100-104", "names a reporting seed"),
        ("0-4,3", "a seed twice"),
        ("five", "not a seed list"),
        ("4-2", "names no seed"),
    ):
        with pytest.raises(argparse.ArgumentTypeError, match=match):
            defaults_sweep.seed_list(text)


def test_a_section_s_neighbours_train_at_the_section_s_budget():
    import defaults_sweep

    section = tuned_hyperparameters("LunarLander-v3", with_run_keys=True)
    neighbour = defaults_sweep.candidate("ll gamma 0.99", n_dims=8)
    arguments, budget = defaults_sweep.split_budget(neighbour, zoo_budget=100_000, quick=False)
    assert budget == int(section["n_timesteps"]) != 100_000  # LunarLander's section trains 300k steps
    assert "n_timesteps" not in arguments and arguments["gamma"] == 0.99
    assert arguments == {**tuned_hyperparameters("LunarLander-v3"), "gamma": 0.99}
    assert defaults_sweep.split_budget(neighbour, zoo_budget=300, quick=True)[1] == 300  # the smoke's
    assert defaults_sweep.split_budget(defaults_sweep.candidate("current", 8), 100_000, False) == (
        {},
        100_000,
    )


def test_a_neighbour_is_named_by_the_setting_it_changes():
    import defaults_sweep

    assert defaults_sweep.neighbour_change("gamma 0.98", {}) == {"gamma": 0.98}
    assert defaults_sweep.neighbour_change("eps end 0.01", {}) == {"exploration_final_eps": 0.01}
    assert defaults_sweep.neighbour_change("600 rules", {}) == {"max_rules": 600}
    assert defaults_sweep.neighbour_change("crisp", {}) == {"membership": "crisp"}
    assert defaults_sweep.neighbour_change("150000 steps", {}) == {"n_timesteps": 150_000}
    assert defaults_sweep.neighbour_change("4 splits", {}) == {"splits_per_episode": 4}
    assert defaults_sweep.neighbour_change("step splits", {}) == {"split_timing": "step"}
    assert defaults_sweep.neighbour_change("action dims", {}) == {"split_dims": "action"}
    rail = defaults_sweep.neighbour_change("rail bounds", {})["observation_bounds"]
    assert rail[0][0] == -2.4 and rail[1][2] == 0.2095 and math.isinf(rail[1][1])
    budget = defaults_sweep.candidate("ac 150000 steps", n_dims=6)  # a budget neighbour trains that long
    assert defaults_sweep.split_budget(budget, zoo_budget=100_000, quick=False) == (
        tuned_hyperparameters("Acrobot-v1"),
        150_000,
    )
    # replays add a buffer only to a section without one
    assert defaults_sweep.neighbour_change("2 replays", {}) == {"replay_steps": 2, "replay_buffer_size": 1000}
    assert defaults_sweep.neighbour_change("8 replays", {"replay_buffer_size": 500}) == {"replay_steps": 8}
    with pytest.raises(SystemExit, match="unknown change 'beta 3'.*'<setting> <value>'"):
        defaults_sweep.neighbour_change("beta 3", {})
    # a step size falling linearly over training, from the first value (progress 1) to the second
    schedule = defaults_sweep.neighbour_change("alpha 0.6 to 0.05", {})["learning_rate"]
    assert (schedule(1.0), schedule(0.0), repr(schedule)) == (0.6, 0.05, "linear 0.6 -> 0.05")
    for bad in ("alpha x to 0", "gamma high", "many rules", "many splits", "alpha 0.6 to"):
        with pytest.raises(SystemExit, match=f"unknown change '{bad}'.*'alpha <start> to <end>'"):
            defaults_sweep.neighbour_change(bad, {})
    # the defaults' neighbours: "current" and one change, at the zoo's budget unless the change is one
    assert defaults_sweep.candidate("current gamma 0.91", n_dims=2) == {"gamma": 0.91}
    assert defaults_sweep.candidate("current 4 replays", n_dims=2) == {
        "replay_steps": 4,
        "replay_buffer_size": 1000,
    }
    assert defaults_sweep.candidate("current gamma 0.91, alpha 0.25", n_dims=2) == {
        "gamma": 0.91,
        "learning_rate": 0.25,
    }
    with pytest.raises(SystemExit, match="unknown change 'beta 3'"):
        defaults_sweep.candidate("current beta 3", n_dims=2)
    assert defaults_sweep.candidate("pd gamma 0.99", n_dims=2) == {
        **defaults_sweep.candidate("pd section", n_dims=2),
        "gamma": 0.99,
    }
    with pytest.raises(SystemExit, match=r"unknown candidate 'nonsense'.*\['current', 'pd'.* and a change"):
        defaults_sweep.candidate("nonsense", n_dims=2)


def test_the_scripts_refuse_unknown_names_in_their_comma_lists(capsys):
    """harness.chosen_names: blanks dropped, and an unknown name stops the script (exit 2) naming it
    and the choices; levers.py and external_tasks.py take their lists through it."""
    import argparse

    import external_tasks
    import harness
    import levers

    parser = argparse.ArgumentParser()
    assert harness.chosen_names(parser, " a, ,b", ("a", "b"), "task") == ["a", "b"]
    with pytest.raises(SystemExit) as stop:
        harness.chosen_names(parser, "a,c", ("a", "b"), "task")
    assert stop.value.code == 2 and "unknown task(s) ['c']; choose from ['a', 'b']" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        external_tasks.main(["--algos", "hfql,dqn"])
    assert "unknown algorithm(s) ['dqn']; choose from ['hfql', 'sac']" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        levers.main(["--levers", "replay,nope"])
    assert "unknown lever(s) ['nope']; choose from" in capsys.readouterr().err


def test_command_line_quotes_what_the_shell_would_split(tmp_path):
    command = harness.command_line(
        "defaults_sweep.py", ["--candidates", "cp section;cp 2 splits", "--seeds", "5"]
    )
    assert command == "python benchmarks/defaults_sweep.py --candidates 'cp section;cp 2 splits' --seeds 5"
    report = tmp_path / "new.md"
    report.write_text(f"# A sweep\n\nCommand: `{command}` (1.0 min). Tuning seeds 0-4.\n")
    assert harness.recorded_command(report) == command  # a quoted report reads back as it is
    old = tmp_path / "old.md"  # written before command_line quoted: a value's words unquoted
    old.write_text(
        "Command: `python benchmarks/defaults_sweep.py --candidates cp section;cp 2 splits --seeds 5`\n"
    )
    assert harness.recorded_command(old) == command
    (tmp_path / "none.md").write_text("# no command here\n")
    with pytest.raises(ValueError, match="none.md names no command"):
        harness.recorded_command(tmp_path / "none.md")


def test_list_runs_gives_every_sweep_its_command_ready_for_the_shell(tmp_path, capsys):
    """Each committed report's listed command parses back to the arguments its JSON recorded."""
    import shlex

    import defaults_sweep

    results = harness.REPOSITORY / "benchmarks" / "results"
    listed = defaults_sweep.list_runs(results)
    reports = [p for p in results.glob("defaults_sweep*.md") if not p.stem.endswith("_quick")]
    assert len(listed) == len(reports) > 40
    for line in listed:
        stem, _, command = line.partition(": ")
        words = shlex.split(command)
        assert words[:2] == ["python", "benchmarks/defaults_sweep.py"]
        flags = dict(zip(words[2::2], words[3::2], strict=True))  # every flag of the sweep takes a value
        recorded = json.loads((results / f"{stem}.json").read_text())["args"]
        assert flags.get("--stem", "defaults_sweep") == recorded["stem"] == stem
        assert flags.get("--candidates", recorded["candidates"]) == recorded["candidates"]
        assert flags.get("--envs", recorded["envs"]) == recorded["envs"]
    defaults_sweep.main(["--list-runs", "--out-dir", str(results)])
    assert "defaults_sweep_cartpole_rail: python benchmarks/defaults_sweep.py" in capsys.readouterr().out
    with pytest.raises(SystemExit, match=r"no defaults_sweep\*.md report in .*: run a sweep first"):
        defaults_sweep.list_runs(tmp_path)
