"""Figures and tables of a sweep (`agv_mujoco.experiments.sweeps`): Figures 6-10 and Tables 2-4 of the paper over seeds,
with the paper's single-run numbers beside our mean +- std, and the generalisation table and figure.

Everything is read back from the run directories, so a report can be redrawn at any time from what is on disk.
The paper reports one run per algorithm; we report the mean over seeds and the sample standard deviation, because
a difference smaller than the spread between seeds of one algorithm is not a difference between algorithms.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from agv_mujoco.core.atomic import atomic_write, atomic_write_text  # noqa: E402
from agv_mujoco.experiments.sweeps import GENERAL_EVAL_MAPS, GENERAL_TRAIN_MAP, MODES, RunSpec, is_done, slug  # noqa: E402
from agv_mujoco.runs.training import read_metrics  # noqa: E402

NAMES = {"bper": "B-PER DQN", "dqn": "DQN", "ddqn": "DDQN", "dueling": "Dueling DQN", "per": "PER DQN"}
COLORS = {"bper": "tab:blue", "dqn": "tab:orange", "ddqn": "tab:green", "dueling": "tab:red", "per": "tab:purple"}
STATS = ("median", "mean", "max", "min", "std")
PAPER_PATH_LENGTHS: dict[str, dict[str, dict[str, float]]] = {
    "paper-10": {  # Table 2
        "dqn": {"median": 21, "mean": 34.70, "max": 300, "min": 18, "std": 42.77},
        "ddqn": {"median": 21, "mean": 27.52, "max": 300, "min": 18, "std": 29.99},
        "bper": {"median": 21, "mean": 24.35, "max": 300, "min": 18, "std": 24.80},
    },
    "paper-30": {  # Table 3
        "dqn": {"median": 339, "mean": 484.66, "max": 1200, "min": 68, "std": 378.01},
        "ddqn": {"median": 278, "mean": 401.34, "max": 1200, "min": 70, "std": 298.70},
        "bper": {"median": 260, "mean": 361.00, "max": 1200, "min": 65, "std": 219.13},
    },
}
PAPER_COMPLETION: dict[str, dict[int, dict[str, str]]] = {
    # Table 4 (10x10); the 30x30 values are read from Section 4.3.2's text ("about"), the paper has no table for it.
    "paper-10": {50: {"bper": "0.8", "dqn": "0.4", "ddqn": "0.6", "dueling": "0.6", "per": "0.6"},
                 300: {"bper": "0.9", "dqn": "0.8", "ddqn": "0.8", "dueling": "0.85", "per": "0.83"},
                 500: {"bper": "0.95", "dqn": "0.7", "ddqn": "0.78", "dueling": "0.85", "per": "0.86"}},
    "paper-30": {100: {"bper": "≈0.65", "dqn": "≈0.2"}, 500: {"bper": "≈0.86", "dqn": "≈0.65", "per": "≈0.8"}},
}
FIGURE_NUMBERS = {"paper-10": (6, 8), "paper-30": (7, 9)}
"""The paper's return (Figures 6-7) and path-length (Figures 8-9) figure for each of its maps."""


# -- reading runs back --------------------------------------------------------------------------------------------
def _runs(specs: Sequence[RunSpec], train_map: str, algo: str) -> list[RunSpec]:
    return [s for s in specs if s.map == train_map and s.algo == algo]


def _metric(specs: Sequence[RunSpec], root: Path, key: str) -> np.ndarray:
    """seeds x episodes array of one metrics.csv column."""
    return np.array([[row[key] for row in read_metrics(root / s.out / "metrics.csv")] for s in specs], dtype=float)


def _eval(spec: RunSpec, root: Path, eval_map: str, mode: str) -> dict[str, Any]:
    return json.loads(spec.eval_path(root / spec.out, eval_map, mode).read_text())


def _algos(specs: Sequence[RunSpec]) -> list[str]:
    return [a for a in NAMES if any(s.algo == a for s in specs)]


