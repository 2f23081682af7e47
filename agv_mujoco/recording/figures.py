"""`agv inspect --plot`: the episode figures of a run (return, steps, success, epsilon, tau) from its log alone.

Epsilon and tau come from the episode summary's `extra` where the loop put them there (training), else from the
episode's last step record; an evaluation has neither, and its panels say so instead of drawing nothing.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from agv_mujoco.core.atomic import atomic_write
from agv_mujoco.recording import topics
from agv_mujoco.recording.inspection import (
    EPISODE_KEYS,
    EVERYTHING,
    STEP_KEYS,
    Selection,
    decode_record,
    selected_messages,
)
from agv_mujoco.recording.reader import LogScan

SUCCESS_WINDOW = 20
"""Episodes in the moving success rate (at most half the log's episodes)."""


def episode_table(path: str | Path, selection: Selection = EVERYTHING) -> list[dict[str, Any]]:
    """One row per summarised episode in `selection`: episode, return, steps, success, epsilon, tau."""
    rows, last_step = [], {}
    for channel, message, _ in selected_messages(LogScan(Path(path)), selection):
        if channel.topic == topics.STEP:
            step = decode_record(message.data, STEP_KEYS, channel.message_encoding)
            if step is not None:
                last_step[step["episode"]] = step
        elif channel.topic == topics.EPISODE:
            summary = decode_record(message.data, EPISODE_KEYS, channel.message_encoding)
            if summary is None:
                continue
            extra, step = summary.get("extra") or {}, last_step.get(summary["episode"], {})
            rows.append({"episode": summary["episode"], "return": summary["return"], "steps": summary["steps"],
                         "success": bool(summary["success"]),
                         "epsilon": extra.get("epsilon", step.get("epsilon")),
                         "tau": extra.get("tau", step.get("tau"))})
    return rows


def _values(rows: list[dict[str, Any]], key: str) -> np.ndarray:
    return np.array([np.nan if r[key] is None else float(r[key]) for r in rows])


def plot_episodes(path: str | Path, out: str | Path, selection: Selection = EVERYTHING) -> int:
    """Write the five episode figures of `path` as one PNG at `out`; the number of episodes drawn."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = episode_table(path, selection)
    if not rows:
        raise ValueError(f"{path} has no episode summaries{'' if selection == EVERYTHING else ' in that selection'}")
    x = np.array([r["episode"] for r in rows])
    success = _values(rows, "success")
    window = max(1, min(SUCCESS_WINDOW, len(rows) // 2))  # a short log still gets a line, not one point
    rate = np.convolve(success, np.ones(window) / window, mode="valid")
    figure, axes = plt.subplots(5, 1, figsize=(8, 11), sharex=True)
    axes[0].plot(x, _values(rows, "return"), lw=1)
    axes[0].set_ylabel("return")
    axes[1].plot(x, _values(rows, "steps"), lw=1)
    axes[1].set_ylabel("steps")
    axes[2].plot(x, success, ".", ms=3, alpha=0.5, label="success")
    axes[2].plot(x[window - 1:], rate, lw=1.5, label=f"rate, last {window}")
    axes[2].set_ylabel("success")
    axes[2].legend(loc="lower right", fontsize=8)
    for ax, key, label in ((axes[3], "epsilon", "ε"), (axes[4], "tau", "τ")):
        values = _values(rows, key)
        if np.isnan(values).all():
            ax.text(0.5, 0.5, f"no {key} in this log", ha="center", va="center", transform=ax.transAxes)
        else:
            ax.plot(x, values, lw=1)
        ax.set_ylabel(label)
    axes[-1].set_xlabel("episode")
    figure.suptitle(Path(path).name)
    figure.tight_layout()
    with atomic_write(out, "wb") as f:
        figure.savefig(f, format="png", dpi=110)
    plt.close(figure)
    return len(rows)
