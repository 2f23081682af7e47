"""`agv map generate|show|check`: make warehouse maps, look at them with their optimal path, validate them."""

from __future__ import annotations

import argparse
from pathlib import Path

from agv_mujoco.cli.common import (
    CLIError,
    add_cell_size_argument,
    add_seed_argument,
    check_paths,
    error_text,
    examples,
    load_map,
    map_file,
    non_negative_int,
    positive_int,
    sized_map,
    unit_float,
    user_errors,
)
from agv_mujoco.maps.drawing import ascii_map, save_png, top_down
from agv_mujoco.maps.generators import check_warehouse, maze_layout, random_layout, u_trap_layout, warehouse_layout
from agv_mujoco.maps.layout import Layout, LayoutError
from agv_mujoco.maps.planning import shortest_path
from agv_mujoco.maps.specs import parse_size


def register(sub: argparse._SubParsersAction) -> None:
    parser = sub.add_parser(
        "map", help="generate, show and check warehouse maps",
        description="Make warehouse maps, look at them with their optimal path, validate them, export them to MJCF.",
        epilog=examples("agv map generate --kind warehouse --size 20x30 --out wh.txt", "agv map show wh.txt",
                        "agv map check my-map.txt"))
    maps = parser.add_subparsers(dest="map_command", metavar="SUBCOMMAND", parser_class=type(parser))
    maps.required = True

    gen = maps.add_parser("generate", help="write a new map file",
                          epilog=examples("agv map generate --size 10x10 --density 0.3 --seed 4 --out r10.txt",
                                          "agv map generate --kind warehouse --size 30x30 --block 2x6 --aisle 2",
                                          "agv map generate --kind maze --size 21x21 --loops 0.1 --out maze.txt"))
    gen.add_argument("--kind", choices=("random", "warehouse", "utrap", "maze"), default="random",
                     help="random obstacles, shelf blocks with aisles, a U-shaped trap, or a maze")
    gen.add_argument("--size", default="10x10", help="ROWSxCOLS in cells")
    gen.add_argument("--density", type=unit_float, default=0.2,
                     help="obstacle share of the cells, 0 to 1, for --kind random")
    gen.add_argument("--block", default="2x4", help="shelf block ROWSxCOLS in cells for --kind warehouse")
    gen.add_argument("--aisle", type=positive_int, default=1, help="aisle width in cells for --kind warehouse")
    gen.add_argument("--docks", type=non_negative_int, default=2, help="empty dock rows top and bottom, in cells")
    gen.add_argument("--loops", type=unit_float, default=0.0,
                     help="fraction of inner walls knocked down for --kind maze, 0 to 1 (0: a perfect maze)")
    add_seed_argument(gen, "the obstacle placement")
    gen.add_argument("--out", type=Path, metavar="FILE.txt", help="map file to write (default: print to stdout)")
    gen.set_defaults(func=generate)

    show = maps.add_parser("show", help="print a map with its optimal path and length",
                           epilog=examples("agv map show paper-10", "agv map show wh.txt --png wh.png"))
    show.add_argument("map", help="map file or shipped map name")
    show.add_argument("--png", type=Path, metavar="FILE.png", help="also write a top-down picture")
    show.set_defaults(func=show_map)

    check = maps.add_parser("check", help="exit 0 when the map file (any format: .txt, .map, .pogema) is valid, 2 "
                            "with the problem otherwise",
                            epilog=examples("agv map check my-map.txt",
                                            "for f in maps/*.txt; do agv map check $f; done"))
    check.add_argument("map", help="map file")
    check.set_defaults(func=check_map)

    from agv_mujoco.maps.formats import FORMATS

    formats = tuple(FORMATS)
    imp = maps.add_parser("import", help="read a map file of another format (MovingAI .map, POGEMA string, ...) "
                          "into this project's text format",
                          epilog=examples("agv map import warehouse-10-20-10-2-1.map --out wh.txt",
                                          "agv map import wfi.txt --format pogema --out wfi-map.txt",
                                          "agv map import slam/map.yaml --cell-size 1.0 --out site.txt"))
    imp.add_argument("source", type=Path, metavar="FILE", help="map file to read")
    imp.add_argument("--format", choices=formats, help="the source's format (default: chosen by its suffix)")
    imp.add_argument("--out", type=Path, required=True, metavar="FILE",
                     help="map file to write, in the format its suffix selects (.txt: this project's)")
    add_cell_size_argument(imp)
    imp.set_defaults(func=import_map)

    exp = maps.add_parser("export", help="write any map (a shipped or benchmark name, a file, a generator spec) in "
                          "another format",
                          epilog=examples("agv map export warehouse-20x30 --format movingai --out wh.map",
                                          "agv map export wfi_warehouse --format pogema --out wfi.pogema",
                                          "agv map export warehouse-20x30 --format nav2 --out wh.yaml"))
    exp.add_argument("map", help="map spec: shipped or benchmark map name, map file, or generator spec (--seed)")
    exp.add_argument("--format", choices=formats, help="format to write (default: chosen by --out's suffix)")
    exp.add_argument("--out", type=Path, required=True, metavar="FILE",
                     help="map file to write (nav2: the .yaml, its image beside it with the same name and .pgm)")
    add_seed_argument(exp, "the layout a generator spec draws")
    add_cell_size_argument(exp)
    exp.set_defaults(func=export_map)

    mjcf = maps.add_parser("mjcf", help="export the map as a standalone MuJoCo world (MJCF and its mesh files)",
                           epilog=examples("agv map mjcf paper-10 --out world/paper10.xml",
                                           "python -m mujoco.viewer --mjcf world/paper10.xml"))
    mjcf.add_argument("map", help="map file or shipped map name")
    mjcf.add_argument("--out", type=Path, required=True, metavar="FILE.xml", help="MJCF file to write")
    add_cell_size_argument(mjcf)
    mjcf.set_defaults(func=export_world)


