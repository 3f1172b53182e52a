"""The peers' side of scripts/bench-vs-rlox.sh: PPO with matched settings in rlox 1.2.0 or
Stable-Baselines3 2.9.2, one torch thread. Prints `PEER ENV: X steps/s, final return Y`.
Usage: bench-vs-rlox.py rlox|sb3|sb3-subproc ENV STEPS SEED
`sb3-subproc` steps SB3's envs in SubprocVecEnv's worker processes (its documented way to use
more cores for the envs; one process per env); `sb3` in DummyVecEnv (in the main process).
rlox has one mode for gymnasium tasks (its GymVecEnv, a SyncVectorEnv in the main process)."""

import sys
import time

import numpy as np
import torch


def main():
    torch.set_num_threads(1)
    peer, env_id, steps, seed = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4])
    # CleanRL ppo.py's defaults, which are rlox's PPOConfig defaults: 8 envs, T 128, 4 epochs,
    # minibatch 256, lr 2.5e-4 annealed, clip 0.2, vf 0.5, entropy 0.01, grad norm 0.5.
    cfg = dict(n_envs=8, n_steps=128, n_epochs=4, batch_size=256, learning_rate=2.5e-4, clip_eps=0.2,
               vf_coef=0.5, ent_coef=0.01, max_grad_norm=0.5, gamma=0.99, gae_lambda=0.95,
               normalize_advantages=True, clip_vloss=True, anneal_lr=True)
    t0 = time.perf_counter()
    if peer == "rlox":
        import rlox

        out = rlox.Trainer("ppo", env=env_id, config=cfg, seed=seed).train(total_timesteps=steps)
        ret = float(out.get("mean_reward", float("nan")))
    elif peer in ("sb3", "sb3-subproc"):
        from stable_baselines3 import PPO
        from stable_baselines3.common.env_util import make_vec_env
        from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

        cls = SubprocVecEnv if peer == "sb3-subproc" else DummyVecEnv
        env = make_vec_env(env_id, n_envs=8, seed=seed, vec_env_cls=cls)
        m = PPO("MlpPolicy", env, n_steps=128, batch_size=256, n_epochs=4, learning_rate=lambda f: 2.5e-4 * f,
                clip_range=0.2, vf_coef=0.5, ent_coef=0.01, max_grad_norm=0.5, gamma=0.99, gae_lambda=0.95,
                policy_kwargs=dict(net_arch=[64, 64]), seed=seed, device="cpu")
        m.learn(total_timesteps=steps)
        eps = [e["r"] for e in list(m.ep_info_buffer)[-20:]]
        ret = float(np.mean(eps)) if eps else float("nan")
        env.close()
    else:
        sys.exit(f"unknown peer {peer}: rlox, sb3 or sb3-subproc")
    dt = time.perf_counter() - t0
    print(f"{peer} {env_id}: {steps / dt:.0f} steps/s, final return {ret:.1f}")


# (SubprocVecEnv's workers start by forkserver and import this file: the guard keeps them from
# running it)
if __name__ == "__main__":
    main()
