"""DQN training of the cavity-length controller, CleanRL style (paper Section 5.4).

Read top to bottom: arguments, Q-network, replay buffer, export, the training loop, the
greedy test, the plots. Paper values: MLP with two hidden layers of 256 and ReLU, Adam lr
1e-3, replay 10000, batch 64, 1000 episodes, soft target update tau = 0.01 every step.
Ours (docs/dqn.md, each with its measured effect): the "wide" episodes (natural and drawn
starts, speed and pressure disturbances), 6 observations (state and rates), 9 actions
scaling the steady-flow feed-forward taken 1 s ahead, double DQN targets, discount 0.8
(the paper's 0.1 is `--gamma 0.1`); Huber loss and gradient-norm clip 10 as in
Stable-Baselines3; epsilon decays linearly per episode from 1.0 to 0.05 over the first half
of the episodes, then stays at 0.05; learning starts after 500 transitions; one gradient
step per environment step. The greedy test runs the paper's test episodes.

    supercav train-dqn --seed 1 --out runs/dqn --export fmus/controllers/data/dqn_policy.npz

Writes to --out: training_curve.csv / .png (paper Fig. 12a), test_rewards.csv / .png
(Fig. 12b, 20 greedy episodes of the exported numpy policy), dqn_policy.npz.
"""

from __future__ import annotations

import argparse
import csv
import io
import json
import os
import random
import sys
import tempfile
import time
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn
from tqdm import tqdm

from cosim.rl.cavity_env import CavityLengthEnv, EnvConfig
from fmus.controllers.dqn_policy import DqnPolicy


# ---------------------------------------------------------------------------- arguments
@dataclass
class Args:
    seed: int = 1
    episodes: int = 1000
    out: Path = Path("runs/dqn")
    export: Path | None = None
    decision_interval: float = 0.05
    total_time: float = 5.0
    cavity_dt: float = 5e-4
    scenario: str = "wide"
    features: str = "state_rates"
    level_mode: str = "feedforward"
    feedforward_lead: float = 1.0
    double: bool = True
    learning_rate: float = 1e-3
    buffer_size: int = 10_000
    batch_size: int = 64
    gamma: float = 0.8
    tau: float = 0.01
    start_e: float = 1.0
    end_e: float = 0.05
    exploration_fraction: float = 0.5
    learning_starts: int = 500
    train_frequency: int = 1
    max_grad_norm: float = 10.0
    hidden: int = 256
    test_episodes: int = 20
    test_seed: int = 10_000
    eval_episodes: int = 0
    threads: int = 1
    progress: bool = True


