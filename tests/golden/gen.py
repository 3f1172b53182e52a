#!/usr/bin/env python3
"""Records Gymnasium 1.4.0 episodes as golden files for pgae's parity tests.

Run in a virtual environment with `gymnasium==1.4.0` (and `mujoco==3.17.0` for the MuJoCo
envs):  python tests/golden/gen.py   (writes tests/golden/*.json). CI never runs this; the
Rust tests replay the committed files: reset with the recorded seed, apply the recorded
actions, and compare observations, rewards and flags exactly.
"""
import json
import pathlib
import sys

import gymnasium as gym
import numpy as np

OUT = pathlib.Path(__file__).parent


def record(env_id, seed, policy, max_steps=None):
    env = gym.make(env_id)
    obs, _ = env.reset(seed=seed)
    ep = {"seed": seed, "reset_obs": obs.astype(np.float64).tolist(), "steps": []}
    n = 0
    while True:
        action = policy(obs)
        obs, reward, terminated, truncated, _ = env.step(action)
        a = action.tolist() if isinstance(action, np.ndarray) else int(action)
        ep["steps"].append({
            "action": a,
            "obs": obs.astype(np.float64).tolist(),
            "reward": float(reward),
            "terminated": bool(terminated),
            "truncated": bool(truncated),
        })
        n += 1
        if terminated or truncated or (max_steps and n >= max_steps):
            break
    return ep


def classic():
    rng = np.random.default_rng(1234)
    episodes = {}
    # CartPole: random pushes (short episodes ending in termination) and a balancing
    # heuristic (long episodes, truncated at 500).
    episodes["CartPole-v1"] = [
        record("CartPole-v1", 0, lambda o: int(rng.integers(2))),
        record("CartPole-v1", 42, lambda o: int(rng.integers(2))),
        record("CartPole-v1", 7, lambda o: int(o[2] + 0.5 * o[3] > 0)),
    ]
    # Pendulum: torques beyond the ±2 bound exercise the clipping.
    episodes["Pendulum-v1"] = [
        record("Pendulum-v1", s, lambda o: rng.uniform(-2.5, 2.5, size=(1,)).astype(np.float32))
        for s in (0, 3)
    ]
    # MountainCarContinuous: energy pumping reaches the goal (termination); random actions
    # beyond ±1 run into the time limit.
    episodes["MountainCarContinuous-v0"] = [
        record("MountainCarContinuous-v0", 5,
               lambda o: np.array([1.3 if o[1] >= 0 else -1.3], dtype=np.float32)),
        record("MountainCarContinuous-v0", 11,
               lambda o: rng.uniform(-1.2, 1.2, size=(1,)).astype(np.float32)),
    ]
    rng_ref = {str(s): np.random.default_rng(s).random(3).tolist() for s in (0, 42, 2**40 + 5)}
    (OUT / "classic.json").write_text(json.dumps(
        {"gymnasium": gym.__version__, "numpy": np.__version__, "default_rng_random3": rng_ref,
         "episodes": episodes}))


def mujoco():
    """Hopper/Walker2d/HalfCheetah/Ant-v5: seeded resets (uniform and standard-normal noise),
    random actions (some beyond the ±1 control range, which MuJoCo clamps), episodes up to
    `steps` long, plus NumPy's standard_normal stream for the ziggurat port."""
    import mujoco as mj
    rng = np.random.default_rng(99)
    spec = {"Hopper-v5": (3, 150), "Walker2d-v5": (3, 150), "HalfCheetah-v5": (2, 120),
            "Ant-v5": (2, 60)}
    episodes = {}
    for env_id, (n, steps) in spec.items():
        dim = gym.make(env_id).action_space.shape
        episodes[env_id] = [
            record(env_id, 10 * k + 1,
                   lambda o: rng.uniform(-1.2, 1.2, size=dim).astype(np.float32), steps)
            for k in range(n)
        ]
    normals = {str(s): np.random.default_rng(s).standard_normal(2000).tolist() for s in (0, 7)}
    (OUT / "mujoco.json").write_text(json.dumps(
        {"gymnasium": gym.__version__, "mujoco": mj.__version__, "numpy": np.__version__,
         "standard_normal2000": normals, "episodes": episodes}))


if __name__ == "__main__":
    which = sys.argv[1:] or ["classic", "mujoco"]
    if "classic" in which:
        classic()
    if "mujoco" in which:
        mujoco()
