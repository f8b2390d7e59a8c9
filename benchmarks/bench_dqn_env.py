"""Speed of the DQN environment, and the recorded wall time of the shipped policy's training.

    python benchmarks/bench_dqn_env.py [--episodes 20] [--cavity-dt 5e-4] [--accuracy]

1. Env steps per second on representative episodes (a bang-bang controller between the two
   levels that bracket the steady flow, chosen outside the timed region), and the same
   simulated time run as a bare `CavityModel.advance` loop in the same process: the ratio is
   the environment's overhead.
2. --accuracy: the cavity length of those action sequences replayed with the training's
   coarser internal step against the FMU's 1e-4 s (docs/dqn.md, "Internal step").
3. The training wall time and step counts stored in the policy file's metadata.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:  # run as a script from anywhere
    sys.path.insert(0, str(ROOT))

from cosim.rl.cavity_env import LEVELS  # noqa: E402
from cosim.rl.cavity_env import CavityLengthEnv as _Env  # noqa: E402


def CavityLengthEnv(**kw: object) -> _Env:  # noqa: N802
    """The paper's set-up (steady starts, absolute levels): what this benchmark measures."""
    return _Env(scenario="paper", level_mode="absolute", features="state", **kw)

from fmus.cavity.model import (  # noqa: E402
    CavityInputs,
    CavityModel,
    steady_ventilation_for_length,
)
from fmus.controllers.dqn_policy import DqnPolicy  # noqa: E402

POLICY = ROOT / "fmus/controllers/data/dqn_policy.npz"


def bracket_action(env: CavityLengthEnv, info: dict[str, float]) -> int:
    """Upper bracketing level when the cavity is short, lower one when it is long."""
    need = steady_ventilation_for_length(env.config.length_ref, info["depth"], info["speed"],
                                         env.cavity_params)
    k = min(max(int(np.searchsorted(LEVELS, need)), 1), len(LEVELS) - 1)
    return k if info["length"] < env.config.length_ref else k - 1


def record(env: CavityLengthEnv, seeds: list[int]) -> list[list[int]]:
    episodes = []
    for seed in seeds:
        _, info = env.reset(seed=seed)
        actions, done = [], False
        while not done:
            actions.append(bracket_action(env, info))
            _, _, terminated, truncated, info = env.step(actions[-1])
            done = terminated or truncated
        episodes.append(actions)
    return episodes


def replay_env(env: CavityLengthEnv, seeds: list[int], episodes: list[list[int]],
               ) -> tuple[float, int, list[np.ndarray]]:
    lengths, steps, t0 = [], 0, time.perf_counter()
    for seed, actions in zip(seeds, episodes, strict=True):
        env.reset(seed=seed)
        lengths.append(np.array([env.step(a)[4]["length"] for a in actions]))
        steps += len(actions)
    return time.perf_counter() - t0, steps, lengths


def replay_bare(env: CavityLengthEnv, seeds: list[int], episodes: list[list[int]]) -> float:
    """The same flights as bare advance() calls: the depth held within the env's limits at
    each decision (the env splits the step at a level-off instead), no observation."""
    cfg, params = env.config, env.cavity_params
    lo, hi = cfg.depth_limits
    starts = [env.reset(seed=s)[1] for s in seeds]
    t0 = time.perf_counter()
    for start, actions in zip(starts, episodes, strict=True):
        model = CavityModel(params)
        speed, depth, rate = start["speed"], start["depth"], start["depth_rate"]
        inputs = CavityInputs(ventilation_mass_flow=start["mass_flow"])
        x = 0.0
        for k in range(len(actions) + 1):
            w = rate if (lo < depth or rate > 0.0) and (depth < hi or rate < 0.0) else 0.0
            vx = math.sqrt(speed ** 2 - w ** 2)
            inputs.cavitator_position = np.array([x, -depth, 0.0])
            inputs.cavitator_velocity = np.array([vx, -w, 0.0])
            inputs.attitude = np.array([0.0, math.atan2(-w, vx), 0.0])
            if k == 0:
                model.initialize(inputs)
                continue
            inputs.ventilation_mass_flow = float(LEVELS[actions[k - 1]])
            model.advance(cfg.decision_interval, inputs)
            x += vx * cfg.decision_interval
            depth = min(max(depth + w * cfg.decision_interval, lo), hi)
    return time.perf_counter() - t0


