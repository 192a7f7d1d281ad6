"""The official DrQ-v2 agent (facebookresearch/drqv2) on s2v's own cartpole-swingup pixels.

A diagnostic, not part of s2v: it tells whether the official networks and update, fed the
frames s2v renders, saturate their actor the way s2v's DrQ-v2 does (`actor_pre_tanh`).
It imports `drqv2.py` and `utils.py` from a checkout of the official repository given on the
command line (MIT licence; nothing of it is copied here). The env loop and the n-step replay
are this file's own, following the official `train.py` / `replay_buffer.py` behaviour:
uniform random actions for the first `num_expl_steps` agent steps, updates from
`num_seed_frames // action_repeat` agent steps on, every `update_every_steps` agent steps,
n-step returns with time limits that do not cut the bootstrap.

Usage (with the `s2v` package and torch installed):
  python drqv2_reference.py DRQV2_CHECKOUT OUT.jsonl --seed 1003 --frames 20000
Each line of OUT.jsonl: frames, updates, mean |actor pre-tanh| on the latest batch, critic
Q mean, the latest finished training episode's return, and evaluation returns when run.
"""

import argparse
import importlib
import json
import sys
import time
import types

import numpy as np
import torch

import s2v


def import_official(checkout):
    # drqv2.py imports hydra and utils.py imports omegaconf only for config plumbing.
    for name in ("hydra", "omegaconf"):
        if name not in sys.modules:
            stub = types.ModuleType(name)
            stub.OmegaConf = None
            sys.modules[name] = stub
    sys.path.insert(0, checkout)
    return importlib.import_module("drqv2"), importlib.import_module("utils")


class NStepReplay:
    """Frames, actions and rewards by agent step; an n-step sample never crosses an episode."""

    def __init__(self, capacity, obs_shape, action_dim):
        self.obs = np.zeros((capacity, *obs_shape), np.uint8)
        self.action = np.zeros((capacity, action_dim), np.float32)
        self.reward = np.zeros(capacity, np.float32)
        self.episode = np.full(capacity, -1, np.int64)  # episode id of obs[i]
        self.capacity, self.size, self.head = capacity, 0, 0

    def add(self, obs, action, reward, episode):
        """obs[i] with the action taken in it and the reward that followed."""
        i = self.head
        self.obs[i], self.action[i], self.reward[i], self.episode[i] = obs, action, reward, episode
        self.head = (i + 1) % self.capacity
        self.size = min(self.size + 1, self.capacity)

    def sample(self, rng, batch, nstep, gamma):
        """Indices whose next `nstep` steps and successor are stored in the same episode."""
        out = []
        while len(out) < batch:
            i = int(rng.integers(self.size))
            j = [(i + k) % self.capacity for k in range(nstep + 1)]
            if self.size < self.capacity and j[-1] >= self.size:
                continue
            if any((k - self.head) % self.capacity == 0 for k in j[1:]):
                continue
            if any(self.episode[k] != self.episode[i] for k in j):
                continue
            out.append(j)
        idx = np.array(out)
        rew = sum(gamma**k * self.reward[idx[:, k]] for k in range(nstep))
        disc = np.full(batch, gamma**nstep, np.float32)
        return (
            self.obs[idx[:, 0]],
            self.action[idx[:, 0]],
            rew[:, None].astype(np.float32),
            disc[:, None],
            self.obs[idx[:, nstep]],
        )


def evaluate(agent, utils, env, episodes, seed, frames):
    returns = []
    for e in range(episodes):
        obs, _ = env.reset(seed=seed + e)
        done, total = False, 0.0
        while not done:
            with torch.no_grad(), utils.eval_mode(agent):
                a = agent.act(obs, frames, eval_mode=True)
            obs, r, term, trunc, _ = env.step(a.astype(np.float32))
            total += r
            done = term or trunc
        returns.append(total)
    return returns


