"""`agv inspect FILE.mcap`: what a run log holds, one episode step by step, CSV export, integrity, salvage, the
episode figures, the messages themselves, and the Foxglove layout that fits the log."""

from __future__ import annotations

import argparse
import os
import sys
from datetime import UTC, datetime
from pathlib import Path

from agv_mujoco.cli.common import CLIError, check_paths, examples, non_negative_int, user_errors
from agv_mujoco.maps.layout import ACTION_NAMES
from agv_mujoco.recording.inspection import (
    EVERYTHING,
    Selection,
    Tally,
    check,
    echo,
    episode_steps,
    export_csv,
    is_ros2,
    log_namespaces,
    ros2_namespaces,
    tally,
)
from agv_mujoco.recording.reader import TRUNCATED
from agv_mujoco.recording.salvage import salvage


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser(
        "inspect", help="summarise, export, check or salvage an MCAP run log",
        description="Summarise an MCAP run log written with --record (channels, episodes), print one episode step "
                    "by step, export the steps as CSV, plot the episode figures, print messages as JSON lines, "
                    "check every message against its schema, salvage a truncated file, or write the Foxglove "
                    "layout that opens it.  --topics, --start and --end narrow the summary, --csv, --plot and "
                    "--echo to some topics and a stretch of log time.",
        epilog=examples("agv inspect run.mcap --echo --topics /rl/episode --start 60",
                        "agv inspect run.mcap --plot episodes.png; agv inspect run.mcap --layout agv-layout.json",
                        "agv inspect killed.mcap --check || agv inspect killed.mcap --salvage fixed.mcap"))
    parser.add_argument("file", type=Path, help="an .mcap file written with --record")
    action = parser.add_mutually_exclusive_group()
    action.add_argument("--episode", type=non_negative_int, metavar="N", help="print episode N step by step")
    action.add_argument("--csv", type=Path, metavar="OUT.csv", help="export the step channel as CSV")
    action.add_argument("--check", action="store_true", help="verify integrity; exit 1 on problems")
    action.add_argument("--salvage", type=Path, metavar="OUT.mcap", help="rewrite a truncated file into a valid one")
    action.add_argument("--plot", type=Path, metavar="OUT.png",
                        help="plot return, steps, success, epsilon and tau per episode")
    action.add_argument("--echo", action="store_true",
                        help="print the messages as JSON lines (topic, log time, decoded message)")
    action.add_argument("--layout", type=Path, metavar="OUT.json",
                        help="write the Foxglove layout for this log (3D scene, camera, plots); import it in "
                             "Foxglove with Layouts -> Import from file")
    parser.add_argument("--topics", nargs="+", metavar="TOPIC",
                        help="only these topics (summary, --csv, --plot, --echo)")
    parser.add_argument("--start", type=_seconds, metavar="S",
                        help="only from S seconds after the log's first message (summary, --csv, --plot, --echo)")
    parser.add_argument("--end", type=_seconds, metavar="S",
                        help="only up to S seconds after the log's first message (summary, --csv, --plot, --echo)")
    parser.set_defaults(func=inspect)


def _seconds(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"invalid number of seconds: {text!r}") from None
    if not value >= 0:
        raise argparse.ArgumentTypeError(f"must be 0 or more seconds, got {text}")
    return value


def _selection(args: argparse.Namespace) -> Selection:
    """The --topics/--start/--end selection, refused where it does not apply and for topics the log lacks."""
    if args.topics is None and args.start is None and args.end is None:
        return EVERYTHING
    for flag, given in (("--check", args.check), ("--salvage", args.salvage), ("--episode", args.episode),
                        ("--layout", args.layout)):
        if given not in (None, False):
            raise CLIError(f"--topics/--start/--end do not apply to {flag}, which reads the whole log")
    if args.topics is not None:
        known = {s.topic for s in tally(args.file).channel_stats()}
        unknown = sorted(set(args.topics) - known)
        if unknown:
            raise CLIError(f"--topics: {', '.join(unknown)} not in {args.file} (it has {', '.join(sorted(known))})")
    return Selection(None if args.topics is None else frozenset(args.topics), args.start, args.end)


@user_errors
def inspect(args: argparse.Namespace) -> int:
    check_paths(inputs={"FILE": args.file}, outputs={"--csv": args.csv, "--salvage": args.salvage,
                                                     "--plot": args.plot, "--layout": args.layout})
    selection = _selection(args)
    if args.layout is not None:
        from agv_mujoco.core.atomic import atomic_write_text
        from agv_mujoco.recording.foxglove_layout import layout_for, layout_json, ros2_layout_for

        present = {stat.topic for stat in tally(args.file).channel_stats()}
        if is_ros2(args.file):
            spaces, camera = ros2_namespaces(args.file)
            layout = ros2_layout_for(spaces, camera=camera, present=present)
            names = ", ".join(f"/{space}" for space in spaces)
        else:
            namespaces, camera = log_namespaces(args.file)
            layout = layout_for(namespaces, camera=camera, present=present)
            names = ", ".join(agv.prefix or "/" for agv in namespaces)
        atomic_write_text(args.layout, layout_json(layout))
        print(f"wrote {args.layout}: Foxglove layout for {names}{' with the camera' if camera else ''}")
        return 0
    if args.plot is not None:
        from agv_mujoco.recording.figures import plot_episodes

        print(f"wrote {args.plot}: {plot_episodes(args.file, args.plot, selection)} episodes")
        return 0
    if args.echo:
        return _echo(args.file, selection)
    if args.check:
        return _check(args.file)
    if args.salvage is not None:
        print(f"wrote {args.salvage}: {salvage(args.file, args.salvage).describe()}")
        return 0
    if args.csv is not None:
        print(f"wrote {args.csv}: {export_csv(args.file, args.csv, selection)} steps")
        return 0
    if args.episode is not None:
        return _episode(args.file, args.episode)
    _summary(args.file, tally(args.file, selection=selection))
    return 0


def _echo(path: Path, selection: Selection) -> int:
    try:
        for line in echo(path, selection):
            print(line)
    except BrokenPipeError:  # `agv inspect --echo ... | head`: the reader has all it wanted
        sys.stdout = open(os.devnull, "w")  # noqa: SIM115 - Python flushes stdout at exit; keep that quiet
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
    profile = f", profile {scan.header.profile}" if scan.header is not None and scan.header.profile else ""
    print(f"{path}: {scan.size:,} bytes, {state}{profile}")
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
    schema_width = max([len(s.schema) for s in stats] + [24])
    print(f"{'topic':<{width}}  {'schema':<{schema_width}}  {'encoding':<8}  {'messages':>8}")
    for s in stats:
        print(f"{s.topic:<{width}}  {s.schema:<{schema_width}}  {s.encoding:<8}  {s.messages:>8}")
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
