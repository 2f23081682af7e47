"""`agv map generate|show|check`: make warehouse maps, look at them with their optimal path, validate them."""

from __future__ import annotations

import argparse
from pathlib import Path

from agv_mujoco.cli.common import CLIError, user_errors
from agv_mujoco.drawing import ascii_map, save_png, top_down
from agv_mujoco.generators import maze_layout, random_layout, u_trap_layout, warehouse_layout
from agv_mujoco.layout import Layout
from agv_mujoco.maps import parse_size, resolve
from agv_mujoco.planning import shortest_path


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser("map", help="generate, show and check warehouse maps")
    maps = parser.add_subparsers(dest="map_command", metavar="SUBCOMMAND", parser_class=type(parser))
    maps.required = True

    gen = maps.add_parser("generate", help="write a new map file")
    gen.add_argument("--kind", choices=("random", "warehouse", "utrap", "maze"), default="random")
    gen.add_argument("--size", default="10x10", help="ROWSxCOLS (default 10x10)")
    gen.add_argument("--density", type=float, default=0.2, help="obstacle density for --kind random (default 0.2)")
    gen.add_argument("--block", default="2x4", help="shelf block ROWSxCOLS for --kind warehouse (default 2x4)")
    gen.add_argument("--aisle", type=int, default=1, help="aisle width in cells for --kind warehouse (default 1)")
    gen.add_argument("--docks", type=int, default=2, help="empty dock rows top and bottom (default 2)")
    gen.add_argument("--loops", type=float, default=0.0,
                     help="fraction of inner walls knocked down for --kind maze (default 0: a perfect maze)")
    gen.add_argument("--seed", type=int, default=0)
    gen.add_argument("--out", type=Path, help="map file to write (default: print to stdout)")
    gen.set_defaults(func=generate)

    show = maps.add_parser("show", help="print a map with its optimal path and length")
    show.add_argument("map", help="map file or shipped map name")
    show.add_argument("--png", type=Path, help="also write a top-down picture")
    show.set_defaults(func=show_map)

    check = maps.add_parser("check", help="exit 0 when the map is valid, 2 with the problem otherwise")
    check.add_argument("map", help="map file")
    check.set_defaults(func=check_map)

    mjcf = maps.add_parser("mjcf", help="export the map as a standalone MuJoCo world (MJCF and its mesh files)")
    mjcf.add_argument("map", help="map file or shipped map name")
    mjcf.add_argument("--out", type=Path, required=True, help="MJCF file to write, e.g. world.xml")
    mjcf.set_defaults(func=export_world)


def _single(spec: str) -> Layout:
    source = resolve(spec)
    if not source.fixed or len(source.layouts) != 1:
        raise CLIError(f"{spec!r} is not a single map")
    return source.layouts[0]


@user_errors
def generate(args: argparse.Namespace) -> int:
    rows, cols = parse_size(args.size)
    if args.kind == "random":
        layout = random_layout(rows, cols, args.density, seed=args.seed)
    elif args.kind == "utrap":
        layout = u_trap_layout(rows, cols, seed=args.seed)
    elif args.kind == "maze":
        layout = maze_layout(rows, cols, args.loops, seed=args.seed)
    else:
        layout = warehouse_layout(rows, cols, parse_size(args.block), args.aisle, args.docks, seed=args.seed)
    if args.out is None:
        print(layout.to_text(), end="")
    else:
        layout.save(args.out)
        print(f"wrote {args.out}: {rows}x{cols}, density {layout.density:.3f}")
    return 0


@user_errors
def show_map(args: argparse.Namespace) -> int:
    layout = _single(args.map)
    path = shortest_path(layout.obstacles, layout.start, layout.goal)
    print(ascii_map(layout, path=path), end="")
    print(f"{layout.rows}x{layout.cols}, density {layout.density:.3f}, start {layout.start}, goal {layout.goal}, "
          f"optimal length {len(path) - 1}")
    if args.png is not None:
        save_png(top_down(layout, path=path), args.png)
        print(f"wrote {args.png}")
    return 0


@user_errors
def check_map(args: argparse.Namespace) -> int:
    layout = Layout.load(args.map)
    print(f"{args.map}: valid {layout.rows}x{layout.cols} map")
    return 0


@user_errors
def export_world(args: argparse.Namespace) -> int:
    from agv_mujoco.worlds.mujoco.builder import export_mjcf  # MuJoCo is imported only for this subcommand

    written = export_mjcf(_single(args.map), args.out)
    print(f"wrote {written[0]}" + (f" and {len(written) - 1} mesh files in {written[1].parent}" if written[1:] else ""))
    return 0
