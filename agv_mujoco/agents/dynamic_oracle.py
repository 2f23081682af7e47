"""``oracle``: the best a planner can do among moving obstacles that do not react to it, because it knows their future.

Without `DynamicConfig.reactive` the people's and forklifts' trajectories depend on the episode's seed alone
(`worlds.dynamic.traffic`), so the grid world's `Traffic` can be asked where every body will be at any later step.
The oracle plans on that: a space-time A* over (cell, step) on the FULL MAP, each step a move to a neighbour or a
wait, where

- a move is forbidden when, at any of the crowd's substeps of that step, the moving AGV's outline would come within
  `CLEARANCE` of a body's (an AGV-at-fault contact, with a margin), or when the move would be refused (a body
  across the ray the move's rangefinder reads, as `DynamicGridWorld.move` refuses it);
- a wait costs one step, plus `STANDING_CONTACT_COST` when a body would touch the standing AGV in it (not the
  AGV's fault, but a push in the physical world, so it is avoided where a few steps' detour allows);
- the heuristic is the static shortest-path distance (admissible: every step costs at least 1).

``oracle_seen`` plans the same way around only the bodies its LiDAR has seen so far in the episode (a beam of a
scan ended on their outline), knowing their whole future from the first sighting, as if the others were not there:
what perfect prediction of everything sensed gives. The contacts it still has are with people and forklifts that
step out of a cross-aisle no beam could see into; no planner that acts on what it has sensed avoids those without
leaving every blind crossing alone.

``oracle`` is the optimum row of the tables among moving obstacles (the obstacle-free shortest path is the
denominator of their time ratio); either can be the expert DAgger's learned planner imitates (`runs.imitation`),
from the AGV's own observation only. Both use what no sensor gives: the full map and the obstacles' future.
"""

from __future__ import annotations

import heapq

import numpy as np

from agv_mujoco.agents.baselines import Baseline, _action_to
from agv_mujoco.maps.layout import WAIT, Cell
from agv_mujoco.maps.planning import ACTION_DELTAS, UNREACHABLE, distance_field
from agv_mujoco.worlds.dynamic.geometry import distances, ray_hits
from agv_mujoco.worlds.dynamic.grid import AXIS_ANGLES, SENSOR_OFFSET
from agv_mujoco.worlds.dynamic.traffic import SUBSTEPS

CLEARANCE = 0.1
"""Metres the moving AGV's outline keeps from every body's: a margin for the physical AGV, whose moves do not take
exactly one step."""
STANDING_CONTACT_COST = 20.0
"""Extra cost of a step in which a body touches the standing AGV."""
SLACK_STEPS = 40
"""The search looks this many steps beyond four times the static distance before it gives up (and waits)."""
NEAR = 2.5
"""Metres between the AGV's and a body's centres beyond which no contact is possible (outlines are < 1.3 m)."""


