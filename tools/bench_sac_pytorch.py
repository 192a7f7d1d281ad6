"""The SAC update of s2v-learn written in PyTorch, for `s2v bench sac` to compare against.

Same shapes, losses and optimiser as crates/learn/src/algos/sac/maths.rs: tanh-Gaussian actor (log-std
squashed into [-5, 2]), twin critics with Polyak targets, Adam, temperature autotuned toward
-|A| through alpha. Batches are drawn from a 100k-transition buffer. Prints one JSON line.

Needs only torch (run with the Python that has the torch==2.13.0 wheel installed).
"""

import argparse
import json
import math
import time

import torch
import torch.nn as nn
import torch.nn.functional as F


def mlp(inp, hidden, out):
    return nn.Sequential(
        nn.Linear(inp, hidden), nn.ReLU(), nn.Linear(hidden, hidden), nn.ReLU(), nn.Linear(hidden, out)
    )


class Actor(nn.Module):
    def __init__(self, obs, act, hidden):
        super().__init__()
        self.net = mlp(obs, hidden, 2 * act)
        self.act = act

    def sample(self, o):
        mean, raw = self.net(o).split(self.act, -1)
        log_std = -5.0 + 0.5 * (2.0 - -5.0) * (torch.tanh(raw) + 1.0)
        noise = torch.randn_like(mean)
        pre = mean + log_std.exp() * noise
        log_prob = (-0.5 * noise.pow(2) - log_std - 0.5 * math.log(2 * math.pi)).sum(-1)
        log_prob = log_prob - (2.0 * (math.log(2.0) - pre - F.softplus(-2.0 * pre))).sum(-1)
        return torch.tanh(pre), log_prob


class Q(nn.Module):
    def __init__(self, obs, act, hidden):
        super().__init__()
        self.net = mlp(obs + act, hidden, 1)

    def forward(self, o, a):
        return self.net(torch.cat([o, a], -1)).squeeze(-1)


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--obs", type=int, default=24)
    p.add_argument("--act", type=int, default=6)
    p.add_argument("--batch", type=int, default=256)
    p.add_argument("--hidden", type=int, default=256)
    p.add_argument("--seconds", type=float, default=5.0)
    p.add_argument("--threads", type=int, default=0)
    a = p.parse_args()
    if a.threads > 0:
        torch.set_num_threads(a.threads)
    torch.manual_seed(0)
    gamma, tau, lr = 0.99, 0.005, 3e-4
    actor = Actor(a.obs, a.act, a.hidden)
    q1, q2 = Q(a.obs, a.act, a.hidden), Q(a.obs, a.act, a.hidden)
    q1_t, q2_t = Q(a.obs, a.act, a.hidden), Q(a.obs, a.act, a.hidden)
    q1_t.load_state_dict(q1.state_dict())
    q2_t.load_state_dict(q2.state_dict())
    for t in list(q1_t.parameters()) + list(q2_t.parameters()):
        t.requires_grad_(False)
    log_alpha = torch.zeros(1, requires_grad=True)
    target_entropy = -float(a.act)
    actor_opt = torch.optim.Adam(actor.parameters(), lr=lr)
    critic_opt = torch.optim.Adam(list(q1.parameters()) + list(q2.parameters()), lr=lr)
    alpha_opt = torch.optim.Adam([log_alpha], lr=lr)

    n = 100_000
    buf_o = torch.rand(n, a.obs) * 2 - 1
    buf_n = torch.rand(n, a.obs) * 2 - 1
    buf_a = torch.rand(n, a.act) * 2 - 1
    buf_r = torch.rand(n)
    buf_d = (torch.rand(n) < 0.01).float()

    def update():
        idx = torch.randint(0, n, (a.batch,))
        o, act, r, nxt, d = buf_o[idx], buf_a[idx], buf_r[idx], buf_n[idx], buf_d[idx]
        alpha = log_alpha.exp().item()
        with torch.no_grad():
            na, nlp = actor.sample(nxt)
            target = r + gamma * (1 - d) * (torch.min(q1_t(nxt, na), q2_t(nxt, na)) - alpha * nlp)
        loss = F.mse_loss(q1(o, act), target) + F.mse_loss(q2(o, act), target)
        critic_opt.zero_grad()
        loss.backward()
        critic_opt.step()
        pa, lp = actor.sample(o)
        actor_loss = (alpha * lp - torch.min(q1(o, pa), q2(o, pa))).mean()
        actor_opt.zero_grad()
        actor_loss.backward()
        actor_opt.step()
        alpha_loss = (-log_alpha.exp() * (lp.detach() + target_entropy)).mean()
        alpha_opt.zero_grad()
        alpha_loss.backward()
        alpha_opt.step()
        with torch.no_grad():
            for t, s in zip(list(q1_t.parameters()) + list(q2_t.parameters()),
                            list(q1.parameters()) + list(q2.parameters())):
                t.lerp_(s, tau)
        return loss.item(), actor_loss.item()

    for _ in range(20):
        update()
    start = time.perf_counter()
    count = 0
    while time.perf_counter() - start < a.seconds:
        update()
        count += 1
    rate = count / (time.perf_counter() - start)
    print(json.dumps({"torch": torch.__version__, "threads": torch.get_num_threads(), "updates_per_s": rate}))


if __name__ == "__main__":
    main()
