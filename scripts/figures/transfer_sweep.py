"""Success and path agreement of one policy against each physical disturbance: rangefinder noise, odometry (the
encoder noise with the shipped encoders + gyro, with encoders only and with floor codes; the gyro bias), actuator
latency, payload, floor friction (wheel slip), the wheel torque limit and the cell size, one at a time, the others
nominal.  Prints a table and draws a PNG.

Every level runs the same tasks (`agv_mujoco.runs.transfer.make_tasks`), so the grid column is the same policy on the
same tasks at every level and only the physical world changes.

    python scripts/figures/transfer_sweep.py --policy policies/bper-paper10.pt [--map paper-10] [--tasks 40] [--seed 0]
        [--workers 2] [--max-steps 100] [--out docs/img/transfer_sweep.png] [--json sweep.json]
        [--only cell_size]

The cell size is a map setting (``MAP@METRES``, agv_mujoco.maps.specs), the others `PhysicsConfig` fields.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from dataclasses import field as dataclass_field
from pathlib import Path
from typing import Any

from agv_mujoco.agents import load_policy
from agv_mujoco.cli import run_script
from agv_mujoco.cli.common import OneLineParser, check_paths, positive_int, seed_value
from agv_mujoco.core.atomic import atomic_write_text
from agv_mujoco.maps.specs import with_cell_size
from agv_mujoco.runs.transfer import transfer


@dataclass(frozen=True)
class Sweep:
    """One panel: the setting it varies (a `PhysicsConfig` field, or ``cell_size`` for the map spec's ``@METRES``),
    its levels, and the settings it needs beside it (the odometry noise means nothing with odometry off)."""

    field: str
    label: str
    nominal: str
    levels: list[float]
    extra: dict[str, Any] = dataclass_field(default_factory=dict)


ODOMETRY = {"odometry": True}
SWEEPS: dict[str, Sweep] = {
    "rangefinder_noise": Sweep("rangefinder_noise", "rangefinder noise std (m)", "nominal 0",
                               [0.0, 0.05, 0.1, 0.2, 0.3, 0.5]),
    "floor_friction": Sweep("floor_friction", "tyre-floor friction", "nominal 1.0", [1.0, 0.5, 0.3, 0.2, 0.1, 0.05]),
    "odometry_noise": Sweep("odometry_noise", "odometry (encoders + gyro): encoder noise", "default 0.01",
                            [0.0, 0.01, 0.02, 0.05, 0.1], ODOMETRY),
    "odometry_noise_encoders_only": Sweep("odometry_noise", "odometry, encoders only: encoder noise", "default 0.01",
                                          [0.0, 0.01, 0.02, 0.05, 0.1], {**ODOMETRY, "odometry_gyro": False}),
    "odometry_noise_floor_codes": Sweep("odometry_noise", "odometry + floor codes: encoder noise", "default 0.01",
                                        [0.0, 0.01, 0.02, 0.05, 0.1], {**ODOMETRY, "floor_codes": True}),
    "gyro_bias": Sweep("gyro_bias", "odometry: gyro bias std (deg/s)", "default 0.003",
                       [0.0, 0.003, 0.01, 0.03, 0.1], ODOMETRY),
    "actuator_latency": Sweep("actuator_latency", "actuator latency (s)", "nominal 0", [0.0, 0.02, 0.06, 0.1, 0.2]),
    "payload_mass": Sweep("payload_mass", "payload (kg)", "nominal 0", [0.0, 20.0, 50.0, 100.0]),
    "wheel_torque_limit": Sweep("wheel_torque_limit", "wheel torque limit (N m)", "nominal 12",
                                [12.0, 6.0, 4.0, 2.0, 1.0, 0.5]),
    "cell_size": Sweep("cell_size", "cell size (m)", "nominal 1", [0.75, 1.0, 2.0, 3.5, 5.0]),
}
MAP_SETTINGS = {"cell_size"}
"""Settings of the map spec rather than the physics."""


def sweep(policy_path: Path, map_spec: str, tasks: int, seed: int, workers: int,
          max_steps: int | None, only: list[str], on_row=lambda rows: None) -> list[dict[str, Any]]:
    """One row per (disturbance, level) with the transfer summary's figures; `on_row(rows)` after each."""
    policy = load_policy(policy_path)
    rows = []
    for name, setting in SWEEPS.items():
        if only and name not in only:
            continue
        for level in setting.levels:
            on_map = setting.field in MAP_SETTINGS
            spec = with_cell_size(map_spec, level) if on_map else map_spec
            physics = {} if on_map else {**setting.extra, setting.field: level}
            report = transfer(policy, spec, tasks=tasks, seed=seed, physics=physics, workers=workers,
                              max_steps=max_steps)
            s = report["summary"]
            rows.append({"disturbance": name, "level": level, **{k: s[k] for k in (
                "success_grid", "success_mujoco", "identical_paths", "contacts", "timeouts", "causes",
                "pose_error_mean_m", "wall_s")}})
            print(_row(rows[-1]), flush=True)
            on_row(rows)
    return rows


def _row(r: dict[str, Any]) -> str:
    causes = " ".join(f"{k}:{v}" for k, v in r["causes"].items() if v) or "-"
    pose = "-" if r["pose_error_mean_m"] is None else f"{r['pose_error_mean_m']:.4f}"
    return (f"| {r['disturbance']} | {r['level']:g} | {r['success_grid']:.3f} | {r['success_mujoco']:.3f} | "
            f"{r['identical_paths']:.3f} | {r['contacts']} | {r['timeouts']} | {pose} | {causes} | {r['wall_s']:.0f} |")


def draw(rows: list[dict[str, Any]], out: Path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    swept = [name for name in SWEEPS if any(r["disturbance"] == name for r in rows)]
    cols = min(4, len(swept))
    rows_of_panels = -(-len(swept) // cols)
    fig, grid = plt.subplots(rows_of_panels, cols, figsize=(4.2 * cols, 3.4 * rows_of_panels), sharey=True,
                             squeeze=False)
    axes = grid.ravel()
    for ax in axes[len(swept):]:
        ax.set_visible(False)
    for ax, name in zip(axes, swept, strict=False):
        label, nominal = SWEEPS[name].label, SWEEPS[name].nominal
        mine = [r for r in rows if r["disturbance"] == name]
        levels = [r["level"] for r in mine]
        ax.plot(levels, [r["success_grid"] for r in mine], "k--", label="success, grid")
        ax.plot(levels, [r["success_mujoco"] for r in mine], "o-", label="success, MuJoCo")
        ax.plot(levels, [r["identical_paths"] for r in mine], "s-", label="identical paths")
        ax.set_xlabel(f"{label} ({nominal})")
        ax.set_ylim(-0.03, 1.03)
        ax.grid(alpha=0.3)
        if name in ("floor_friction", "wheel_torque_limit"):
            ax.invert_xaxis()  # harder to the right in every panel
    axes[0].set_ylabel("fraction of tasks")
    axes[0].legend(loc="lower left", fontsize=8)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)


def main() -> None:
    parser = OneLineParser(description=__doc__.splitlines()[0])
    parser.add_argument("--policy", type=Path, default=Path("policies/bper-paper10.pt"))
    parser.add_argument("--map", default="paper-10")
    parser.add_argument("--tasks", type=positive_int, default=40)
    parser.add_argument("--seed", type=seed_value, default=0)
    parser.add_argument("--workers", type=positive_int, default=2)
    parser.add_argument("--max-steps", type=positive_int, default=100,
                        help="episode cap: a disturbed AGV that loops would otherwise drive the MDP's full cap")
    parser.add_argument("--out", type=Path, default=Path("docs/img/transfer_sweep.png"))
    parser.add_argument("--json", type=Path, help="also write the rows here")
    parser.add_argument("--only", action="append", default=[], choices=sorted(SWEEPS),
                        help="sweep only this setting (repeatable; default: all)")
    args = parser.parse_args()
    check_paths(inputs={"--policy": args.policy}, outputs={"--out": args.out, "--json": args.json})
    print("| disturbance | level | success grid | success MuJoCo | identical paths | contacts | timeouts "
          "| pose error mean (m) | divergence causes | wall (s) |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    title = f"{args.policy.name} on {args.map}: {args.tasks} tasks per level, greedy, cap {args.max_steps}"

    def save(rows: list[dict[str, Any]]) -> None:
        """The plot and the rows so far, after every level: a long sweep cut short keeps what it measured."""
        draw(rows, args.out, title)
        if args.json is not None:
            atomic_write_text(args.json, json.dumps(rows, indent=1) + "\n")

    sweep(args.policy, args.map, args.tasks, args.seed, args.workers, args.max_steps, args.only, save)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    raise SystemExit(run_script(main))
