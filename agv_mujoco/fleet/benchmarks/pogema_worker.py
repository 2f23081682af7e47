"""Replays action logs in POGEMA 1.4 and reports its own counts; run under POGEMA's interpreter, by file path.

Reads a JSON list of runs on stdin (map string, seed, agents, steps, POGEMA actions per step, our positions per
step), builds each environment exactly as POGEMA's lifelong warehouse benchmark does (``on_target="restart"``,
``collision_system="soft"``, ``observation_type="POMAPF"``, ``max_episode_steps`` = steps, the default
``obs_radius``), and prints one JSON list: POGEMA's ``avg_throughput``, the goals it counted, the first step at
which an agent stood elsewhere than our log says, and (with ``"trace": true``) every agent's goal after every step.
Imports nothing from agv_mujoco: this interpreter has POGEMA's pinned gymnasium and numpy, not the project's.
"""

import json
import sys


def cells(xys):
    return [[int(x), int(y)] for x, y in xys]


def replay_one(spec):
    from pogema import GridConfig, pogema_v0

    config = GridConfig(map=spec["map"], num_agents=spec["agents"], seed=spec["seed"], on_target="restart",
                        max_episode_steps=spec["steps"], observation_type="POMAPF", collision_system="soft")
    env = pogema_v0(grid_config=config)
    env.reset(seed=spec["seed"])
    first_difference, goals, throughput, trace = None, 0, None, []
    starts = cells(env.unwrapped.grid.get_agents_xy(ignore_borders=True))
    first_goals = cells(env.unwrapped.grid.get_targets_xy(ignore_borders=True))
    for step, actions in enumerate(spec["actions"], start=1):
        _, rewards, _, truncated, infos = env.step(list(actions))
        goals += int(sum(rewards))
        positions = cells(env.unwrapped.grid.get_agents_xy(ignore_borders=True))
        if first_difference is None and positions != spec["positions"][step - 1]:
            first_difference = step
        if spec.get("trace"):
            trace.append(cells(env.unwrapped.grid.get_targets_xy(ignore_borders=True)))
        if "metrics" in infos[0]:
            throughput = infos[0]["metrics"]["avg_throughput"]
    return {"throughput": float(throughput), "goals": goals, "first_difference": first_difference, "starts": starts,
            "first_goals": first_goals, "goal_trace": trace}


def main():
    specs = json.loads(sys.stdin.read())
    print(json.dumps([replay_one(spec) for spec in specs]))


if __name__ == "__main__":
    main()
