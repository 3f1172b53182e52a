"""The gridnet PPO minibatch update in PyTorch, as gym-microrts' `ppo_gridnet.py` builds it
(its Agent: encoder, actor deconvs, critic; CategoricalMasked over the 7 components per cell;
clipped surrogate with value clipping, entropy 0.01, value 0.5, gradient norm 0.5, Adam
eps 1e-5), timed on the CPU. Run by scripts/bench-gridnet.sh beside pgae's example.

usage: python gridnet_torch.py SIZE MINIBATCH REPS [ENVS]
"""
import sys
import time

import numpy as np
import torch
import torch.nn as nn


class Transpose(nn.Module):
    def __init__(self, perm):
        super().__init__()
        self.perm = perm

    def forward(self, x):
        return x.permute(self.perm)


def layer_init(layer, std=np.sqrt(2), bias_const=0.0):
    torch.nn.init.orthogonal_(layer.weight, std)
    torch.nn.init.constant_(layer.bias, bias_const)
    return layer


def levels_for(side):
    """pgae's depth for a map (ppo::gridnet::GridnetShape): min(4, floor(log2(side)))."""
    return max(1, min(4, side.bit_length() - 1))


class Agent(nn.Module):
    """gym-microrts' ppo_gridnet Agent on 16x16; on other maps the same layers with the depth
    pgae gives the map (8x8: three levels 27-32-64-128, no padding), so both sides of the
    benchmark run the same network."""

    def __init__(self, h, w):
        super().__init__()
        levels = levels_for(min(h, w))
        unit = 2 ** levels
        assert h % unit == 0 and w % unit == 0, "benchmark maps need no padding"
        chans = [27, 32, 64, 128, 256][: levels + 1]
        enc = [Transpose((0, 3, 1, 2))]
        for i in range(levels):
            enc += [layer_init(nn.Conv2d(chans[i], chans[i + 1], 3, padding=1)), nn.MaxPool2d(3, 2, 1)]
            if i < levels - 1:
                enc.append(nn.ReLU())
        self.encoder = nn.Sequential(*enc)
        dchans = chans[1:][::-1] + [78]
        dec = []
        for i in range(levels):
            dec.append(layer_init(nn.ConvTranspose2d(dchans[i], dchans[i + 1], 3, 2, 1, 1)))
            if i < levels - 1:
                dec.append(nn.ReLU())
        dec.append(Transpose((0, 2, 3, 1)))
        self.actor = nn.Sequential(*dec)
        self.critic = nn.Sequential(
            nn.Flatten(),
            layer_init(nn.Linear(chans[-1] * (h // unit) * (w // unit), 128)), nn.ReLU(),
            layer_init(nn.Linear(128, 1), std=1),
        )


SIZES = [6, 4, 4, 4, 4, 7, 49]


def logp_entropy(logits, masks, actions):
    # logits, masks [B, C, 78]; actions [B, C, 7] (CategoricalMasked per component).
    logits = torch.where(masks.bool(), logits, torch.tensor(-1e8))
    lp, ent = 0, 0
    for k, (l, m) in enumerate(zip(torch.split(logits, SIZES, -1), torch.split(masks, SIZES, -1))):
        ls = torch.log_softmax(l, -1)
        lp = lp + ls.gather(-1, actions[..., k:k + 1]).squeeze(-1).sum(-1)
        ent = ent - (ls.exp() * ls * m).sum(-1).sum(-1)
    return lp, ent


def main():
    size, mb, reps = (int(a) for a in sys.argv[1:4])
    torch.manual_seed(0)
    agent = Agent(size, size)
    opt = torch.optim.Adam(agent.parameters(), lr=2.5e-4, eps=1e-5)
    cells = size * size
    rng = np.random.default_rng(0)
    obs = np.zeros((mb, size, size, 27), np.float32)
    for f, n in [(0, 5), (5, 5), (10, 3), (13, 8), (21, 6)]:
        idx = rng.integers(0, n, (mb, size, size))
        np.put_along_axis(obs, (f + idx)[..., None], 1.0, -1)
    obs = torch.tensor(obs)
    masks = torch.tensor(rng.random((mb, cells, 78)) < 0.35, dtype=torch.float32)
    actions = torch.zeros((mb, cells, 7), dtype=torch.int64)
    adv = torch.tensor(rng.uniform(-1, 1, mb), dtype=torch.float32)
    ret = torch.tensor(rng.uniform(-1, 1, mb), dtype=torch.float32)
    old_v = torch.zeros(mb)
    with torch.no_grad():
        z = agent.encoder(obs)
        old_lp, _ = logp_entropy(agent.actor(z).reshape(mb, cells, 78), masks, actions)

    def step():
        z = agent.encoder(obs)
        logits = agent.actor(z).reshape(mb, cells, 78)
        v = agent.critic(z).view(-1)
        lp, ent = logp_entropy(logits, masks, actions)
        a = (adv - adv.mean()) / (adv.std() + 1e-8)
        ratio = (lp - old_lp).exp()
        pg = torch.max(-a * ratio, -a * ratio.clamp(0.9, 1.1)).mean()
        v_clip = old_v + (v - old_v).clamp(-0.1, 0.1)
        vl = 0.5 * torch.max((v - ret) ** 2, (v_clip - ret) ** 2).mean()
        loss = pg - 0.01 * ent.mean() + 0.5 * vl
        opt.zero_grad()
        loss.backward()
        nn.utils.clip_grad_norm_(agent.parameters(), 0.5)
        opt.step()

    step()  # warm-up
    times = []
    for _ in range(reps):
        t0 = time.perf_counter()
        step()
        times.append(time.perf_counter() - t0)
    med = sorted(times)[len(times) // 2]
    print(f"torch gridnet {size}x{size} minibatch {mb}: {1e3 * med / mb:.3f} ms per sample "
          f"(median of {reps}, torch {torch.__version__}, {torch.get_num_threads()} threads)")

    # Inference as ppo_gridnet's get_action: forward pass, masked logits, one sample per
    # component and cell (CategoricalMasked), its log-prob, and the value.
    envs = min(envs_arg(), mb)
    o, m = obs[:envs], masks[:envs]

    def act():
        with torch.no_grad():
            z = agent.encoder(o)
            logits = agent.actor(z).reshape(envs, cells, 78)
            logits = torch.where(m.bool(), logits, torch.tensor(-1e8))
            lp = 0
            picks = []
            for l in torch.split(logits, SIZES, -1):
                ls = torch.log_softmax(l, -1)
                a = torch.multinomial(ls.exp().reshape(-1, l.shape[-1]), 1).reshape(envs, cells, 1)
                lp = lp + ls.gather(-1, a).squeeze(-1).sum(-1)
                picks.append(a)
            v = agent.critic(z).view(-1)
            return torch.cat(picks, -1), lp, v

    act()
    inf = []
    for _ in range(max(reps, 5) * 4):
        t0 = time.perf_counter()
        act()
        inf.append(time.perf_counter() - t0)
    params = sum(p.numel() for p in agent.parameters())
    print(f"torch gridnet {size}x{size} inference {envs} envs: "
          f"{1e3 * sorted(inf)[len(inf) // 2]:.3f} ms per batch (median of {len(inf)}, {params} parameters)")


def envs_arg():
    return int(sys.argv[4]) if len(sys.argv) > 4 else 8


if __name__ == "__main__":
    main()
