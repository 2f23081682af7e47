"""MkDocs hook: the command-line reference is each command's own `--help`, generated when the site is built.

`<!-- agv-help: all -->` on a page becomes one section per command and subcommand (`agv train`, `agv map generate`,
...), each with that parser's help; `<!-- agv-help: map generate -->` becomes one command's help alone.  So the
reference cannot drift from the code: a flag or a subcommand added to the CLI appears on the next build, and a
marker naming a command that no longer exists fails the build (`mkdocs build --strict`, tests/test_docs.py).
"""

from __future__ import annotations

import argparse
import os
import re
from collections.abc import Iterator

MARKER = re.compile(r"^<!-- agv-help: ([a-z][a-z0-9 -]*?) -->$", re.MULTILINE)
HELP_WIDTH = "110"  # argparse wraps to $COLUMNS; a fixed width keeps the built page the same on every machine


def children(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    """The subcommands of `parser`, in the order the CLI declares them."""
    actions = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    return dict(actions[0].choices) if actions else {}


def commands(parser: argparse.ArgumentParser, words: tuple[str, ...] = ()) -> Iterator[tuple[tuple[str, ...],
                                                                                             argparse.ArgumentParser]]:
    """Every command below `parser`, depth first: (its words after `agv`, its parser)."""
    for word, sub in children(parser).items():
        yield (*words, word), sub
        yield from commands(sub, (*words, word))


def subparser(parser: argparse.ArgumentParser, words: list[str]) -> argparse.ArgumentParser:
    for word in words:
        found = children(parser)
        if word not in found:
            raise ValueError(f"agv {' '.join(words)}: no such command (a marker in the CLI reference)")
        parser = found[word]
    return parser


def help_block(parser: argparse.ArgumentParser) -> str:
    return f"```text\n{parser.format_help().rstrip()}\n```"


def on_page_markdown(markdown: str, page, config, files) -> str:
    if "agv-help:" not in markdown:
        return markdown
    os.environ["COLUMNS"] = HELP_WIDTH
    from agv_mujoco.cli import build_parser

    root = build_parser()

    def expand(match: re.Match[str]) -> str:
        if match.group(1) == "all":
            return "\n\n".join(f"## `agv {' '.join(words)}`\n\n{help_block(sub)}" for words, sub in commands(root))
        return help_block(subparser(root, match.group(1).split()))

    return MARKER.sub(expand, markdown)
