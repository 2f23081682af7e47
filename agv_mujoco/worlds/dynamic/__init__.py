"""Moving obstacles, people and forklifts, for both worlds: their routes, motion models (`traffic`), outlines
(`geometry`), the contact and near-miss ledger (`events`) and the grid world that holds them (`grid`); the physical
world's bodies are in `agv_mujoco.worlds.mujoco.movers`. The option set is `agv_mujoco.maps.dynamic.DynamicConfig`."""