def parse_args(argv: list[str] | None) -> Args:
    d = Args()
    p = argparse.ArgumentParser(prog="python -m cosim.rl.train_dqn", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--seed", type=int, default=d.seed, help="torch, numpy, env and test seed")
    p.add_argument("--episodes", type=int, default=d.episodes)
    p.add_argument("--out", type=Path, default=d.out, help="output folder")
    p.add_argument("--export", type=Path, default=None,
                   help="also write the policy here (e.g. fmus/controllers/data/dqn_policy.npz)")
    p.add_argument("--decision-interval", type=float, default=d.decision_interval, help="s")
    p.add_argument("--total-time", type=float, default=d.total_time,
                   help="episode duration, s (paper: 5)")
    p.add_argument("--cavity-dt", type=float, default=d.cavity_dt,
                   help="internal step of the cavity model, s")
    p.add_argument("--scenario", choices=("wide", "paper"), default=d.scenario,
                   help="training episodes: 'wide' (starts and disturbances, default) or "
                        "'paper' (steady 1.8 m start, no disturbance)")
    p.add_argument("--features", choices=("state_rates", "state"), default=d.features,
                   help="observation (docs/dqn.md)")
    p.add_argument("--level-mode", choices=("feedforward", "absolute"), default=d.level_mode,
                   help="actions: factors on the steady-flow feed-forward, or the paper's "
                        "absolute levels")
    p.add_argument("--feedforward-lead", type=float, default=d.feedforward_lead,
                   help="s: look-ahead of the feed-forward along the observed rates "
                        "(0: none)")
    p.add_argument("--no-double", dest="double", action="store_false",
                   help="plain DQN targets instead of double DQN")
    p.add_argument("--learning-rate", type=float, default=d.learning_rate)
    p.add_argument("--buffer-size", type=int, default=d.buffer_size)
    p.add_argument("--batch-size", type=int, default=d.batch_size)
    p.add_argument("--gamma", type=float, default=d.gamma)
    p.add_argument("--tau", type=float, default=d.tau)
    p.add_argument("--start-e", type=float, default=d.start_e)
    p.add_argument("--end-e", type=float, default=d.end_e)
    p.add_argument("--exploration-fraction", type=float, default=d.exploration_fraction,
                   help="fraction of the episodes over which epsilon decays")
    p.add_argument("--learning-starts", type=int, default=d.learning_starts,
                   help="transitions collected before the first gradient step")
    p.add_argument("--train-frequency", type=int, default=d.train_frequency)
    p.add_argument("--hidden", type=int, default=d.hidden, help="width of both hidden layers")
    p.add_argument("--test-episodes", type=int, default=d.test_episodes)
    p.add_argument("--test-seed", type=int, default=d.test_seed,
                   help="seed of the greedy test scenarios (fixed, so that runs compare)")
    p.add_argument("--eval-episodes", type=int, default=d.eval_episodes,
                   help="extra greedy episodes (seed test-seed + 1) for a steadier mean; "
                        "summary in the policy metadata")
    p.add_argument("--threads", type=int, default=d.threads,
                   help="torch CPU threads (1: a 3-256-256-6 update gains ~15 %% from a second "
                        "thread on an idle 2-core machine but is 16x slower on a busy one)")
    p.add_argument("--no-progress", dest="progress", action="store_false")
    return Args(**vars(p.parse_args(argv)))


# ----------------------------------------------------------------------------- network
class QNetwork(nn.Module):
    def __init__(self, n_obs: int, n_actions: int, hidden: int = 256) -> None:
        super().__init__()
        self.network = nn.Sequential(
            nn.Linear(n_obs, hidden), nn.ReLU(),
            nn.Linear(hidden, hidden), nn.ReLU(),
            nn.Linear(hidden, n_actions),
        )

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.network(x)


def linear_schedule(start_e: float, end_e: float, duration: float, t: float) -> float:
    slope = (end_e - start_e) / max(duration, 1.0)
    return max(slope * t + start_e, end_e)


# ------------------------------------------------------------------------ replay buffer
class ReplayBuffer:
    """Ring buffer of (obs, action, reward, next_obs, terminated) in numpy arrays."""

    def __init__(self, size: int, n_obs: int, rng: np.random.Generator) -> None:
        self.obs = np.zeros((size, n_obs), dtype=np.float32)
        self.next_obs = np.zeros((size, n_obs), dtype=np.float32)
        self.actions = np.zeros(size, dtype=np.int64)
        self.rewards = np.zeros(size, dtype=np.float32)
        self.dones = np.zeros(size, dtype=np.float32)
        self.size, self.pos, self.full, self.rng = size, 0, False, rng

    def add(self, obs: np.ndarray, next_obs: np.ndarray, action: int, reward: float,
            terminated: bool) -> None:
        i = self.pos
        self.obs[i], self.next_obs[i], self.actions[i] = obs, next_obs, action
        self.rewards[i], self.dones[i] = reward, float(terminated)
        self.pos = (i + 1) % self.size
        self.full = self.full or self.pos == 0

    def __len__(self) -> int:
        return self.size if self.full else self.pos

    def sample(self, batch: int) -> tuple[torch.Tensor, ...]:
        idx = self.rng.integers(0, len(self), size=batch)
        return (torch.from_numpy(self.obs[idx]), torch.from_numpy(self.actions[idx]),
                torch.from_numpy(self.rewards[idx]), torch.from_numpy(self.next_obs[idx]),
                torch.from_numpy(self.dones[idx]))


# ------------------------------------------------------------------------ file output
def _atomic_write(path: Path, write: Any, binary: bool = False) -> None:
    """Write through a temporary file in the same folder, then rename over `path`."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb" if binary else "w", **({} if binary else {"newline": ""})) as f:
            write(f)
        os.chmod(tmp, 0o644)  # mkstemp's 0600 would make the result private
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def write_csv(path: Path, rows: list[dict[str, Any]]) -> None:
    def write(f: Any) -> None:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]) if rows else ["episode"])
        writer.writeheader()
        writer.writerows(rows)

    _atomic_write(path, write)


def export_policy(net: QNetwork, path: Path, *, obs_offset: np.ndarray, obs_scale: np.ndarray,
                  levels: np.ndarray, decision_interval: float, length_ref: float,
                  metadata: dict[str, Any] | None = None, dtype: type = np.float32,
                  features: str = "state", level_mode: str = "absolute",
                  feedforward_lead: float = 0.0) -> Path:
    """Write the Q-network as the torch-free .npz that fmus/controllers/dqn_policy.py reads
    (an nn.Linear is y = x @ W.T + b: W keeps torch's (out, in) layout)."""
    linears = [m for m in net.modules() if isinstance(m, nn.Linear)]
    if len(linears) != 3:
        raise ValueError(f"expected an MLP with 3 linear layers, got {len(linears)}")
    arrays: dict[str, np.ndarray] = {}
    for k, layer in enumerate(linears, start=1):
        arrays[f"W{k}"] = layer.weight.detach().cpu().numpy().astype(dtype)
        arrays[f"b{k}"] = layer.bias.detach().cpu().numpy().astype(dtype)
    arrays.update(obs_offset=np.asarray(obs_offset, dtype=np.float64),
                  obs_scale=np.asarray(obs_scale, dtype=np.float64),
                  levels=np.asarray(levels, dtype=np.float64),
                  decision_interval=np.array(float(decision_interval)),
                  length_ref=np.array(float(length_ref)),
                  features=np.array(features), level_mode=np.array(level_mode),
                  feedforward_lead=np.array(float(feedforward_lead)),
                  metadata=np.array(json.dumps(metadata or {}, default=str)))
    buffer = io.BytesIO()
    np.savez_compressed(buffer, **arrays)
    _atomic_write(Path(path), lambda f: f.write(buffer.getvalue()), binary=True)
    return Path(path)


# ------------------------------------------------------------------------------- plots
def _moving_average(x: np.ndarray, window: int) -> np.ndarray:
    if len(x) == 0:
        return x
    kernel = np.ones(min(window, len(x))) / min(window, len(x))
    head = np.array([x[: k + 1].mean() for k in range(len(kernel) - 1)])
    return np.concatenate([head, np.convolve(x, kernel, mode="valid")])


def plot_training(path: Path, rewards: np.ndarray, epsilons: np.ndarray) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4))
    episodes = np.arange(1, len(rewards) + 1)
    ax.plot(episodes, rewards, lw=0.6, alpha=0.5, label="episode reward")
    ax.plot(episodes, _moving_average(rewards, 50), lw=1.8, label="50-episode mean")
    ax.axhline(100.0, color="k", lw=0.6, ls=":", label="maximum (100)")
    ax.set(xlabel="episode", ylabel="episode reward", title="DQN training (cf. paper Fig. 12a)")
    ax2 = ax.twinx()
    ax2.plot(episodes, epsilons, color="gray", lw=0.8, ls="--")
    ax2.set_ylabel("epsilon (dashed)")
    ax2.set_ylim(0.0, 1.05)
    ax.legend(loc="lower right")
    fig.tight_layout()
    _atomic_write(path, lambda f: fig.savefig(f, format="png", dpi=120), binary=True)
    plt.close(fig)


