"""`DynamicConfig`: the one option set of the moving obstacles (people and forklifts) a map's aisles can hold.

It lives with the maps because it travels with the map spec: ``warehouse:20x30+dynamic:people=4,forklifts=1,
speed=1.2,reactive=false`` (what ``--dynamic people=4,...`` appends), so every command, run config, report and
resume that records the map spec records the obstacles too, and both worlds and the fleet read them from one place.
``SPEC+dynamic`` alone takes every default. Without the suffix there are no moving obstacles and nothing changes.

The motion models that move them are in `agv_mujoco.worlds.dynamic`; docs/explanation/dynamic.md explains them.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields

from agv_mujoco.core.typed_config import (
    ConfigError,
    NonNegativeFloat,
    NonNegativeInt,
    PositiveFloat,
    PositiveInt,
    build_config,
    check_fields,
    parse_assignments,
)

SUFFIX = "+dynamic"
"""What separates a map spec from its moving obstacles' options."""
MAX_FORKLIFT_SPEED = 2.0
"""Forklifts drive at up to 2 m/s (a warehouse's usual speed limit for them)."""


@dataclass(frozen=True)
class DynamicConfig:
    """People and forklifts in the aisles; the defaults are the issue's scenario (4 people, 1 forklift)."""

    people: NonNegativeInt = 4
    """Pedestrians (pickers) walking between pick locations (free cells beside a shelf) along the aisles."""
    forklifts: NonNegativeInt = 1
    """Forklifts driving back and forth on a route along the longest straight aisles; they never yield."""
    speed: PositiveFloat = 1.2
    """The pedestrians' preferred walking speed (m/s); ORCA slows or turns them to avoid each other."""
    forklift_speed: PositiveFloat = MAX_FORKLIFT_SPEED
    """The forklifts' cruising speed (m/s), at most `MAX_FORKLIFT_SPEED`."""
    reactive: bool = False
    """True: the pedestrians avoid the AGV too (it is an agent of their ORCA crowd). False: they ignore it, so the
    obstacles' trajectories depend on the seed alone and both worlds see the same ones."""
    dwell: NonNegativeFloat = 3.0
    """Seconds a pedestrian stands at a pick location before walking to the next one."""
    near_miss: PositiveFloat = 0.5
    """A near miss: the AGV's and an obstacle's outlines closer than this (m)."""
    contact_reward: float = -20.0
    """Eq. 3's extra term r5: added (before rho) when the AGV starts a contact it is at fault for (it was moving).
    Twice the generalist's goal reward and four times the paper's obstacle penalty: a contact must cost more than
    the waits that avoid it (a wait costs the r1 of not getting closer and r4), or a learner drives on."""
    near_miss_reward: float = -2.0
    """... and this when it enters an obstacle's near-miss zone (the closest distance falls under `near_miss`)."""
    memory_decay: PositiveFloat = 0.5
    """The memory observation's evidence decay per step (`envs.memory`): past hits and free passes of a cell are
    multiplied by it before each scan is added, so a cell's latest readings decide whether it is occupied (a person
    who walked on leaves a free cell again), while a cell out of view keeps what was last seen there. 1 keeps
    the plain counts of the static world."""
    horizon: PositiveInt = 3
    """The fleet's classical planners treat a cell sensed occupied by a moving obstacle as blocked this many steps."""
    step_seconds: PositiveFloat | None = None
    """Seconds of obstacle motion per AGV step (one move's duration); None: the nominal one-cell move of the
    physical AGV for the map's cell size (1.43 s on 1 m cells, `step_duration`)."""

    def __post_init__(self) -> None:
        check_fields(self)
        if self.forklift_speed > MAX_FORKLIFT_SPEED:
            raise ValueError(f"forklift_speed must be at most {MAX_FORKLIFT_SPEED} m/s, got {self.forklift_speed}")
        if self.memory_decay > 1:
            raise ValueError(f"memory_decay must be in (0, 1], got {self.memory_decay}")

    @property
    def bodies(self) -> int:
        return self.people + self.forklifts

    def to_dict(self) -> dict:
        return asdict(self)

    def to_text(self) -> str:
        """The options that differ from the defaults, as ``key=value,...`` (what `parse_dynamic` reads back)."""
        default = DynamicConfig()
        changed = [f.name for f in fields(self) if getattr(self, f.name) != getattr(default, f.name)]
        return ",".join(f"{name}={_show(getattr(self, name))}" for name in changed)


def _show(value: object) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if value is None:
        return "null"
    return f"{value:g}" if isinstance(value, float) else str(value)


def step_duration(cell_size: float, max_speed: float = 1.2, max_accel: float = 2.0) -> float:
    """Seconds of a rest-to-rest one-cell move on the physical AGV's braking profile (its default speed limits):
    what one grid step lasts for the moving obstacles."""
    if cell_size >= max_speed * max_speed / max_accel:
        return cell_size / max_speed + max_speed / max_accel
    return 2 * (cell_size / max_accel) ** 0.5


def parse_dynamic(text: str, where: str = "--dynamic") -> DynamicConfig:
    """``people=4,forklifts=1,speed=1.2,reactive=false`` (any subset, empty for the defaults) -> `DynamicConfig`;
    a bad key or value raises `ConfigError` naming `where`."""
    items = [item for item in text.split(",") if item.strip()]
    return build_config(DynamicConfig, parse_assignments(items, where), where)


def split_dynamic(spec: str) -> tuple[str, DynamicConfig | None]:
    """``"warehouse:20x30+dynamic:people=4"`` -> ``("warehouse:20x30", DynamicConfig(people=4))``; a spec without
    the suffix -> ``(spec, None)``."""
    base, sep, tail = spec.rpartition(SUFFIX)
    if not sep or (tail and not tail.startswith(":")):
        return spec, None
    try:
        return base, parse_dynamic(tail[1:], f"map spec {spec!r}")
    except ConfigError as exc:
        raise ValueError(str(exc)) from None


def with_dynamic(spec: str, config: DynamicConfig | None) -> str:
    """`spec` carrying `config` as its suffix (replacing any it had); `spec` without one for None."""
    base, _ = split_dynamic(spec)
    if config is None:
        return base
    text = config.to_text()
    return f"{base}{SUFFIX}:{text}" if text else f"{base}{SUFFIX}"
