"""Generate the Gymnasium parity fixture used by sam-envs/tests/parity.rs.

For each task: several initial states drawn by Gymnasium's own reset (seeds 100, 101, ...),
injected into the unwrapped env with set_state, then 250 random float32 actions (uniform over the
action box, scaled by 1 in even segments and by 0.2 in odd ones so that balancing tasks spend time
both upright and falling); after each step the observation, reward and terminated flag are
recorded. Segments continue past termination, as Gymnasium allows, to cover more states. The Rust test injects the same states, replays the same actions and compares.

Usage (needs `pip install gymnasium==1.4.0 mujoco==3.17.0`):
    python3 tools/gen_parity_fixtures.py
"""

import json
import pathlib

import gymnasium as gym
import mujoco
import numpy as np

assert mujoco.__version__ == "3.17.0", mujoco.__version__
assert gym.__version__ == "1.4.0", gym.__version__

TASKS = ["InvertedPendulum-v5", "InvertedDoublePendulum-v5", "Reacher-v5", "Hopper-v5", "Walker2d-v5"]
SEGMENTS = 4
MAX_STEPS = 250
OUT = pathlib.Path(__file__).resolve().parent.parent / "sam-envs" / "tests" / "fixtures" / "gymnasium_v5_parity.json"


def main():
    fixture = {"gymnasium": gym.__version__, "mujoco": mujoco.__version__, "tasks": {}}
    for k, task in enumerate(TASKS):
        env = gym.make(task).unwrapped
        rng = np.random.default_rng(1000 + k)
        segments = []
        for s in range(SEGMENTS):
            env.reset(seed=100 + s)
            qpos = env.data.qpos.copy()
            qvel = env.data.qvel.copy()
            env.set_state(qpos, qvel)
            obs0 = env._get_obs()
            low, high = env.action_space.low, env.action_space.high
            actions, obs, rewards, terms = [], [], [], []
            for _ in range(MAX_STEPS):
                scale = 1.0 if s % 2 == 0 else 0.2
                a = (scale * rng.uniform(low, high)).astype(np.float32)
                o, r, term, trunc, _ = env.step(a)
                assert not trunc
                actions.append([float(x) for x in a])
                obs.append([float(x) for x in o])
                rewards.append(float(r))
                terms.append(bool(term))
            segments.append({
                "qpos": [float(x) for x in qpos],
                "qvel": [float(x) for x in qvel],
                "obs0": [float(x) for x in obs0],
                "actions": actions,
                "obs": obs,
                "rewards": rewards,
                "terminated": terms,
            })
        fixture["tasks"][task] = segments
        print(task, [len(s["actions"]) for s in segments])
    tmp = OUT.with_suffix(".tmp")
    tmp.write_text(json.dumps(fixture, separators=(",", ":")))
    tmp.rename(OUT)
    print(f"wrote {OUT} ({OUT.stat().st_size} bytes)")


if __name__ == "__main__":
    main()
