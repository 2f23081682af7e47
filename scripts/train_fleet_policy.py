"""A fleet policy trained with parameter sharing on the project's DQN core (issue 15, item 6).

    python scripts/train_fleet_policy.py [--agvs 8] [--steps 20000] [--seed 0] [--out runs/fleet-shared-8.pt]

One `DQNLearner` member (the `bper` preset) learns from every AGV of a `FleetGrid` at once, the AGVs being its N
envs (one update per fleet step on the shared buffer): each AGV acts on its own
observation (Eq. 2 with the other AGVs as obstacles, plus the "position" extension so one map's goals can be told
apart), every AGV's transition goes into the one replay buffer, and an arrival at a goal ends that AGV's transition
(the next task starts a new one).  The schedules (epsilon, tau) advance every `--segment` fleet steps, the "episode"
of a lifelong run.  The saved file is an ordinary policy: ``agv fleet --policy FILE`` runs it on every AGV.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from agv_mujoco.agents import DQNLearner, preset
from agv_mujoco.agents.policy import save_checkpoint
from agv_mujoco.fleet import FleetGrid
from agv_mujoco.fleet.planners.learned import fleet_observations
from agv_mujoco.maps import load_named
from agv_mujoco.mdp import N_ACTIONS, MDPConfig, observation_dim


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--map", default="warehouse-20x30")
    parser.add_argument("--agvs", type=int, default=8)
    parser.add_argument("--steps", type=int, default=20000, help="fleet steps (each gives one transition per AGV)")
    parser.add_argument("--segment", type=int, default=200, help="fleet steps per schedule update")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=Path("runs/fleet-shared-8.pt"))
    args = parser.parse_args()
    layout = load_named(args.map)
    mdp_config = MDPConfig(observation_extension="position")
    config = preset("bper")
    learner = DQNLearner(config, observation_dim(mdp_config), N_ACTIONS, args.seed)  # one member, N = the AGVs
    fleet = FleetGrid(layout, args.agvs, seed=args.seed, mdp_config=mdp_config)
    obs = fleet_observations(fleet, mdp_config)
    began, returns, tasks = time.perf_counter(), 0.0, 0
    for step in range(1, args.steps + 1):
        actions = learner.act(obs[None])[0][0]
        result = fleet.step(actions)
        next_obs = fleet_observations(fleet, mdp_config)
        learner.observe(obs[None], actions[None], result.rewards[None], next_obs[None], result.arrived[None])
        obs = next_obs
        returns += float(result.rewards.sum())
        tasks += int(result.arrived.sum())
        if step % args.segment == 0:
            learner.end_episode(0, returns / args.agvs)
            print(f"step {step}: tasks {tasks} in the last {args.segment} steps, conflicts so far "
                  f"{fleet.metrics.conflicts}, {time.perf_counter() - began:.0f} s", flush=True)
            returns, tasks = 0.0, 0
    save_checkpoint(args.out, learner.online.member_state_dict(0), learner.spec, config, mdp_config.to_dict(),
                    learner.members[0].temperature.value, {"fleet_training": {**vars(args), "out": str(args.out)}})
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