class OracleBaseline(Baseline):
    name = "oracle"
    uses = "the full map and the moving obstacles' future trajectories"

    def start_episode(self, env) -> None:
        super().start_episode(env)
        world = env.world
        if getattr(world, "traffic", None) is None:
            raise ValueError(f"the {self.name} baseline plans on the moving obstacles' trajectories: use a map "
                             "with them (--dynamic)")
        if world.dynamic.reactive:
            raise ValueError(f"the {self.name} baseline needs non-reactive obstacles (reactive=false): a reactive "
                             "crowd's future depends on the AGV")
        self.dist = distance_field(env.layout.obstacles, env.layout.goal)
        self.plan: list[tuple[Cell, int]] = []
        self._steps: dict[tuple[Cell, Cell, int], float] = {}
        self.known = np.ones(world.traffic.bodies, dtype=bool)
        """The bodies planned around: all of them (the ``oracle_seen`` subclass: those seen so far)."""

    def act(self, obs, mode="greedy", rng=None, tau=None, action_mask=None) -> int:
        cell, now = self.cell, self.env.world.steps
        if len(self.plan) < 2 or self.plan[0] != (cell, now):
            self.plan = self._search(cell, now)
        if len(self.plan) < 2:
            return WAIT
        self.plan.pop(0)
        nxt = self.plan[0][0]
        return WAIT if nxt == cell else _action_to(cell, nxt)

    def _search(self, start: Cell, t0: int) -> list[tuple[Cell, int]]:
        """The cheapest (cell, step) sequence from `start` at step `t0` to the goal ([] when none within reach)."""
        goal, dist = self.env.layout.goal, self.dist
        rows, cols = dist.shape
        limit = t0 + 4 * int(dist[start]) + SLACK_STEPS
        best = {(start, t0): 0.0}
        parent: dict[tuple[Cell, int], tuple[Cell, int] | None] = {(start, t0): None}
        frontier = [(float(dist[start]), 0.0, start, t0)]
        while frontier:
            _, g, cell, t = heapq.heappop(frontier)
            if g > best[(cell, t)]:
                continue
            if cell == goal:
                node, path = (cell, t), []
                while node is not None:
                    path.append(node)
                    node = parent[node]
                return path[::-1]
            if t >= limit:
                continue
            for dr, dc in (*ACTION_DELTAS, (0, 0)):
                nxt = (cell[0] + dr, cell[1] + dc)
                if not (0 <= nxt[0] < rows and 0 <= nxt[1] < cols) or dist[nxt] == UNREACHABLE:
                    continue
                cost = self._step_cost(cell, nxt, t)
                key, g2 = (nxt, t + 1), g + cost
                if np.isfinite(cost) and g2 < best.get(key, np.inf):
                    best[key], parent[key] = g2, (cell, t)
                    heapq.heappush(frontier, (g2 + float(dist[nxt]), g2, nxt, t + 1))
        return []

    def _step_cost(self, a: Cell, b: Cell, t: int) -> float:
        """What the step from `a` to `b` (a == b: a wait) starting at step `t` costs (inf: forbidden)."""
        key = (a, b, t)
        if key not in self._steps:
            self._steps[key] = self._price(a, b, t)
        return self._steps[key]

    def _price(self, a: Cell, b: Cell, t: int) -> float:
        traffic, layout, known = self.env.world.traffic, self.env.layout, self.known
        if not known.any():
            return 1.0
        kinds, half = traffic.kinds[known], traffic.half[known]
        (xa, ya), (xb, yb) = layout.centre(a), layout.centre(b)
        moving = a != b
        if moving:
            xy, yaw = traffic.poses(t)
            axis = _action_to(a, b)
            hit = ray_hits((xa, ya), AXIS_ANGLES[axis:axis + 1], kinds, xy[known], yaw[known], half, SENSOR_OFFSET)
            if hit[0] < layout.cell_size:
                return np.inf
        margin = CLEARANCE if moving else 0.0
        touched = False
        for j in range(1, SUBSTEPS + 1):
            f = j / SUBSTEPS
            xy, yaw = traffic.poses(t + f)
            xy, yaw = xy[known], yaw[known]
            point = (xa + f * (xb - xa), ya + f * (yb - ya))
            if np.hypot(xy[:, 0] - point[0], xy[:, 1] - point[1]).min() > NEAR:
                continue
            if (distances(point, kinds, xy, yaw, half) <= margin).any():
                if moving:
                    return np.inf
                touched = True
        return 1.0 + (STANDING_CONTACT_COST if touched else 0.0)


class SeenOracleBaseline(OracleBaseline):
    name = "oracle_seen"
    uses = "the full map and the future trajectories of the moving obstacles the LiDAR has seen"

    def start_episode(self, env) -> None:
        super().start_episode(env)
        self.known[:] = False

    def act(self, obs, mode="greedy", rng=None, tau=None, action_mask=None) -> int:
        seen = self.known | _in_scan(self.env.world)
        if (seen != self.known).any():  # a new body: every price and the plan change
            self.known, self._steps, self.plan = seen, {}, []
        return super().act(obs, mode, rng, tau, action_mask)


def _in_scan(world) -> np.ndarray:
    """(B,) True for each body a beam of the world's latest scan ended on."""
    scan, traffic = world.last_scan, world.traffic
    xy, yaw = traffic.poses(world.steps)
    out = np.zeros(traffic.bodies, dtype=bool)
    for k in range(traffic.bodies):
        one = slice(k, k + 1)
        hits = ray_hits(scan.origin, scan.angles, traffic.kinds[one], xy[one], yaw[one], traffic.half[one])
        out[k] = bool(np.any(np.isclose(hits, scan.ranges, rtol=0.0, atol=1e-6)))
    return out
