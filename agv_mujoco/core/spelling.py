"""British and American spellings of one word as the same choice: ``prioritized`` names the planner
``prioritised``, ``color`` the option ``colour``.

Why: a user types the spelling of their own English; refusing a planner, a flag value or a config value because
of it is an error that teaches nothing.  The project keeps one canonical spelling per name (the one it was given)
and maps the other to it wherever a name is chosen from a fixed set: the CLI's choices
(`agv_mujoco.cli.common.choice_argument`), registries (`agv_mujoco.fleet.planners.make_planner`) and the
string choices of config fields given as text (``--set replay=prioritised``, `agv_mujoco.core.typed_config`).
"""

from __future__ import annotations

from collections.abc import Iterable

STEMS: tuple[tuple[str, str], ...] = (
    ("prioritis", "prioritiz"), ("localis", "localiz"), ("normalis", "normaliz"), ("optimis", "optimiz"),
    ("visualis", "visualiz"), ("initialis", "initializ"), ("colour", "color"), ("behaviour", "behavior"),
    ("centre", "center"),
)
"""(British, American) stems of the words whose spelling differs; a name containing one has the other spelling
too.  A table, not suffix rules: rules such as -ise -> -ize would also turn ``noise`` into ``noize``."""


def spelling_variants(name: str) -> set[str]:
    """`name` and every name that differs from it only by the British/American spelling of its words."""
    found = {name}
    for british, american in STEMS:
        found |= {variant.replace(british, american) for variant in found}
        found |= {variant.replace(american, british) for variant in found}
    return found


def canonical_choice(value: str, choices: Iterable[str]) -> str | None:
    """The entry of `choices` that `value` spells (itself, or its other spelling), None when there is none."""
    choices = list(choices)
    if value in choices:
        return value
    matches = [choice for choice in choices if value in spelling_variants(choice)]
    return matches[0] if len(matches) == 1 else None


def aliases(choices: Iterable[str]) -> dict[str, str]:
    """Other spelling -> canonical choice, for the choices that have one (what `--help` lists)."""
    choices = list(choices)
    return {variant: choice for choice in choices for variant in sorted(spelling_variants(choice))
            if variant != choice and variant not in choices}
