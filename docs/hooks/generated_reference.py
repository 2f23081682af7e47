"""MkDocs hook: reference pages generated from the code when the site is built, so they cannot drift from it.

- `<!-- agv-help: all -->` becomes one section per command and subcommand (`agv train`, `agv map generate`, ...),
  each with that parser's `--help`; `<!-- agv-help: map generate -->` becomes one command's help alone.
- `<!-- agv-config: agv_mujoco.agents.dqn.DQNConfig -->` becomes a table of that dataclass's fields: name, type
  (as annotated, so it shows the range, e.g. `PositiveFloat`), default, and the field's docstring;
  `<!-- agv-config: agv_mujoco.agents.dqn.DQNConfig learner -->` names each field by the dotted key
  ``--set`` takes (`learner.lr`).

A flag, subcommand or field added to the code appears on the next build; a marker naming something that no longer
exists fails the build (`mkdocs build --strict`, tests/test_docs.py).
"""

from __future__ import annotations

import argparse
import ast
import dataclasses
import importlib
import inspect
import os
import re
import textwrap
from collections.abc import Iterator

HELP_MARKER = re.compile(r"^<!-- agv-help: ([a-z][a-z0-9 -]*?) -->$", re.MULTILINE)
CONFIG_MARKER = re.compile(r"^<!-- agv-config: ([A-Za-z_][\w.]*)(?: ([a-z_]+))? -->$", re.MULTILINE)
HELP_WIDTH = "110"  # argparse wraps to $COLUMNS; a fixed width keeps the built page the same on every machine


def children(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    """The subcommands of `parser`, in the order the CLI declares them."""
    actions = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    return dict(actions[0].choices) if actions else {}


def commands(parser: argparse.ArgumentParser,
             words: tuple[str, ...] = ()) -> Iterator[tuple[tuple[str, ...], argparse.ArgumentParser]]:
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


def expand_help(markdown: str) -> str:
    os.environ["COLUMNS"] = HELP_WIDTH
    from agv_mujoco.cli import build_parser

    root = build_parser()

    def expand(match: re.Match[str]) -> str:
        if match.group(1) == "all":
            return "\n\n".join(f"## `agv {' '.join(words)}`\n\n{help_block(sub)}" for words, sub in commands(root))
        return help_block(subparser(root, match.group(1).split()))

    return HELP_MARKER.sub(expand, markdown)


def field_notes(cls: type) -> dict[str, tuple[str, str]]:
    """Field name -> (annotation as written, docstring) from the class's source."""
    tree = ast.parse(textwrap.dedent(inspect.getsource(cls)))
    body = tree.body[0].body
    notes = {}
    for i, node in enumerate(body):
        if isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            doc = ""
            following = body[i + 1] if i + 1 < len(body) else None
            if isinstance(following, ast.Expr) and isinstance(following.value, ast.Constant) \
                    and isinstance(following.value.value, str):
                doc = " ".join(following.value.value.split())
            notes[node.target.id] = (ast.unparse(node.annotation), doc)
    return notes


def default_text(field: dataclasses.Field) -> str:
    if field.default is not dataclasses.MISSING:
        return f"`{field.default!r}`"
    if field.default_factory is not dataclasses.MISSING:
        factory = field.default_factory
        return f"`{factory.__name__}()`" if isinstance(factory, type) and dataclasses.is_dataclass(factory) \
            else f"`{factory()!r}`"
    return "required"


def cell(text: str) -> str:
    return text.replace("|", "\\|")


def config_table(path: str, section: str | None = None) -> str:
    module_name, _, name = path.rpartition(".")
    cls = getattr(importlib.import_module(module_name), name)
    if not dataclasses.is_dataclass(cls):
        raise ValueError(f"{path} is not a dataclass (a marker in the config reference)")
    notes = field_notes(cls)
    rows = ["| field | type | default | meaning |", "| --- | --- | --- | --- |"]
    for field in dataclasses.fields(cls):
        annotation, doc = notes.get(field.name, (str(field.type), ""))
        key = f"{section}.{field.name}" if section else field.name
        rows.append(f"| `{key}` | `{cell(annotation)}` | {cell(default_text(field))} | {cell(doc)} |")
    return "\n".join(rows)


def on_page_markdown(markdown: str, page, config, files) -> str:
    if "agv-help:" in markdown:
        markdown = expand_help(markdown)
    if "agv-config:" in markdown:
        markdown = CONFIG_MARKER.sub(lambda match: config_table(match.group(1), match.group(2)), markdown)
    return markdown
