#!/usr/bin/env python3
"""PyTorch reference for `skyfollow bench train`: the same D3QN network and
the same update (online forward on s and s', target forward on s', double-DQN
target, Huber loss on the chosen actions, backward, grad-norm clip, Adam), on
one pre-sampled batch, printing the same JSON keys.

A benchmark reference only; skyfollow never needs Python at run time.
"""
import argparse
import json
import statistics
import time

import torch
import torch.nn as nn
import torch.nn.functional as F


class DuelingQ(nn.Module):
    def __init__(self, frames, height, width, n_actions):
        super().__init__()
        self.conv = nn.Sequential(
            nn.Conv2d(frames, 32, 8, stride=4), nn.ReLU(),
            nn.Conv2d(32, 64, 4, stride=2), nn.ReLU(),
            nn.Conv2d(64, 64, 3, stride=1), nn.ReLU(),
            nn.Flatten(),
        )
        with torch.no_grad():
            flat = self.conv(torch.zeros(1, frames, height, width)).shape[1]
        self.value = nn.Sequential(nn.Linear(flat, 512), nn.ReLU(), nn.Linear(512, 1))
        self.adv = nn.Sequential(nn.Linear(flat, 512), nn.ReLU(), nn.Linear(512, n_actions))

    def forward(self, x):
        h = self.conv(x)
        a = self.adv(h)
        return self.value(h) + a - a.mean(dim=1, keepdim=True)


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--batch", type=int, default=32)
    p.add_argument("--width", type=int, default=84)
    p.add_argument("--height", type=int, default=84)
    p.add_argument("--frames", type=int, default=4)
    p.add_argument("--actions", type=int, default=8)
    p.add_argument("--steps", type=int, default=20)
    p.add_argument("--warmup", type=int, default=3)
    p.add_argument("--threads", type=int, default=None)
    p.add_argument("--json", action="store_true")
    a = p.parse_args()
    if a.threads:
        torch.set_num_threads(a.threads)
    torch.manual_seed(0)
    online = DuelingQ(a.frames, a.height, a.width, a.actions)
    target = DuelingQ(a.frames, a.height, a.width, a.actions)
    target.load_state_dict(online.state_dict())
    opt = torch.optim.Adam(online.parameters(), lr=1e-4)
    gamma, delta, max_norm = 0.99, 1.0, 10.0
    shape = (a.batch, a.frames, a.height, a.width)
    # u8 frames made f32 in [0, 1], as the replay buffer hands them over.
    obs = torch.randint(0, 256, shape, dtype=torch.uint8).float() / 255.0
    next_obs = torch.randint(0, 256, shape, dtype=torch.uint8).float() / 255.0
    actions = torch.randint(0, a.actions, (a.batch,))
    rewards = torch.rand(a.batch) * 2 - 1
    terminated = (torch.rand(a.batch) < 0.05).float()

    def update():
        with torch.no_grad():
            a_star = online(next_obs).argmax(dim=1, keepdim=True)
            q_next = target(next_obs).gather(1, a_star).squeeze(1)
            y = rewards + gamma * (1 - terminated) * q_next
        q = online(obs).gather(1, actions.unsqueeze(1)).squeeze(1)
        loss = F.huber_loss(q, y, delta=delta)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        nn.utils.clip_grad_norm_(online.parameters(), max_norm)
        opt.step()

    for _ in range(a.warmup):
        update()
    t0 = time.perf_counter()
    for _ in range(a.steps):
        update()
    secs = time.perf_counter() - t0

    obs1_u8 = torch.randint(0, 256, (1, a.frames, a.height, a.width), dtype=torch.uint8)
    lat = []
    with torch.no_grad():
        for i in range(210):
            t = time.perf_counter()
            int(online(obs1_u8.float() / 255.0).argmax(dim=1))
            if i >= 10:
                lat.append((time.perf_counter() - t) * 1e6)
    report = {
        "framework": f"pytorch-{torch.__version__}",
        "conv": "torch",
        "batch": a.batch,
        "frames": a.frames,
        "height": a.height,
        "width": a.width,
        "n_actions": a.actions,
        "threads": torch.get_num_threads(),
        "steps": a.steps,
        "updates_per_sec": a.steps / secs,
        "ms_per_update": secs * 1e3 / a.steps,
        "act_latency_us": statistics.median(lat),
        "replay_bytes_per_transition": None,
    }
    if a.json:
        print(json.dumps(report))
    else:
        print(f"{report['framework']}: {report['updates_per_sec']:.1f} updates/s "
              f"({report['ms_per_update']:.1f} ms/update), act {report['act_latency_us']:.0f} us")


if __name__ == "__main__":
    main()
