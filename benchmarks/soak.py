"""Soak test: a long HFQL run on RobotNav with a rule budget, watching memory and throughput.

Trains ``HFQL(membership="crisp", grid=2, max_rules=2000, split_dims="widest",
expansion_policy="td_error", splits_per_episode=2)`` on
``sb3_hfql/RobotNav-v0`` and, every ``--every`` steps, records the resident memory (VmRSS
from ``/proc/self/status``), the steps per second since the last record, the number of rules
and of episodes. It answers two questions: once the rule budget is reached, is memory flat?
does throughput decay as the run goes on?

Output (``benchmarks/results/``): ``soak.csv`` (one row per record), ``soak.md`` (settings,
a table of the records, the verdict) and ``soak.png`` (memory, throughput and rules against
steps). ``--quick`` writes ``soak_quick.*`` instead and never the committed files.

    .venv/bin/python benchmarks/soak.py                 # 1,000,000 steps, a few minutes
    .venv/bin/python benchmarks/soak.py --quick         # 50,000 steps, seconds
    .venv/bin/python benchmarks/soak.py --steps 200000 --membership triangular
"""

from __future__ import annotations

import argparse
import csv
import platform
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
from stable_baselines3.common.callbacks import BaseCallback

from sb3_hfql import HFQL

ENV_ID = "sb3_hfql/RobotNav-v0"
FIELDS = ("steps", "seconds", "rss_mb", "steps_per_second", "n_rules", "episodes")


def rss_mb() -> float:
    """Resident set size of this process in MB (VmRSS of /proc/self/status)."""
    with open("/proc/self/status") as status:
        for line in status:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    raise RuntimeError("no VmRSS in /proc/self/status (not Linux?)")


class SoakRecorder(BaseCallback):
    """Every ``every`` env steps: memory, throughput since the last record, rules, episodes."""

    def __init__(self, every: int):
        super().__init__()
        self.every = every
        self.rows: list[dict[str, float]] = []
        self._next = every
        self._start = self._last_time = 0.0
        self._last_steps = 0

    def _on_training_start(self) -> None:
        self._start = self._last_time = time.perf_counter()
        self._last_steps = self.model.num_timesteps
        self._record(0.0)

    def _record(self, steps_per_second: float) -> None:
        now = time.perf_counter()
        self.rows.append(
            dict(
                steps=self.model.num_timesteps,
                seconds=now - self._start,
                rss_mb=rss_mb(),
                steps_per_second=steps_per_second,
                n_rules=self.model.n_rules,
                episodes=self.model._episode_num,
            )
        )

    def _on_step(self) -> bool:
        if self.model.num_timesteps >= self._next:
            now = time.perf_counter()
            rate = (self.model.num_timesteps - self._last_steps) / max(now - self._last_time, 1e-9)
            self._record(rate)
            self._last_time, self._last_steps = time.perf_counter(), self.model.num_timesteps
            self._next += self.every
        return True


