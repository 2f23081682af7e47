"""`agv inspect FILE.mcap`: what a run log holds, one episode step by step, CSV export, integrity, salvage."""

from __future__ import annotations

import argparse
from datetime import UTC, datetime
from pathlib import Path

from agv_mujoco.cli.common import CLIError, check_paths, examples, non_negative_int, user_errors
from agv_mujoco.layout import ACTION_NAMES
from agv_mujoco.recording.inspection import Tally, check, episode_steps, export_csv, tally
from agv_mujoco.recording.reader import TRUNCATED
from agv_mujoco.recording.salvage import salvage


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser(
        "inspect", help="summarise, export, check or salvage an MCAP run log",
        description="Summarise an MCAP run log written with --record (channels, episodes), print one episode step "
                    "by step, export the steps as CSV, check its integrity, or salvage a truncated file.",
        epilog=examples("agv inspect run.mcap", "agv inspect run.mcap --episode 3",
                        "agv inspect killed.mcap --check || agv inspect killed.mcap --salvage fixed.mcap"))
    parser.add_argument("file", type=Path, help="an .mcap file written with --record")
    action = parser.add_mutually_exclusive_group()
    action.add_argument("--episode", type=non_negative_int, metavar="N", help="print episode N step by step")
    action.add_argument("--csv", type=Path, metavar="OUT.csv", help="export the step channel as CSV")
    action.add_argument("--check", action="store_true", help="verify integrity; exit 1 on problems")
    action.add_argument("--salvage", type=Path, metavar="OUT.mcap", help="rewrite a truncated file into a valid one")
    parser.set_defaults(func=inspect)


@user_errors
def inspect(args: argparse.Namespace) -> int:
    check_paths(inputs={"FILE": args.file}, outputs={"--csv": args.csv, "--salvage": args.salvage})
    if args.check:
        return _check(args.file)
    if args.salvage is not None:
        print(f"wrote {args.salvage}: {salvage(args.file, args.salvage).describe()}")
        return 0
    if args.csv is not None:
        print(f"wrote {args.csv}: {export_csv(args.file, args.csv)} steps")
        return 0
    if args.episode is not None:
        return _episode(args.file, args.episode)
    _summary(args.file, tally(args.file))
    return 0


def _check(path: Path) -> int:
    report = check(path)
    for line in report.problems:
        print(f"problem: {line}")
    for line in report.notes:
        print(f"note: {line}")
    print(f"{path}: {'ok' if not report.problems else f'{len(report.problems)} problem(s)'}")
    return 1 if report.problems else 0


def _yes(flag: bool) -> str:
    return "yes" if flag else "no"


def _summary(path: Path, result: Tally) -> None:
    scan = result.scan
    state = "complete" if scan.complete else (
        f"{'TRUNCATED' if scan.error == TRUNCATED else 'UNREADABLE'}, readable up to byte {scan.good_bytes:,} "
        f"({scan.error}); --salvage OUT recovers it")
    print(f"{path}: {scan.size:,} bytes, {state}")
    for chunk in scan.damaged:
        print(f"DAMAGED {chunk}: skipped")
    for reason, count in sorted(result.bad_records.items()):
        print(f"DAMAGED {count} {reason}(s): skipped")
    if result.start_ns is not None:
        began = datetime.fromtimestamp(result.start_ns / 1e9, UTC).strftime("%Y-%m-%d %H:%M:%S UTC")
        print(f"duration {result.duration_s:.2f} s of log time from {began}, {result.messages:,} messages")
    command = result.metadata.get("run", {}).get("command")
    if command:
        print(f"recorded by: {command}")
    print(f"metadata: {', '.join(result.metadata) or '-'}; attachments: {', '.join(result.attachments) or '-'}")
    stats = result.channel_stats()
    width = max([len(s.topic) for s in stats] + [5])
    print(f"{'topic':<{width}}  {'schema':<24}  {'encoding':<8}  {'messages':>8}")
    for s in stats:
        print(f"{s.topic:<{width}}  {s.schema:<24}  {s.encoding:<8}  {s.messages:>8}")
    episodes = result.episodes
    wins = sum(e["success"] for e in episodes)
    share = f" ({100 * wins / len(episodes):.1f} %)" if episodes else ""
    print(f"episodes: {len(episodes)}, success {wins}{share}")
    if episodes:
        print(f"{'episode':>7}  {'return':>9}  {'steps':>5}  {'success':>7}  {'optimal':>7}  {'collisions':>10}")
    for e in episodes:
        optimal = "-" if e["optimal_length"] is None else e["optimal_length"]
        print(f"{e['episode']:>7}  {e['return']:>9.3f}  {e['steps']:>5}  {_yes(e['success']):>7}  {optimal:>7}  "
              f"{e['collisions']:>10}")
    for episode, steps in sorted(result.in_flight().items()):
        print(f"episode {episode}: {steps} steps recorded, no summary (the run stopped during it)")


def _number(value: float | None) -> str:
    return "-" if value is None else f"{value:.3g}"


def _episode(path: Path, episode: int) -> int:
    steps = list(episode_steps(path, episode))
    if not steps:
        known = sorted(tally(path).steps)
        raise CLIError(f"episode {episode} is not in {path} (recorded: {known[0]}..{known[-1]})" if known
                       else f"{path} has no recorded steps")
    print(f"{'step':>5}  {'cell':<9}  {'action':<6}  {'reward':>8}  {'r1':>5} {'r2':>5} {'r3':>5} {'r4':>5}  "
          f"{'Q (up, down, left, right)':<30}  {'eps':>5}  {'tau':>5}  flags")
    for s in steps:
        q = "-" if s["q_values"] is None else ", ".join(f"{v:.3g}" for v in s["q_values"])
        t = s["terms"]
        flags = " ".join(name for name in ("blocked", "terminated", "truncated") if s[name])
        cell = f"({s['cell'][0]}, {s['cell'][1]})"
        print(f"{s['step']:>5}  {cell:<9}  {ACTION_NAMES[s['action']]:<6}  {s['reward']:>8.3f}  "
              f"{t['r1']:>5.3g} {t['r2']:>5.3g} {t['r3']:>5.3g} {t['r4']:>5.3g}  {q:<30}  "
              f"{_number(s['epsilon']):>5}  {_number(s['tau']):>5}  {flags}")
    summary = next((e for e in tally(path).episodes if e["episode"] == episode), None)
    if summary is None:
        print(f"episode {episode}: {len(steps)} steps, no summary (the run stopped during it)")
    else:
        print(f"episode {episode}: return {summary['return']:.3f}, {summary['steps']} steps, success "
              f"{_yes(summary['success'])}, shortest {summary['optimal_length']}, collisions {summary['collisions']}")
    return 0