def main():
    p = argparse.ArgumentParser()
    p.add_argument("checkout")
    p.add_argument("out")
    p.add_argument("--seed", type=int, default=1003)
    p.add_argument("--frames", type=int, default=20000)
    p.add_argument("--eval-every", type=int, default=10000)
    p.add_argument("--eval-episodes", type=int, default=10)
    p.add_argument("--log-every", type=int, default=100, help="updates between log lines")
    p.add_argument("--device", default="cpu", help="torch device of the agent (cpu or cuda)")
    p.add_argument("--init", choices=["orthogonal", "default"], default="orthogonal",
                   help="the official orthogonal init, or PyTorch's default init (as s2v)")
    args = p.parse_args()
    torch.set_num_threads(1)
    drqv2, utils = import_official(args.checkout)
    if args.init == "default":
        utils.weight_init = lambda m: None
    utils.set_seed_everywhere(args.seed)
    rng = np.random.default_rng(args.seed)

    repeat, stack, size = 2, 3, 84
    kw = dict(obs_mode="rgb", size=size, frame_stack=stack, action_repeat=repeat)
    env = s2v.make("dmc/cartpole-swingup", **kw)
    eval_env = s2v.make("dmc/cartpole-swingup", **kw)
    obs_shape, action_dim = (3 * stack, size, size), 1
    # cfgs/config.yaml and cfgs/task/easy.yaml of the official code.
    agent = drqv2.DrQV2Agent(
        obs_shape=obs_shape, action_shape=(action_dim,), device=args.device, lr=1e-4, feature_dim=50,
        hidden_dim=1024, critic_target_tau=0.01, num_expl_steps=2000, update_every_steps=2,
        stddev_schedule="linear(1.0,0.1,100000)", stddev_clip=0.3, use_tb=True,
    )
    seed_agent_steps = 4000 // repeat
    pre_tanh = {}
    agent.actor.policy.register_forward_hook(
        lambda m, i, o: pre_tanh.__setitem__("v", o.detach().abs().mean().item())
    )
    replay = NStepReplay(100_000, obs_shape, action_dim)
    log = open(args.out, "w")
    obs, _ = env.reset(seed=args.seed)
    episode, ep_return, last_return, updates, metrics = 0, 0.0, None, 0, {}
    start = time.time()
    step = 0
    while step * repeat < args.frames:
        with torch.no_grad(), utils.eval_mode(agent):
            action = agent.act(obs, step, eval_mode=False).astype(np.float32)
        next_obs, r, term, trunc, _ = env.step(action)
        replay.add(obs, action, r, episode)
        ep_return += r
        obs = next_obs
        if term or trunc:
            # the last frame of an episode is stored with no action, so no sample starts there
            replay.add(obs, np.zeros(action_dim, np.float32), 0.0, -2 - episode)
            episode += 1
            last_return, ep_return = ep_return, 0.0
            obs, _ = env.reset(seed=args.seed + 7919 * episode)
        step += 1
        if step >= seed_agent_steps and step % 2 == 0:
            batch = replay.sample(rng, 256, 3, 0.99)
            it = iter([batch])
            metrics = agent.update(it, step)
            updates += 1
            if updates % args.log_every == 0:
                row = dict(frames=step * repeat, updates=updates, actor_pre_tanh=pre_tanh["v"],
                           q_mean=metrics.get("critic_q1"), critic_loss=metrics.get("critic_loss"),
                           train_return=last_return, wall_s=time.time() - start)
                print(json.dumps(row), file=log, flush=True)
        if (step * repeat) % args.eval_every == 0:
            rets = evaluate(agent, utils, eval_env, args.eval_episodes, 10_000 + args.seed, step)
            row = dict(frames=step * repeat, updates=updates, eval_return=float(np.mean(rets)),
                       eval_returns=rets, wall_s=time.time() - start)
            print(json.dumps(row), file=log, flush=True)


if __name__ == "__main__":
    main()