def verdict(rows: list[dict[str, float]], max_rules: int, total_steps: int) -> dict:
    """When the budget was reached, memory growth and throughput drift after it."""
    steps = np.array([r["steps"] for r in rows])
    rss = np.array([r["rss_mb"] for r in rows])
    rate = np.array([r["steps_per_second"] for r in rows])
    rules = np.array([r["n_rules"] for r in rows])
    final_rules = int(rules[-1])
    # the rule base is "full" from the first record at its final size, if that is near the budget
    reached = final_rules >= 0.95 * max_rules
    plateau_from = int(np.flatnonzero(rules == final_rules)[0])
    budget_step = int(steps[plateau_from]) if reached else None
    # steady phase: after the budget is reached (and after a 10 % warm-up); else the second half
    start_step = max(budget_step, 0.1 * total_steps) if reached else 0.5 * total_steps
    steady = (steps >= start_step) & (steps > 0)
    if steady.sum() < 4:  # too few records after the budget: take the last quarter
        steady = steps >= 0.75 * steps[-1]
    s_steps, s_rss, s_rate = steps[steady], rss[steady], rate[steady]
    slope = float(np.polyfit(s_steps, s_rss, 1)[0] * 100_000) if len(s_steps) >= 2 else 0.0
    growth = float(s_rss[-1] - s_rss[0])
    flat = abs(growth) <= max(4.0, 0.02 * s_rss[0])
    quarter = max(1, len(s_rate) // 4)
    rate_first, rate_last = float(np.median(s_rate[:quarter])), float(np.median(s_rate[-quarter:]))
    ratio = rate_last / rate_first if rate_first > 0 else float("nan")
    all_rate = rate[steps > 0]
    return dict(
        budget_reached=bool(reached),
        budget_step=budget_step,
        final_rules=final_rules,
        steady_from=int(s_steps[0]),
        rss_start=float(s_rss[0]),
        rss_end=float(s_rss[-1]),
        rss_peak=float(rss.max()),
        rss_growth=growth,
        rss_slope_per_100k=slope,
        memory_flat=bool(flat),
        rate_first=rate_first,
        rate_last=rate_last,
        rate_ratio=ratio,
        throughput_decays=bool(ratio < 0.8),
        rate_overall=float(steps[-1] / rows[-1]["seconds"]),
        rate_min=float(all_rate.min()),
        rate_max=float(all_rate.max()),
    )


def write_markdown(
    path: Path, args, settings: dict, rows: list[dict], result: dict, buffers_mb: float
) -> None:
    v = result
    budget = (
        f"reached at step {v['budget_step']:,} ({v['final_rules']} rules of {args.max_rules})"
        if v["budget_reached"]
        else f"**not reached**: {v['final_rules']} rules of {args.max_rules} at the end"
    )
    memory = (
        f"**flat**: {v['rss_start']:.1f} MB -> {v['rss_end']:.1f} MB ({v['rss_growth']:+.1f} MB, "
        f"slope {v['rss_slope_per_100k']:+.2f} MB per 100k steps) from step {v['steady_from']:,} on"
        if v["memory_flat"]
        else f"**grows**: {v['rss_start']:.1f} MB -> {v['rss_end']:.1f} MB ({v['rss_growth']:+.1f} MB, "
        f"slope {v['rss_slope_per_100k']:+.2f} MB per 100k steps) from step {v['steady_from']:,} on"
    )
    throughput = (
        f"**{'decays' if v['throughput_decays'] else 'no decay'}**: median {v['rate_first']:,.0f} steps/s in "
        f"the first quarter of that phase, {v['rate_last']:,.0f} in the last (x{v['rate_ratio']:.2f}); "
        f"{v['rate_overall']:,.0f} steps/s over the whole run (records {v['rate_min']:,.0f} .. {v['rate_max']:,.0f})"
    )
    lines = [
        "# HFQL soak test",
        "",
        f"`benchmarks/soak.py{' --quick' if args.quick else ''} --steps {args.steps}` on `{ENV_ID}`, "
        f"{time.strftime('%Y-%m-%d')}, Python {platform.python_version()}, {platform.machine()}, "
        "one process (the machine's 2 cores are shared, so throughput is noisy).",
        "",
        "Model: `HFQL(" + ", ".join(f"{k}={val!r}" for k, val in settings.items()) + ")`; "
        f"its rule-base buffers hold {buffers_mb:.2f} MB (allocated up front for the budget).",
        "",
        "## Verdict",
        "",
        f"- Rule budget: {budget}.",
        f"- Memory (VmRSS) once the budget is reached: {memory}; peak {v['rss_peak']:.1f} MB.",
        f"- Throughput: {throughput}.",
        "",
        "## Records",
        "",
        "| steps | seconds | VmRSS (MB) | steps/s (since last) | rules | episodes |",
        "|---:|---:|---:|---:|---:|---:|",
    ]
    stride = max(1, len(rows) // 25)
    shown = rows[::stride] + ([rows[-1]] if (len(rows) - 1) % stride else [])
    for r in shown:
        lines.append(
            f"| {r['steps']:,} | {r['seconds']:.1f} | {r['rss_mb']:.1f} | {r['steps_per_second']:,.0f} "
            f"| {r['n_rules']} | {r['episodes']} |"
        )
    lines += ["", f"({len(shown)} of {len(rows)} records; all are in `{path.with_suffix('.csv').name}`.)", ""]
    path.write_text("\n".join(lines))


def write_plot(path: Path, rows: list[dict], result: dict, max_rules: int) -> None:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    steps = np.array([r["steps"] for r in rows]) / 1000
    fig = Figure(figsize=(7.5, 7.0), dpi=100, layout="constrained")
    FigureCanvasAgg(fig)
    ax_mem, ax_rate, ax_rules = fig.subplots(3, 1, sharex=True)
    ax_mem.plot(steps, [r["rss_mb"] for r in rows], color="tab:blue")
    ax_mem.set_ylabel("VmRSS (MB)")
    ax_rate.plot(steps[1:], [r["steps_per_second"] for r in rows[1:]], color="tab:orange")
    ax_rate.set_ylabel("steps / s")
    ax_rate.set_ylim(bottom=0)
    ax_rules.plot(steps, [r["n_rules"] for r in rows], color="tab:green")
    ax_rules.axhline(max_rules, color="grey", linestyle="--", linewidth=1, label=f"max_rules={max_rules}")
    ax_rules.set_ylabel("rules")
    ax_rules.set_xlabel("env steps (thousands)")
    ax_rules.legend(loc="lower right")
    if result["budget_step"] is not None:
        for ax in (ax_mem, ax_rate, ax_rules):
            ax.axvline(result["budget_step"] / 1000, color="red", linestyle=":", linewidth=1)
    fig.suptitle(f"HFQL soak on {ENV_ID}")
    fig.savefig(path)


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument(
        "--steps", type=int, default=None, help="env steps (default 1,000,000; --quick 50,000)"
    )
    parser.add_argument("--quick", action="store_true", help="a short run writing soak_quick.* files")
    parser.add_argument("--every", type=int, default=None, help="steps between records (default steps/200)")
    parser.add_argument("--membership", choices=("crisp", "triangular"), default="crisp")
    parser.add_argument("--max-rules", type=int, default=2000)
    parser.add_argument("--splits-per-episode", type=int, default=2)
    parser.add_argument(
        "--expansion-policy",
        default="td_error",
        help="which rule to split (td_error fills the budget within about a quarter of the 1M-step run)",
    )
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--output-dir", type=Path, default=Path(__file__).parent / "results")
    parser.add_argument("--no-plot", action="store_true")
    args = parser.parse_args(argv)
    if args.steps is None:
        args.steps = 50_000 if args.quick else 1_000_000
    every = args.every or max(1, args.steps // 200)
    stem = "soak_quick" if args.quick else "soak"
    args.output_dir.mkdir(parents=True, exist_ok=True)

    settings = dict(
        membership=args.membership,
        grid=2,
        max_rules=args.max_rules,
        split_dims="widest",
        expansion_policy=args.expansion_policy,
        splits_per_episode=args.splits_per_episode,
        seed=args.seed,
    )
    model = HFQL(gym.make(ENV_ID), **settings)
    buffers_mb = sum(t.numel() * t.element_size() for t in model.policy.state_dict().values()) / 2**20
    recorder = SoakRecorder(every)
    print(f"soak: {args.steps:,} steps of {ENV_ID}, record every {every:,}; {settings}", flush=True)
    model.learn(args.steps, callback=recorder)
    rows = recorder.rows
    if rows[-1]["steps"] != model.num_timesteps:  # the final record
        recorder._record(
            (model.num_timesteps - recorder._last_steps)
            / max(time.perf_counter() - recorder._last_time, 1e-9)
        )

    csv_path = args.output_dir / f"{stem}.csv"
    with open(csv_path, "w", newline="") as file:
        writer = csv.DictWriter(file, fieldnames=FIELDS)
        writer.writeheader()
        for r in rows:
            writer.writerow({k: (f"{r[k]:.4f}" if isinstance(r[k], float) else r[k]) for k in FIELDS})
    result = verdict(rows, args.max_rules, args.steps)
    write_markdown(args.output_dir / f"{stem}.md", args, settings, rows, result, buffers_mb)
    if not args.no_plot:
        write_plot(args.output_dir / f"{stem}.png", rows, result, args.max_rules)
    print(
        f"soak: budget {'reached at ' + format(result['budget_step'], ',') if result['budget_reached'] else 'NOT reached'}"
        f" ({result['final_rules']} rules); RSS {result['rss_start']:.1f} -> {result['rss_end']:.1f} MB"
        f" ({'flat' if result['memory_flat'] else 'GROWS'}); {result['rate_first']:,.0f} -> {result['rate_last']:,.0f}"
        f" steps/s ({'decays' if result['throughput_decays'] else 'no decay'}); wrote {args.output_dir / stem}.*",
        flush=True,
    )
    return result


if __name__ == "__main__":
    main()