def accuracy(seeds: list[int], coarse_dts: list[float]) -> None:
    fine = CavityLengthEnv(cavity_dt=1e-4, termination_error=0.5)
    episodes = record(fine, seeds)
    _, _, reference = replay_env(fine, seeds, episodes)
    print("\nlength difference, replayed actions, coarse internal step vs 1e-4 s "
          "(max |dL| per episode, m):")
    for dt in coarse_dts:
        env = CavityLengthEnv(cavity_dt=dt, termination_error=100.0)
        _, _, lengths = replay_env(env, seeds, episodes)
        worst = np.array([np.abs(a - b).max() for a, b in zip(lengths, reference, strict=True)])
        # pulsating cavities (sigma_v / sigma_c above ~2.7) are unstable: their onset time is
        # set by round-off, so replays part ways whatever the step; report them apart
        stable = worst < 0.02

        def median(x: np.ndarray) -> float:
            return float(np.median(x)) if x.size else math.nan

        print(f"  dt = {dt:g} s: stable episodes {stable.sum()}/{len(worst)}, median "
              f"{median(worst[stable]):.4f}, max {worst[stable].max(initial=0.0):.4f}; "
              f"the others (self-oscillating cavity) median {median(worst[~stable]):.3f}")


def training_metadata(path: Path) -> None:
    if not path.is_file():
        print(f"\nno policy at {path}")
        return
    meta = DqnPolicy.load(path).metadata
    print(f"\ntraining of {path.name} (from its metadata): "
          f"{meta.get('train_wall_time_s', math.nan):.0f} s wall for {meta.get('episodes')} "
          f"episodes, {meta.get('env_steps')} env steps, {meta.get('gradient_updates')} "
          f"updates; {meta.get('env_wall_time_s', math.nan):.0f} s in the env "
          f"({meta.get('env_steps_per_s', math.nan):.0f} steps/s); seed {meta.get('seed')}")
    if "test_mean" in meta:
        print(f"  last-50 training reward {meta['final_mean_reward_last50']:.1f}; test mean "
              f"{meta['test_mean']:.1f}, min {meta['test_min']:.1f}, max {meta['test_max']:.1f}")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--episodes", type=int, default=20)
    p.add_argument("--cavity-dt", type=float, default=5e-4)
    p.add_argument("--accuracy", action="store_true")
    p.add_argument("--repeat", type=int, default=3, help="timing repetitions (best kept)")
    p.add_argument("--policy", type=Path, default=POLICY)
    args = p.parse_args(argv)

    seeds = list(range(100, 100 + args.episodes))
    env = CavityLengthEnv(cavity_dt=args.cavity_dt)
    episodes = record(env, seeds)
    # alternate the two and keep the best of each: the machine may be shared
    walls_env, walls_bare = [], []
    for _ in range(args.repeat):
        wall, steps, _ = replay_env(env, seeds, episodes)
        walls_env.append(wall)
        walls_bare.append(replay_bare(env, seeds, episodes))
    wall_env, wall_bare = min(walls_env), min(walls_bare)
    sim = steps * env.config.decision_interval
    print(f"env (cavity dt {args.cavity_dt:g} s, decision {env.config.decision_interval:g} s): "
          f"{steps} steps = {sim:.1f} s simulated in {wall_env:.2f} s -> "
          f"{steps / wall_env:.0f} steps/s ({sim / wall_env:.1f} x real time)")
    print(f"bare CavityModel.advance loop, same flights: {wall_bare:.2f} s -> "
          f"{steps / wall_bare:.0f} steps/s; env / bare wall time = {wall_env / wall_bare:.3f} "
          f"(best of {args.repeat})")
    if args.accuracy:
        accuracy(seeds, [args.cavity_dt, 1e-3])
    training_metadata(args.policy)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