def mean_std(values: Sequence[float | None]) -> str:
    """'mean ± sample std' over seeds; seeds with no value (no successful task) are left out and counted."""
    present = [v for v in values if v is not None]
    if not present:
        return "–"
    text = f"{np.mean(present):.2f}" + (f" ± {np.std(present, ddof=1):.2f}" if len(present) > 1 else "")
    return text if len(present) == len(values) else f"{text} ({len(present)}/{len(values)} seeds)"


# -- figures ------------------------------------------------------------------------------------------------------
def _band(ax: plt.Axes, data: np.ndarray, algo: str) -> None:
    """Mean over seeds (rows) with a +-1 sample std band; episodes on x, counted from 1 as the paper's rounds."""
    x = np.arange(1, data.shape[1] + 1)
    mean = data.mean(axis=0)
    std = data.std(axis=0, ddof=1) if len(data) > 1 else np.zeros_like(mean)
    ax.plot(x, mean, color=COLORS[algo], lw=1.0, label=f"{NAMES[algo]} (n={len(data)})")
    ax.fill_between(x, mean - std, mean + std, color=COLORS[algo], alpha=0.2, lw=0)


def figure_returns(specs: Sequence[RunSpec], root: Path, train_map: str, path: Path) -> None:
    """Figures 6-7: return per episode, one panel per algorithm as in the paper, mean and +-1 std over seeds."""
    algos = _algos([s for s in specs if s.map == train_map])
    fig, axes = plt.subplots(1, len(algos), figsize=(3.2 * len(algos), 3.0), sharey=True, squeeze=False)
    for ax, algo in zip(axes[0], algos, strict=True):
        _band(ax, _metric(_runs(specs, train_map, algo), root, "return"), algo)
        ax.set(title=NAMES[algo], xlabel="episode")
        ax.legend(loc="lower right", fontsize=7)
    axes[0][0].set_ylabel("return (mean ± std over seeds)")
    fig.suptitle(f"Return per episode, {train_map}")
    _save(fig, path)


def figure_path_lengths(specs: Sequence[RunSpec], root: Path, train_map: str, path: Path) -> None:
    """Figures 8-9: path length of each of the evaluation tasks, greedy (top) and softmax (bottom) acting; one thin
    line per seed (a failure sits at the cap), the shortest path dashed."""
    algos = _algos([s for s in specs if s.map == train_map])
    fig, axes = plt.subplots(len(MODES), len(algos), figsize=(3.2 * len(algos), 5.4), sharex=True, sharey=True,
                             squeeze=False)
    for row, mode in enumerate(MODES):
        for ax, algo in zip(axes[row], algos, strict=True):
            for spec in _runs(specs, train_map, algo):
                episodes = _eval(spec, root, train_map, mode)["episodes"]
                ax.plot(np.arange(1, len(episodes) + 1), [e["steps"] for e in episodes], color=COLORS[algo],
                        lw=0.5, alpha=0.5)
            ax.axhline(episodes[0]["optimal"], color="k", ls="--", lw=0.8)
            ax.set_yscale("log")
            ax.set_title(f"{NAMES[algo]}, {mode}", fontsize=9)
        axes[row][0].set_ylabel("path length (steps)")
    for ax in axes[-1]:
        ax.set_xlabel("evaluation task")
    fig.suptitle(f"Path length per evaluation task, {train_map} (dashed: shortest path)")
    _save(fig, path)


def figure_completion(specs: Sequence[RunSpec], root: Path, maps: Sequence[str], path: Path) -> None:
    """Figure 10: completion rate (Eq. 13) per round, all five algorithms, one panel per map."""
    fig, axes = plt.subplots(1, len(maps), figsize=(5.5 * len(maps), 3.6), squeeze=False)
    for ax, train_map in zip(axes[0], maps, strict=True):
        for algo in _algos([s for s in specs if s.map == train_map]):
            _band(ax, _metric(_runs(specs, train_map, algo), root, "completion_rate"), algo)
        ax.set(title=train_map, xlabel="episode", ylabel="completion rate (Eq. 13)", ylim=(0, 1))
        ax.legend(loc="lower right", fontsize=7)
    fig.suptitle("Completion rate per round, mean ± std over seeds")
    _save(fig, path)


