"""Golden games for tests/integration/microrts_parity.rs, recorded with gym-microrts' own Python env.

gym-microrts 0.6.0 (the PyPI sdist, installed with --no-deps --ignore-requires-python) runs
on Python 3.11 with gym 0.26.2, JPype1 1.8.1 and numpy; its `MicroRTSGridModeVecEnv` drives
the same microrts.jar pgae uses. `bash scripts/golden-microrts.sh` sets that up in
~/.cache/pgae/venv-microrts and runs this file.

Each game: fixed map, bots and max_steps; the agent plays uniformly random *valid* actions
(numpy RandomState(seed)): per source cell an action type among the valid ones, then each
parameter among its valid values (0 where none is valid). Recorded per env and step: the
observation as the 5 plane values per cell (the argmax of each one-hot group), the cells
with a nonzero mask and their 78 mask bits (hex), the actions sent, the 6 raw rewards and
the done flag. The Rust test replays the actions and must reproduce every number exactly.
"""
import json
import sys

import numpy as np
from gym_microrts import microrts_ai
from gym_microrts.envs.vec_env import MicroRTSGridModeVecEnv

PLANES = [5, 5, 3, 8, 6]
COMPONENTS = [6, 4, 4, 4, 4, 7, 49]
BOTS = {"WorkerRush": microrts_ai.workerRushAI, "PassiveAI": microrts_ai.passiveAI,
        "LightRush": microrts_ai.lightRushAI}

GAMES = [
    # A rush that ends the game (termination) and a passive bot the cut ends (truncation).
    dict(name="8x8", map="maps/8x8/basesWorkers8x8.xml", bots=["WorkerRush", "PassiveAI"],
         max_steps=400, steps=600, seed=1),
    dict(name="16x16", map="maps/16x16/basesWorkers16x16.xml", bots=["LightRush", "WorkerRush"],
         max_steps=2000, steps=200, seed=2),
    # Self-play: one game the agent plays as both players (envs 0 and 1, player 0 then
    # player 1), beside a bot env (env 2), as gym-microrts orders them; cut at 300 steps.
    dict(name="8x8-selfplay", map="maps/8x8/basesWorkers8x8.xml", selfplay=1, bots=["WorkerRush"],
         max_steps=300, steps=450, seed=3),
]


def planes(obs_env):
    """(H, W, 27) one-hot -> 'ddddd' per cell (checks one-hot-ness)."""
    h, w, c = obs_env.shape
    flat = obs_env.reshape(h * w, c)
    out, off = [], 0
    groups = []
    for p in PLANES:
        g = flat[:, off:off + p]
        assert (g.sum(1) == 1).all(), "not one-hot"
        groups.append(g.argmax(1))
        off += p
    return "".join("".join(str(int(groups[k][i])) for k in range(5)) for i in range(h * w))


def mask_hex(bits):
    v = 0
    for i, b in enumerate(bits):
        if b:
            v |= 1 << i
    return format(v, "x")


def play(g):
    rng = np.random.RandomState(g["seed"])
    env = MicroRTSGridModeVecEnv(num_selfplay_envs=2 * g.get("selfplay", 0),
                                 num_bot_envs=len(g["bots"]),
                                 max_steps=g["max_steps"], ai2s=[BOTS[b] for b in g["bots"]],
                                 map_paths=[g["map"]],
                                 reward_weight=np.array([10.0, 1.0, 1.0, 0.2, 1.0, 4.0]))
    n, cells = env.num_envs, env.height * env.width
    obs = env.reset()
    rec = dict(g, height=env.height, width=env.width, reset_obs=[planes(o) for o in obs],
               steps=[])
    for t in range(g["steps"]):
        mask = env.get_action_mask()            # (n, cells, 78); also sets source_unit_mask
        source = env.source_unit_mask           # (n, cells)
        acts = np.zeros((n, cells, 7), dtype=np.int32)
        step = dict(mask=[], actions=[])
        for e in range(n):
            step["mask"].append([[int(c), mask_hex(mask[e, c])] for c in range(cells)
                                 if mask[e, c].any()])
            sent = []
            for c in np.flatnonzero(source[e]):
                m = mask[e, c]
                off = np.cumsum([0] + COMPONENTS)
                a = np.zeros(7, dtype=np.int32)
                for k in range(7):
                    valid = np.flatnonzero(m[off[k]:off[k + 1]])
                    if len(valid):
                        a[k] = rng.choice(valid)
                acts[e, c] = a
                sent.append([int(c)] + [int(x) for x in a])
            step["actions"].append(sent)
            step.setdefault("source", []).append([int(c) for c in np.flatnonzero(source[e])])
        obs, _, done, infos = env.step(acts)
        step["obs"] = [planes(o) for o in obs]
        step["raw_reward"] = [[float(x) for x in info["raw_rewards"]] for info in infos]
        step["done"] = [bool(d) for d in done]
        rec["steps"].append(step)
    env.vec_client.close()
    return rec


if __name__ == "__main__":
    out = sys.argv[1] if len(sys.argv) > 1 else "tests/golden/microrts.json"
    games = [play(g) for g in GAMES]
    with open(out, "w") as f:
        json.dump(dict(source="gym-microrts 0.6.0 MicroRTSGridModeVecEnv (tests/golden/gen_microrts.py)",
                       games=games), f, separators=(",", ":"))
    for g in games:
        dones = sum(sum(s["done"]) for s in g["steps"])
        wins = sum(1 for s in g["steps"] for r in s["raw_reward"] if r[0] != 0)
        envs = 2 * g.get("selfplay", 0) + len(g["bots"])
        print(f"{g['name']}: {len(g['steps'])} steps x {envs} envs, {dones} dones, {wins} decided")
