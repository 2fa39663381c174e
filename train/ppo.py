#!/usr/bin/env python3
"""PPO for Swan's weight policy (the paper, section III-B/C and IV), over swan_gym.

The network: a CNN encoder of [I_s, I_p] (three conv + batch-norm + ReLU + max-pool blocks,
spatial attention on the last, two FC layers), a two-layer MLP of the kinematic state, and
actor and critic MLPs of 128 and 64 on the concatenated embedding. The actor's output is the
mean of a Gaussian in the [-1, 1] action space whose standard deviation is fixed and
scheduled (0.6, minus 0.05 every 200 episodes, down to 0.1); the env clamps the sample.

Outputs in --out: episodes.csv (one row per finished episode), updates.csv (one row per PPO
update), curves.png, checkpoint.pt (latest; --resume continues from it), and
checkpoint-epNNNNN.pt every --checkpoint-every episodes. See train/README.md.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import os
import random
import sys
import time
from pathlib import Path

import numpy as np
import torch
import torch.nn as nn
import torch.nn.functional as F

OBS_CELLS = 50
STATE_LEN = 5


# ----------------------------------------------------------------------------- network


class SpatialAttention(nn.Module):
    """A per-cell gate from the channel mean and max (a 7x7 conv, sigmoid)."""

    def __init__(self, kernel: int = 7):
        super().__init__()
        self.conv = nn.Conv2d(2, 1, kernel, padding=kernel // 2, bias=False)

    def forward(self, x):
        pooled = torch.cat([x.mean(dim=1, keepdim=True), x.amax(dim=1, keepdim=True)], dim=1)
        return x * torch.sigmoid(self.conv(pooled))


class Encoder(nn.Module):
    """f_E: [N, 2, 50, 50] -> [N, 128]."""

    def __init__(self, channels=(16, 32, 32), embed: int = 128):
        super().__init__()
        c1, c2, c3 = channels
        self.block1 = nn.Sequential(nn.Conv2d(2, c1, 3, padding=1), nn.BatchNorm2d(c1), nn.ReLU())
        self.block2 = nn.Sequential(nn.Conv2d(c1, c2, 3, padding=1), nn.BatchNorm2d(c2), nn.ReLU())
        self.block3 = nn.Sequential(nn.Conv2d(c2, c3, 3, padding=1), nn.BatchNorm2d(c3), nn.ReLU())
        self.attention = SpatialAttention()
        self.pool = nn.MaxPool2d(2)
        # 50 -> 25 -> 12 -> 6
        self.fc = nn.Sequential(nn.Flatten(), nn.Linear(c3 * 6 * 6, 256), nn.ReLU(),
                                nn.Linear(256, embed), nn.ReLU())

    def forward(self, maps):
        x = self.pool(self.block1(maps))
        x = self.pool(self.block2(x))
        x = self.pool(self.attention(self.block3(x)))
        return self.fc(x)


def mlp(sizes, last_act: bool):
    layers = []
    for i in range(len(sizes) - 1):
        layers.append(nn.Linear(sizes[i], sizes[i + 1]))
        if i < len(sizes) - 2 or last_act:
            layers.append(nn.ReLU())
    return nn.Sequential(*layers)


class Policy(nn.Module):
    def __init__(self, action_len: int):
        super().__init__()
        self.action_len = action_len
        self.encoder = Encoder()
        self.state_encoder = mlp([STATE_LEN, 64, 64], last_act=True)
        e = 128 + 64
        self.actor = mlp([e, 128, 64, action_len], last_act=False)
        self.critic = mlp([e, 128, 64, 1], last_act=False)
        # Start near the balanced weights (a = 0: all weights at their base).
        nn.init.zeros_(self.actor[-1].bias)
        self.actor[-1].weight.data.mul_(0.01)

    def embed(self, maps, state):
        return torch.cat([self.encoder(maps), self.state_encoder(state)], dim=1)

    def forward(self, maps, state):
        """(actor mean, value)."""
        e = self.embed(maps, state)
        return torch.tanh(self.actor(e)), self.critic(e).squeeze(-1)

    def actor_param_groups(self, lr_actor: float, lr_rest: float):
        actor = list(self.actor.parameters())
        ids = {id(p) for p in actor}
        rest = [p for p in self.parameters() if id(p) not in ids]
        return [{"params": rest, "lr": lr_rest, "name": "encoder+critic"},
                {"params": actor, "lr": lr_actor, "name": "actor"}]


class MeanOnly(nn.Module):
    """What is exported: the actor mean (BN in eval mode)."""

    def __init__(self, policy: Policy):
        super().__init__()
        self.policy = policy

    def forward(self, maps, state):
        return self.policy(maps, state)[0]


def gaussian_logp(mean, std, actions):
    var = std * std
    return (-((actions - mean) ** 2) / (2 * var) - math.log(std) - 0.5 * math.log(2 * math.pi)).sum(-1)


def std_at(episodes_done: int, args) -> float:
    return max(args.std_min, args.std_init - args.std_decay * (episodes_done // args.std_every))


# ----------------------------------------------------------------------------- training


def parse_args(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--out", type=Path, required=True, help="run directory")
    p.add_argument("--episodes", type=int, default=2000, help="stop after this many finished episodes (paper: 2000)")
    p.add_argument("--envs", type=int, default=2, help="worlds in the vector env")
    p.add_argument("--threads", type=int, default=0, help="Rust threads stepping them (0: = envs)")
    p.add_argument("--torch-threads", type=int, default=1, help="torch.set_num_threads (CPU)")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--resume", action="store_true", help="continue from OUT/checkpoint.pt")
    p.add_argument("--device", default="auto", help="auto (cuda if available), cpu, cuda")
    p.add_argument("--controller", default="planner", choices=["planner", "dwa"])
    p.add_argument("--scene", default="training")
    p.add_argument("--time-limit-s", type=float, default=60.0)
    p.add_argument("--max-consecutive-failures", type=int, default=10,
                   help="early termination after this many failed controller cycles in a row (10 Hz)")
    p.add_argument("--perception", default="ground_truth", choices=["ground_truth", "leg_tracker"])
    p.add_argument("--navigation", default="goal", choices=["goal", "route"],
                   help="goal: straight to the planner (the paper); route: the route planner's path")
    p.add_argument("--params", type=Path, action="append", default=[],
                   help="a ROS 2 params file on top of the stack's (repeatable; as swan eval --params)")
    p.add_argument("--params-dir", type=Path, default=None,
                   help="where <node>.yaml and stack_sim.yaml are (default ./params, else the repository's)")
    p.add_argument("--rollout-steps", type=int, default=128, help="env steps per env per update")
    p.add_argument("--epochs", type=int, default=4)
    p.add_argument("--minibatch", type=int, default=64)
    p.add_argument("--gamma", type=float, default=0.99)
    p.add_argument("--gae-lambda", type=float, default=0.95)
    p.add_argument("--clip", type=float, default=0.2)
    p.add_argument("--target-kl", type=float, default=0.02,
                   help="an update stops its epochs once a minibatch's KL from the rollout policy exceeds 1.5x this (0: never)")
    p.add_argument("--value-coef", type=float, default=0.5)
    p.add_argument("--max-grad-norm", type=float, default=0.5)
    p.add_argument("--lr", type=float, default=1e-3, help="encoder and critic (paper: 1e-3)")
    p.add_argument("--lr-actor", type=float, default=3e-4, help="actor (paper: 3e-4)")
    p.add_argument("--std-init", type=float, default=0.6)
    p.add_argument("--std-decay", type=float, default=0.05)
    p.add_argument("--std-every", type=int, default=200, help="episodes between std decrements")
    p.add_argument("--std-min", type=float, default=0.1)
    p.add_argument("--reward-scale", type=float, default=0.01,
                   help="rewards are multiplied by this for learning (logs show unscaled returns)")
    p.add_argument("--checkpoint-every", type=int, default=100, help="episodes between kept checkpoints")
    p.add_argument("--max-updates", type=int, default=0, help="stop after this many updates (0: no limit; smoke tests)")
    p.add_argument("--no-progress", action="store_true")
    args = p.parse_args(argv)
    if args.target_kl < 0:
        p.error("--target-kl must be 0 (off) or positive")
    return args


EPISODE_FIELDS = ["episode", "env", "seed", "return", "length", "outcome", "sim_time_s",
                  "contact_steps", "active_contact_steps", "std", "update", "samples", "wall_s"]
UPDATE_FIELDS = ["update", "episodes", "samples", "std", "policy_loss", "value_loss", "approx_kl",
                 "clip_frac", "mean_value", "rollout_s", "update_s", "samples_per_s", "minibatches"]


def to_tensors(obs, device):
    return (torch.as_tensor(obs["maps"], device=device), torch.as_tensor(obs["state"], device=device))


def refresh_batch_norm(policy: Policy, maps, state, chunk=256):
    """Updates the BN running statistics from the rollout (train-mode forward, no gradient);
    the policy itself is always evaluated in eval mode, so the rollout's and the loss's
    log-probabilities come from the same function."""
    policy.train()
    with torch.no_grad():
        for i in range(0, maps.shape[0], chunk):
            policy.embed(maps[i:i + chunk], state[i:i + chunk])
    policy.eval()


def plot_curves(out: Path):
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return
    rows = list(csv.DictReader(open(out / "episodes.csv")))
    if not rows:
        return
    ep = np.array([int(r["episode"]) for r in rows])
    ret = np.array([float(r["return"]) for r in rows])
    goal = np.array([r["outcome"] == "goal" for r in rows], dtype=float)
    k = max(1, min(50, len(rows) // 5))
    kernel = np.ones(k) / k
    fig, (a, b) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    a.plot(ep, ret, ".", ms=2, alpha=0.4, label="episode return")
    if len(rows) >= k:
        a.plot(ep[k - 1:], np.convolve(ret, kernel, "valid"), label=f"mean of {k}")
    a.set_ylabel("return")
    a.legend(loc="lower right")
    if len(rows) >= k:
        b.plot(ep[k - 1:], np.convolve(goal, kernel, "valid"))
    b.set_ylabel(f"goal rate ({k} ep.)")
    b.set_xlabel("episode")
    b.set_ylim(-0.05, 1.05)
    fig.tight_layout()
    fig.savefig(out / "curves.png", dpi=100)
    plt.close(fig)


def main(argv=None):
    args = parse_args(argv)
    import swan_gym
    from tqdm import tqdm

    args.out.mkdir(parents=True, exist_ok=True)
    torch.set_num_threads(max(1, args.torch_threads))
    device = torch.device("cuda" if args.device == "auto" and torch.cuda.is_available()
                          else ("cpu" if args.device == "auto" else args.device))
    random.seed(args.seed)
    np.random.seed(args.seed)
    torch.manual_seed(args.seed)

    threads = args.threads or args.envs
    env = swan_gym.SwanVectorEnv(args.envs, threads, scene=args.scene, controller=args.controller,
                                 time_limit_s=args.time_limit_s,
                                 max_consecutive_failures=args.max_consecutive_failures,
                                 perception=args.perception, navigation=args.navigation,
                                 params=[str(p) for p in args.params],
                                 params_dir=None if args.params_dir is None else str(args.params_dir))
    action_len = env.single_action_space.shape[0]
    policy = Policy(action_len).to(device)
    opt = torch.optim.Adam(policy.actor_param_groups(args.lr_actor, args.lr))

    ckpt_path = args.out / "checkpoint.pt"
    episodes_done, samples, update = 0, 0, 0
    if args.resume and ckpt_path.exists():
        ck = torch.load(ckpt_path, map_location=device, weights_only=False)
        policy.load_state_dict(ck["model"])
        opt.load_state_dict(ck["optimizer"])
        # The optimiser state carries the learning rates it was saved with; the ones given now
        # apply (fine-tuning resumes with lower ones).
        for group, lr in zip(opt.param_groups, (args.lr, args.lr_actor)):
            group["lr"] = lr
        episodes_done, samples, update = ck["episodes"], ck["samples"], ck["update"]
        torch.set_rng_state(ck["torch_rng"])
        np.random.set_state(ck["numpy_rng"])
        if ck.get("controller") != args.controller:
            sys.exit(f"checkpoint is for controller {ck.get('controller')}, not {args.controller}")
        print(f"resumed at episode {episodes_done}, update {update}", file=sys.stderr)
    elif args.resume:
        print(f"no {ckpt_path}; starting fresh", file=sys.stderr)
    else:
        for name in ("episodes.csv", "updates.csv"):
            (args.out / name).unlink(missing_ok=True)
    (args.out / "config.json").write_text(json.dumps(
        {k: ([str(x) for x in v] if isinstance(v, list) else str(v) if isinstance(v, Path) else v)
         for k, v in vars(args).items()}, indent=2))
    # The stack the policy is trained on: every node's effective params (as swan sim and
    # swan eval record theirs).
    (args.out / "params.yaml").write_text(env.effective_params())

    ep_file = open(args.out / "episodes.csv", "a", newline="")
    up_file = open(args.out / "updates.csv", "a", newline="")
    ep_csv = csv.DictWriter(ep_file, EPISODE_FIELDS)
    # A run resumed from before a column was added keeps its header (the new column is left out).
    old_header = (args.out / "updates.csv").read_text().partition("\n")[0] if up_file.tell() else ""
    up_csv = csv.DictWriter(up_file, old_header.split(",") if old_header else UPDATE_FIELDS,
                            extrasaction="ignore")
    if ep_file.tell() == 0:
        ep_csv.writeheader()
    if up_file.tell() == 0:
        up_csv.writeheader()

    # Episode seeds: a fresh, deterministic block per (run seed, update at start), so a
    # resumed run does not replay the episodes it already trained on.
    base_seed = args.seed * 1_000_000_007 + update * 100_003
    obs, _ = env.reset(seed=base_seed)
    policy.eval()
    n, T = args.envs, args.rollout_steps
    contact_steps = np.zeros(n, dtype=int)
    active_steps = np.zeros(n, dtype=int)
    t_start = time.time()
    bar = tqdm(total=args.episodes, initial=min(episodes_done, args.episodes), unit="ep",
               disable=args.no_progress, dynamic_ncols=True)
    last_return = float("nan")

    while episodes_done < args.episodes and (args.max_updates == 0 or update < args.max_updates):
        std = std_at(episodes_done, args)
        buf_maps = torch.zeros((T, n, 2, OBS_CELLS, OBS_CELLS))
        buf_state = torch.zeros((T, n, STATE_LEN))
        buf_act = torch.zeros((T, n, action_len))
        buf_logp = torch.zeros((T, n))
        buf_val = torch.zeros((T, n))
        buf_rew = torch.zeros((T, n))
        buf_done = torch.zeros((T, n))  # terminated: no bootstrap
        buf_trunc = torch.zeros((T, n))  # truncated: bootstrap from the final obs
        buf_trunc_val = torch.zeros((T, n))  # value of the final obs of a truncated episode
        t0 = time.time()
        for t in range(T):
            maps, state = to_tensors(obs, device)
            with torch.no_grad():
                mean, value = policy(maps, state)
                action = mean + std * torch.randn_like(mean)
                logp = gaussian_logp(mean, std, action)
            buf_maps[t], buf_state[t] = maps.cpu(), state.cpu()
            buf_act[t], buf_logp[t], buf_val[t] = action.cpu(), logp.cpu(), value.cpu()
            obs, reward, terminated, truncated, info = env.step(action.cpu().numpy())
            buf_rew[t] = torch.as_tensor(reward * args.reward_scale, dtype=torch.float32)
            buf_done[t] = torch.as_tensor(terminated, dtype=torch.float32)
            buf_trunc[t] = torch.as_tensor(truncated, dtype=torch.float32)
            contact_steps += info["contact_samples"] > 0
            active_steps += info["active_contact_samples"] > 0
            if truncated.any():
                fm, fs = to_tensors(info["final_obs"], device)
                with torch.no_grad():
                    _, fv = policy(fm, fs)
                buf_trunc_val[t] = torch.where(torch.as_tensor(truncated), fv.cpu(), 0.0)
            samples += n
            for i in np.nonzero(info["_final_obs"])[0]:
                episodes_done += 1
                last_return = float(info["episode_return"][i])
                ep_csv.writerow({
                    "episode": episodes_done, "env": int(i), "seed": int(info["seed"][i]),
                    "return": last_return, "length": int(info["steps"][i]),
                    "outcome": str(info["outcome"][i]), "sim_time_s": float(info["sim_time_s"][i]),
                    "contact_steps": int(contact_steps[i]), "active_contact_steps": int(active_steps[i]),
                    "std": std, "update": update, "samples": samples,
                    "wall_s": round(time.time() - t_start, 2)})
                contact_steps[i] = active_steps[i] = 0
                bar.update(1)
            bar.set_postfix(upd=update, std=f"{std:.2f}", ret=f"{last_return:.0f}")
        ep_file.flush()
        rollout_s = time.time() - t0

        # GAE on the scaled rewards.
        t1 = time.time()
        with torch.no_grad():
            _, last_val = policy(*to_tensors(obs, device))
        last_val = last_val.cpu()
        adv = torch.zeros((T, n))
        gae = torch.zeros(n)
        for t in reversed(range(T)):
            next_val = last_val if t == T - 1 else buf_val[t + 1]
            # After an episode end (terminated or truncated) the next row is a new episode.
            ended = torch.clamp(buf_done[t] + buf_trunc[t], 0, 1)
            boot = buf_trunc_val[t] + (1 - ended) * next_val
            delta = buf_rew[t] + args.gamma * boot - buf_val[t]
            gae = delta + args.gamma * args.gae_lambda * (1 - ended) * gae
            adv[t] = gae
        ret = adv + buf_val

        N = T * n
        b_maps = buf_maps.reshape(N, 2, OBS_CELLS, OBS_CELLS).to(device)
        b_state = buf_state.reshape(N, STATE_LEN).to(device)
        b_act = buf_act.reshape(N, action_len).to(device)
        b_adv = adv.reshape(N).to(device)
        b_ret = ret.reshape(N).to(device)
        refresh_batch_norm(policy, b_maps, b_state)
        with torch.no_grad():
            old_logp = torch.cat([gaussian_logp(policy(b_maps[i:i + 256], b_state[i:i + 256])[0], std,
                                                b_act[i:i + 256]) for i in range(0, N, 256)])
        b_adv = (b_adv - b_adv.mean()) / (b_adv.std() + 1e-8)
        stats = {"policy_loss": 0.0, "value_loss": 0.0, "approx_kl": 0.0, "clip_frac": 0.0}
        count = 0
        kl_exceeded = False
        for _ in range(args.epochs):
            if kl_exceeded:
                break
            perm = torch.randperm(N, device=device)
            for s in range(0, N, args.minibatch):
                idx = perm[s:s + args.minibatch]
                mean, value = policy(b_maps[idx], b_state[idx])
                logp = gaussian_logp(mean, std, b_act[idx])
                ratio = torch.exp(logp - old_logp[idx])
                a = b_adv[idx]
                pl = -torch.min(ratio * a, torch.clamp(ratio, 1 - args.clip, 1 + args.clip) * a).mean()
                vl = F.mse_loss(value, b_ret[idx])
                loss = pl + args.value_coef * vl
                opt.zero_grad()
                loss.backward()
                nn.utils.clip_grad_norm_(policy.parameters(), args.max_grad_norm)
                opt.step()
                with torch.no_grad():
                    stats["policy_loss"] += pl.item()
                    stats["value_loss"] += vl.item()
                    # Schulman's estimator (ratio - 1) - log ratio: unbiased and never negative.
                    kl = ((ratio - 1) - (logp - old_logp[idx])).mean().item()
                    stats["approx_kl"] += kl
                    stats["clip_frac"] += ((ratio - 1).abs() > args.clip).float().mean().item()
                count += 1
                # The learning rates stay while the std falls, so the same step moves the mean
                # by ever more stds: without this the runs thrashed at std 0.1-0.15 (clip
                # fraction 0.4-0.6, KL 0.1-0.5 per update) and lost what they had learned.
                if args.target_kl > 0 and kl > 1.5 * args.target_kl:
                    kl_exceeded = True
                    break
        update += 1
        update_s = time.time() - t1
        row = {k: v / max(count, 1) for k, v in stats.items()}
        row.update(update=update, episodes=episodes_done, samples=samples, std=std, minibatches=count,
                   mean_value=float(buf_val.mean()), rollout_s=round(rollout_s, 3),
                   update_s=round(update_s, 3), samples_per_s=round(N / max(rollout_s, 1e-9), 2))
        up_csv.writerow(row)
        up_file.flush()
        save_checkpoint(ckpt_path, policy, opt, episodes_done, samples, update, args)
        # Keep one checkpoint per --checkpoint-every episodes (the first update past each mark).
        kept = args.out / f"checkpoint-ep{(episodes_done // args.checkpoint_every) * args.checkpoint_every:05d}.pt"
        if args.checkpoint_every and episodes_done >= args.checkpoint_every and not kept.exists():
            save_checkpoint(kept, policy, opt, episodes_done, samples, update, args)
        plot_curves(args.out)
    bar.close()
    ep_file.close()
    up_file.close()
    plot_curves(args.out)
    print(f"done: {episodes_done} episodes, {samples} samples, {update} updates in "
          f"{time.time() - t_start:.0f} s; {args.out}", file=sys.stderr)


def save_checkpoint(path: Path, policy, opt, episodes, samples, update, args):
    tmp = path.with_suffix(".tmp")
    torch.save({"model": policy.state_dict(), "optimizer": opt.state_dict(), "episodes": episodes,
                "samples": samples, "update": update, "controller": args.controller,
                "action_len": policy.action_len, "torch_rng": torch.get_rng_state(),
                "numpy_rng": np.random.get_state(), "args": {k: str(v) for k, v in vars(args).items()}},
               tmp)
    os.replace(tmp, path)


if __name__ == "__main__":
    main()