def plot_test(path: Path, rewards: np.ndarray) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4))
    ax.plot(np.arange(1, len(rewards) + 1), rewards, "o-")
    ax.set_xticks(np.arange(1, len(rewards) + 1, max(1, len(rewards) // 10)))
    ax.axhline(float(np.mean(rewards)), color="C1", ls="--",
               label=f"mean {np.mean(rewards):.1f}")
    ax.axhline(100.0, color="k", lw=0.6, ls=":", label="maximum (100)")
    ax.set(xlabel="test episode", ylabel="episode reward",
           title="Greedy test of the exported policy (cf. paper Fig. 12b)")
    ax.legend(loc="lower right")
    fig.tight_layout()
    _atomic_write(path, lambda f: fig.savefig(f, format="png", dpi=120), binary=True)
    plt.close(fig)


# ------------------------------------------------------------------------- evaluation
def evaluate(policy: DqnPolicy, env: CavityLengthEnv, episodes: int,
             seed: int) -> list[dict[str, Any]]:
    """Greedy episodes of the numpy policy; the first reset is seeded, the rest follow."""
    rows = []
    for k in range(episodes):
        obs, info = env.reset(seed=seed if k == 0 else None)
        start = dict(info)
        total, steps, done = 0.0, 0, False
        while not done:
            q = policy.q_values(obs.astype(np.float64))
            obs, reward, terminated, truncated, info = env.step(int(np.argmax(q)))
            total += reward
            steps += 1
            done = terminated or truncated
        rows.append({"episode": k + 1, "reward": total, "length": steps,
                     "terminated": int(terminated), "speed": start["speed"],
                     "depth0": start["depth"], "depth_rate": start["depth_rate"],
                     "final_cavity_length": info["length"]})
    return rows


# ------------------------------------------------------------------------------- main
def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    random.seed(args.seed)
    np.random.seed(args.seed)
    torch.manual_seed(args.seed)
    torch.set_num_threads(args.threads)
    rng = np.random.default_rng(args.seed)

    env = CavityLengthEnv(EnvConfig(decision_interval=args.decision_interval,
                                    episode_time=args.total_time, cavity_dt=args.cavity_dt,
                                    scenario=args.scenario, features=args.features,
                                    level_mode=args.level_mode,
                                    feedforward_lead=args.feedforward_lead))
    env.action_space.seed(args.seed)
    n_obs, n_actions = env.observation_space.shape[0], int(env.action_space.n)
    q_network = QNetwork(n_obs, n_actions, args.hidden)
    optimizer = torch.optim.Adam(q_network.parameters(), lr=args.learning_rate)
    target_network = QNetwork(n_obs, n_actions, args.hidden)
    target_network.load_state_dict(q_network.state_dict())
    q_params, t_params = list(q_network.parameters()), list(target_network.parameters())
    buffer = ReplayBuffer(args.buffer_size, n_obs, rng)

    curve: list[dict[str, Any]] = []
    global_step, updates = 0, 0
    t_start = time.perf_counter()
    cpu_start = time.process_time()
    env_time = 0.0
    bar = tqdm(range(args.episodes), desc="DQN", unit="ep", disable=not args.progress,
               file=sys.stderr)
    for episode in bar:
        epsilon = linear_schedule(args.start_e, args.end_e,
                                  args.exploration_fraction * args.episodes, episode)
        obs, _ = env.reset(seed=args.seed if episode == 0 else None)
        total, steps, done = 0.0, 0, False
        while not done:
            if rng.random() < epsilon:
                action = int(env.action_space.sample())
            else:
                with torch.no_grad():
                    action = int(q_network(torch.from_numpy(obs)[None]).argmax(dim=1).item())
            t0 = time.perf_counter()
            next_obs, reward, terminated, truncated, info = env.step(action)
            env_time += time.perf_counter() - t0
            # a time-limit truncation is not a terminal state: keep bootstrapping through it
            buffer.add(obs, next_obs, action, reward, terminated)
            obs = next_obs
            total += reward
            steps += 1
            global_step += 1
            done = terminated or truncated

            if global_step > args.learning_starts and global_step % args.train_frequency == 0:
                b_obs, b_act, b_rew, b_next, b_done = buffer.sample(args.batch_size)
                with torch.no_grad():
                    if args.double:  # the online net picks, the target net values
                        best = q_network(b_next).argmax(dim=1, keepdim=True)
                        target_max = target_network(b_next).gather(1, best).squeeze(1)
                    else:
                        target_max = target_network(b_next).max(dim=1).values
                    td_target = b_rew + args.gamma * target_max * (1.0 - b_done)
                old_val = q_network(b_obs).gather(1, b_act[:, None]).squeeze(1)
                loss = F.smooth_l1_loss(old_val, td_target)
                optimizer.zero_grad()
                loss.backward()
                nn.utils.clip_grad_norm_(q_params, args.max_grad_norm)
                optimizer.step()
                updates += 1
                # soft target update every step: theta' <- tau theta + (1 - tau) theta'
                with torch.no_grad():
                    torch._foreach_mul_(t_params, 1.0 - args.tau)
                    torch._foreach_add_(t_params, q_params, alpha=args.tau)

        curve.append({"episode": episode + 1, "reward": total, "length": steps,
                      "epsilon": epsilon, "terminated": int(terminated),
                      "final_cavity_length": info["length"]})
        recent = np.mean([row["reward"] for row in curve[-50:]])
        bar.set_postfix(reward=f"{total:6.1f}", mean50=f"{recent:6.1f}", eps=f"{epsilon:.2f}")
        if args.progress and (episode + 1) % 100 == 0:
            bar.write(f"episode {episode + 1}/{args.episodes}: mean reward of the last 50 "
                      f"{recent:.1f}, epsilon {epsilon:.2f}, "
                      f"{time.perf_counter() - t_start:.0f} s")
    bar.close()
    wall = time.perf_counter() - t_start
    cpu = time.process_time() - cpu_start

    out = args.out
    rewards = np.array([row["reward"] for row in curve])
    write_csv(out / "training_curve.csv", curve)
    plot_training(out / "training_curve.png", rewards,
                  np.array([row["epsilon"] for row in curve]))

    cfg = env.config
    metadata: dict[str, Any] = {
        "seed": args.seed, "episodes": args.episodes, "env_steps": global_step,
        "gradient_updates": updates, "train_wall_time_s": wall, "train_cpu_time_s": cpu,
        "env_wall_time_s": env_time, "env_steps_per_s": global_step / max(env_time, 1e-9),
        "final_mean_reward_last50": float(rewards[-50:].mean()) if len(rewards) else None,
        "train_rewards": rewards.round(4).tolist(), "args": asdict(args),
        "env": asdict(cfg), "torch": torch.__version__,
    }
    export_kw = dict(obs_offset=env.obs_offset, obs_scale=env.obs_scale, levels=env.levels,
                     decision_interval=cfg.decision_interval, length_ref=cfg.length_ref,
                     features=cfg.features, level_mode=cfg.level_mode,
                     feedforward_lead=cfg.feedforward_lead if cfg.features == "state_rates"
                     else 0.0)
    policy_path = export_policy(q_network, out / "dqn_policy.npz", metadata=metadata,
                                **export_kw)

    # the greedy test runs the exported numpy policy: the artefact the FMU ships
    policy = DqnPolicy.load(policy_path)
    # the paper's test: steady 1.8 m starts over the envelope, no disturbance
    test_env = CavityLengthEnv(replace(cfg, scenario="paper"))
    tests = evaluate(policy, test_env, args.test_episodes, seed=args.test_seed)
    test_rewards = np.array([row["reward"] for row in tests])
    write_csv(out / "test_rewards.csv", tests)
    if len(test_rewards):
        plot_test(out / "test_rewards.png", test_rewards)
        metadata.update(test_rewards=test_rewards.round(4).tolist(),
                        test_mean=float(test_rewards.mean()), test_min=float(test_rewards.min()),
                        test_max=float(test_rewards.max()))
    if args.eval_episodes > 0:
        extra = evaluate(policy, test_env, args.eval_episodes, seed=args.test_seed + 1)
        eval_rewards = np.array([row["reward"] for row in extra])
        metadata.update(eval_episodes=args.eval_episodes, eval_mean=float(eval_rewards.mean()),
                        eval_median=float(np.median(eval_rewards)),
                        eval_terminated=float(np.mean([row["terminated"] for row in extra])))
    export_policy(q_network, policy_path, metadata=metadata, **export_kw)
    if args.export is not None:
        export_policy(q_network, args.export, metadata=metadata, **export_kw)

    print(f"training: {args.episodes} episodes, {global_step} steps, {updates} updates, "
          f"{wall:.1f} s wall, {cpu:.1f} s CPU ({env_time:.1f} s in the env, "
          f"{global_step / max(env_time, 1e-9):.0f} env steps/s)")
    if len(rewards):
        print(f"training reward, mean of the last 50 episodes: {rewards[-50:].mean():.2f}")
    if len(test_rewards):
        print(f"test ({len(test_rewards)} greedy episodes): mean {test_rewards.mean():.2f}, "
              f"min {test_rewards.min():.2f}, max {test_rewards.max():.2f}")
    if "eval_mean" in metadata:
        print(f"evaluation ({args.eval_episodes} greedy episodes): mean "
              f"{metadata['eval_mean']:.2f}, median {metadata['eval_median']:.2f}, "
              f"{100 * metadata['eval_terminated']:.0f} % terminated early")
    print(f"policy written to {policy_path}" + (f" and {args.export}" if args.export else ""))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