def figure_generalisation(specs: Sequence[RunSpec], root: Path, path: Path) -> None:
    """Success rate and path/shortest ratio on unseen layouts, bars per algorithm, error bars = std over seeds."""
    general = [s for s in specs if s.map == GENERAL_TRAIN_MAP]
    algos = _algos(general)
    groups = [(m, mode) for m in GENERAL_EVAL_MAPS for mode in MODES]
    fig, axes = plt.subplots(1, 2, figsize=(12, 3.8))
    width = 0.8 / len(algos)
    for i, algo in enumerate(algos):
        runs = _runs(general, GENERAL_TRAIN_MAP, algo)
        for ax, key in zip(axes, ("success_rate", "optimal_ratio"), strict=True):
            values = [[v for s in runs if (v := _value(_eval(s, root, m, mode), key)) is not None] or [np.nan]
                      for m, mode in groups]
            ax.bar(np.arange(len(groups)) + i * width, [np.mean(v) for v in values], width,
                   yerr=[np.std(v, ddof=1) if len(v) > 1 else 0 for v in values], color=COLORS[algo],
                   label=NAMES[algo], capsize=2)
    labels = [f"{m}\n{mode}" for m, mode in groups]
    for ax, title in zip(axes, ("success rate", "path length / shortest path (successes)"), strict=True):
        ax.set_xticks(np.arange(len(groups)) + 0.4 - width / 2, labels, fontsize=8)
        ax.set_title(title)
    axes[0].set_ylim(0, 1)
    axes[0].legend(fontsize=7)
    fig.suptitle(f"Generalisation: trained on {GENERAL_TRAIN_MAP} (new layout per episode), evaluated on unseen "
                 "layouts")
    _save(fig, path)


def _value(result: dict[str, Any], key: str) -> float | None:
    return result["success_rate"] if key == "success_rate" else result["optimal_ratio"]["mean"]


def _save(fig: plt.Figure, path: Path) -> None:
    fig.tight_layout()
    try:
        with atomic_write(path, "wb") as fh:
            fig.savefig(fh, format="png", dpi=110)
    finally:
        plt.close(fig)


# -- tables -------------------------------------------------------------------------------------------------------
def table_path_lengths(specs: Sequence[RunSpec], root: Path, train_map: str) -> list[str]:
    """Tables 2-3: path-length statistics over the evaluation tasks, paper beside ours (greedy, softmax)."""
    paper = PAPER_PATH_LENGTHS.get(train_map, {})
    lines = ["| algorithm | statistic | paper | ours, greedy | ours, softmax |", "|---|---|---|---|---|"]
    for algo in _algos([s for s in specs if s.map == train_map]):
        runs = _runs(specs, train_map, algo)
        results = {mode: [_eval(s, root, train_map, mode) for s in runs] for mode in MODES}
        for stat in STATS:
            ours = [mean_std([r["path_length"][stat] for r in results[mode]]) for mode in MODES]
            lines.append(f"| {NAMES[algo]} | {stat} | {paper.get(algo, {}).get(stat, '–')} | {' | '.join(ours)} |")
        for key, label in (("success_rate", "success rate"), ("optimal_ratio", "path / shortest (successes)")):
            ours = [mean_std([_value(r, key) for r in results[mode]]) for mode in MODES]
            lines.append(f"| {NAMES[algo]} | {label} | – | {' | '.join(ours)} |")
        lines.append(f"| {NAMES[algo]} | softmax τ (final training τ) | – | – | "
                     f"{mean_std([r['tau'] for r in results['softmax']])} |")
    return lines


def table_completion(specs: Sequence[RunSpec], root: Path, train_map: str) -> list[str]:
    """Table 4: completion rate (Eq. 13) at the paper's key rounds, paper beside ours."""
    paper = PAPER_COMPLETION.get(train_map, {})
    episodes = specs[0].episodes
    rounds = [r for r in (paper or {50: {}, 300: {}, 500: {}}) if r <= episodes] or [episodes]
    header = " | ".join(f"{r}: paper | {r}: ours" for r in rounds)
    lines = [f"| algorithm | {header} |", "|---|" + "---|" * (2 * len(rounds))]
    for algo in _algos([s for s in specs if s.map == train_map]):
        rates = _metric(_runs(specs, train_map, algo), root, "completion_rate")
        cells = " | ".join(f"{paper.get(r, {}).get(algo, '–')} | {mean_std(rates[:, r - 1].tolist())}"
                           for r in rounds)
        lines.append(f"| {NAMES[algo]} | {cells} |")
    return lines


