"""Gymnasium's env.step throughput on the same action sequences as sam-envs/benches/env_step.rs.

Replays 1000 uniform random actions per repetition with reset on episode end, on the
TimeLimit-wrapped env from gym.make (what users call). Prints steps per second (median of 20).
Usage: python3 tools/bench_gymnasium.py
"""

import time

import gymnasium as gym
import mujoco
import numpy as np

TASKS = ["InvertedPendulum-v5", "InvertedDoublePendulum-v5", "Reacher-v5", "Hopper-v5", "Walker2d-v5"]

for task in TASKS:
    env = gym.make(task)
    rng = np.random.default_rng(0)
    space = env.action_space
    actions = [rng.uniform(space.low, space.high).astype(np.float32) for _ in range(1000)]
    rates = []
    for _ in range(20):
        env.reset(seed=0)
        t0 = time.perf_counter()
        for a in actions:
            _, _, term, trunc, _ = env.step(a)
            if term or trunc:
                env.reset()
        rates.append(1000 / (time.perf_counter() - t0))
    # The same physics from Python without Gymnasium: ctrl, frame_skip x mj_step, same resets.
    env.reset(seed=0)
    done = []
    for a in actions:
        _, _, term, trunc, _ = env.step(a)
        done.append(term or trunc)
        if term or trunc:
            env.reset()
    u = env.unwrapped
    m, d, fs = u.model, u.data, u.frame_skip
    raw = []
    for _ in range(20):
        t0 = time.perf_counter()
        mujoco.mj_resetData(m, d)
        mujoco.mj_forward(m, d)
        for a, dn in zip(actions, done):
            d.ctrl[:] = a
            mujoco.mj_step(m, d, nstep=fs)
            if dn:
                mujoco.mj_resetData(m, d)
                mujoco.mj_forward(m, d)
        raw.append(1000 / (time.perf_counter() - t0))
    print(f"{task}: env.step {np.median(rates):.0f} steps/s, raw mj_step from Python "
          f"{np.median(raw):.0f} steps/s (medians of 20 x 1000 steps)")