def _single(spec: str, physical: bool = False) -> Layout:
    source = load_map(spec, "MAP", physical)
    if not source.fixed or len(source.layouts) != 1:
        raise CLIError(f"{spec!r} is not a single map")
    return source.layouts[0]


@user_errors
def generate(args: argparse.Namespace) -> int:
    check_paths(outputs={"--out": args.out})
    rows, cols = parse_size(args.size)
    if args.kind == "random":
        layout = random_layout(rows, cols, args.density, seed=args.seed)
    elif args.kind == "utrap":
        layout = u_trap_layout(rows, cols, seed=args.seed)
    elif args.kind == "maze":
        layout = maze_layout(rows, cols, args.loops, seed=args.seed)
    else:
        layout = warehouse_layout(rows, cols, parse_size(args.block), args.aisle, args.docks, seed=args.seed)
        check_warehouse(rows, cols, parse_size(args.block), args.aisle, args.docks)
    if args.out is None:
        print(layout.to_text(), end="")
    else:
        layout.save(args.out)
        print(f"wrote {args.out}: {rows}x{cols}, density {layout.density:.3f}")
    return 0


@user_errors
def show_map(args: argparse.Namespace) -> int:
    check_paths(inputs={"MAP": map_file(args.map)}, outputs={"--png": args.png})
    layout = _single(args.map)
    path = shortest_path(layout.obstacles, layout.start, layout.goal)
    print(ascii_map(layout, path=path), end="")
    print(f"{layout.rows}x{layout.cols}, density {layout.density:.3f}, start {layout.start}, goal {layout.goal}, "
          f"optimal length {len(path) - 1}")
    if args.png is not None:
        save_png(top_down(layout, path=path), args.png)
        print(f"wrote {args.png}")
    return 0


def _loaded(path: str) -> Layout:
    from agv_mujoco.maps.formats import read_map

    try:
        return read_map(path)
    except (LayoutError, OSError) as exc:
        raise CLIError(f"MAP {path}: {error_text(exc)}") from None


@user_errors
def check_map(args: argparse.Namespace) -> int:
    layout = _loaded(args.map)
    print(f"{args.map}: valid {layout.rows}x{layout.cols} map")
    return 0


def _writer_format(out: Path, name: str | None) -> str:
    from agv_mujoco.maps.formats import format_of

    try:
        return format_of(out, name).name
    except LayoutError as exc:
        raise CLIError(f"--out {out}: {error_text(exc)} (or name one with --format)") from None


def _outputs(out: Path, name: str | None) -> dict[str, Path]:
    """The files a map write creates, by flag: a Nav2 map also writes its image beside the YAML."""
    files = {"--out": out}
    if _writer_format(out, name) == "nav2":
        files["--out's image"] = out.with_suffix(".pgm")
    return files


@user_errors
def import_map(args: argparse.Namespace) -> int:
    from agv_mujoco.maps.formats import read_map, write_map

    check_paths(inputs={"FILE": args.source}, outputs=_outputs(args.out, None))
    target = _writer_format(args.out, None)
    try:
        layout = read_map(args.source, args.cell_size, args.format)
    except LayoutError as exc:
        raise CLIError(f"FILE {args.source}: {error_text(exc)}") from None
    write_map(layout, args.out, target)
    print(f"wrote {args.out} ({target}): {layout.rows}x{layout.cols}, {int((~layout.obstacles).sum())} free cells, "
          f"start {layout.start}, goal {layout.goal}")
    return 0


@user_errors
def export_map(args: argparse.Namespace) -> int:
    from agv_mujoco.maps.formats import write_map

    args.map = sized_map(args, physical=False)
    check_paths(inputs={"MAP": map_file(args.map)}, outputs=_outputs(args.out, args.format))
    target = _writer_format(args.out, args.format)
    import numpy as np

    layout = load_map(args.map, "MAP").sample(np.random.default_rng(args.seed))
    write_map(layout, args.out, target)
    print(f"wrote {args.out} ({target}): {layout.rows}x{layout.cols}, {int((~layout.obstacles).sum())} free cells")
    return 0


@user_errors
def export_world(args: argparse.Namespace) -> int:
    args.map = sized_map(args)
    check_paths(inputs={"MAP": map_file(args.map)}, outputs={"--out": args.out})
    from agv_mujoco.worlds.mujoco.builder import export_mjcf  # MuJoCo is imported only for this subcommand

    written = export_mjcf(_single(args.map, physical=True), args.out)
    print(f"wrote {written[0]}" + (f" and {len(written) - 1} mesh files in {written[1].parent}" if written[1:] else ""))
    return 0