def table_generalisation(specs: Sequence[RunSpec], root: Path) -> list[str]:
    """Success rate and mean path/shortest ratio on unseen layouts, greedy and softmax."""
    general = [s for s in specs if s.map == GENERAL_TRAIN_MAP]
    groups = [(m, mode) for m in GENERAL_EVAL_MAPS for mode in MODES]
    header = " | ".join(f"{m} {mode}: success | ratio" for m, mode in groups)
    lines = [f"| algorithm | {header} |", "|---|" + "---|" * (2 * len(groups))]
    for algo in _algos(general):
        runs = _runs(general, GENERAL_TRAIN_MAP, algo)
        cells = []
        for m, mode in groups:
            results = [_eval(s, root, m, mode) for s in runs]
            cells += [mean_std([_value(r, k) for r in results]) for k in ("success_rate", "optimal_ratio")]
        lines.append(f"| {NAMES[algo]} | {' | '.join(cells)} |")
    return lines


# -- everything ---------------------------------------------------------------------------------------------------
def write_report(specs: Sequence[RunSpec], root: Path, docs: Path, command: str) -> list[Path]:
    """Draw every figure and write tables.md for those of `specs` that are finished (a partial sweep still gets a
    report, which names what is missing); returns the files written."""
    missing = [s for s in specs if not is_done(s, root)]
    specs = [s for s in specs if s not in missing]
    if not specs:
        raise ValueError(f"no finished run under {root} to report on")
    docs.mkdir(parents=True, exist_ok=True)
    paper_maps = list(dict.fromkeys(s.map for s in specs if s.map != GENERAL_TRAIN_MAP))
    written: list[Path] = []
    seeds = {m: len({s.seed for s in specs if s.map == m}) for m in dict.fromkeys(s.map for s in specs)}
    md = [f"# Sweep tables\n\nProduced by `{command}`. Runs: "
          + ", ".join(f"{m}: {n} seed(s)" for m, n in seeds.items())
          + f", {specs[0].episodes} training episodes each, {specs[0].tasks} evaluation tasks per mode. "
          "Ours = mean ± sample std over seeds; the paper reports one run.\n"]
    if missing:
        md.append("Not finished, left out: " + ", ".join(f"{s.map} {s.algo} seed {s.seed}" for s in missing) + ".\n")
    for train_map in paper_maps:
        returns, lengths = FIGURE_NUMBERS.get(train_map, (None, None))
        for number, kind, draw in ((returns, "return", figure_returns), (lengths, "path_length", figure_path_lengths)):
            path = docs / (f"fig{number}_{kind}_{slug(train_map)}.png" if number else f"{kind}_{slug(train_map)}.png")
            draw(specs, root, train_map, path)
            written.append(path)
        table = {"paper-10": "Table 2", "paper-30": "Table 3"}.get(train_map, "Path lengths")
        md += [f"\n## {table}: path length over {specs[0].tasks} evaluation tasks, {train_map}\n",
               "A failed task counts at the episode cap, as in the paper.\n", *table_path_lengths(specs, root,
                                                                                                    train_map)]
        md += [f"\n## Table 4: completion rate (Eq. 13) at key rounds, {train_map}\n",
               *table_completion(specs, root, train_map)]
    if paper_maps:
        written.append(docs / "fig10_completion_rate.png")
        figure_completion(specs, root, paper_maps, written[-1])
    if any(s.map == GENERAL_TRAIN_MAP for s in specs):
        written.append(docs / "generalisation.png")
        figure_generalisation(specs, root, written[-1])
        md += [f"\n## Generalisation: trained on {GENERAL_TRAIN_MAP}, evaluated on unseen layouts\n",
               "success = success rate; ratio = mean path length / shortest path over the successful tasks.\n",
               *table_generalisation(specs, root)]
    written.append(docs / "tables.md")
    atomic_write_text(written[-1], "\n".join(md) + "\n")
    return written
