"""Write the HDF5 demonstration fixtures that sam-data's `hdf5` tests read.

- `minari/hopper-random-v0/`: a real Minari dataset, recorded by the `minari` package's own
  `DataCollector` on Gymnasium's Hopper-v5 (3 episodes of a seeded uniform-random policy, reset
  seeds 0, 1, 2); the directory is what `minari` writes under MINARI_DATASETS_PATH
  (`data/main_data.hdf5`, `data/metadata.json`).
- `d4rl_hopper_random.hdf5`: the same transitions as one D4RL-style flat file written with h5py
  (`observations`, `actions`, `rewards`, `terminals`, `timeouts`, `next_observations`),
  gzip-compressed in chunks, so the loader's deflate path is exercised.
- `d4rl_no_next.hdf5`: the same, without `next_observations` and with float32 flags (the oldest
  D4RL files).
- hostile files written with h5py: `minari_dict_obs.hdf5` (observations as a group),
  `minari_missing_rewards.hdf5`, `minari_ragged.hdf5` (one observation too few),
  `minari_nan.hdf5`, `minari_bad_sum.hdf5` (rewards changed after `rewards_sum` was written),
  `huge_declared.hdf5` (a dataset declaring 88 GB in a file of a few KB: chunks never written),
  `budget_bomb.hdf5` (264 MB declared, under the per-array limit, in a few KB).
- `minari/sam/invertedpendulum/expert-v0/`: the first 2 episodes of the shipped
  `data/demos/InvertedPendulum-v5.npz`, written by `minari` (tools/npz_to_minari.py).
- `expected.json`: per-episode lengths, returns and first/last observations, computed here with
  h5py from the Minari file, for the Rust tests to compare against.

Usage (needs `pip install "minari[create]" "gymnasium[mujoco]==1.4.0" mujoco==3.17.0 h5py`):
    python3 tools/gen_hdf5_fixtures.py
"""

import json
import os
import pathlib
import shutil
import subprocess
import sys
import tempfile

import h5py
import numpy as np

OUT = pathlib.Path(__file__).resolve().parent.parent / "sam-data" / "tests" / "fixtures" / "hdf5"
DATASET_ID = "mujoco/hopper/random-v0"


def record_minari(target: pathlib.Path):
    """Records 3 random Hopper-v5 episodes with minari's DataCollector into `target`."""
    with tempfile.TemporaryDirectory() as root:
        os.environ["MINARI_DATASETS_PATH"] = root
        import gymnasium as gym
        import minari  # noqa: F401  (DataCollector needs the package's registration)
        from minari import DataCollector

        env = DataCollector(gym.make("Hopper-v5"), record_infos=False)
        rng = np.random.default_rng(0)
        for seed in range(3):
            env.reset(seed=seed)
            while True:
                action = rng.uniform(-1.0, 1.0, 3).astype(np.float32)
                _, _, terminated, truncated, _ = env.step(action)
                if terminated or truncated:
                    break
        env.create_dataset(
            dataset_id=DATASET_ID,
            algorithm_name="uniform random (numpy default_rng(0))",
            author="sam test fixtures",
            description="3 random Hopper-v5 episodes for sam-data's Minari loader tests",
        )
        env.close()
        src = pathlib.Path(root) / DATASET_ID
        if target.exists():
            shutil.rmtree(target)
        shutil.copytree(src, target)


def episodes(path: pathlib.Path):
    with h5py.File(path, "r") as f:
        names = sorted(f.keys(), key=lambda k: int(k.split("_")[1]))
        return [
            {k: np.asarray(f[n][k]) for k in
             ("observations", "actions", "rewards", "terminations", "truncations")}
            for n in names
        ]


def write_d4rl(path, eps, next_obs=True, float_flags=False, compress=True):
    obs = np.concatenate([e["observations"][:-1] for e in eps]).astype(np.float32)
    nxt = np.concatenate([e["observations"][1:] for e in eps]).astype(np.float32)
    act = np.concatenate([e["actions"] for e in eps]).astype(np.float32)
    rew = np.concatenate([e["rewards"] for e in eps]).astype(np.float32)
    term = np.concatenate([e["terminations"] for e in eps])
    tout = np.concatenate([e["truncations"] for e in eps])
    if float_flags:
        term, tout = term.astype(np.float32), tout.astype(np.float32)
    kw = dict(compression="gzip", chunks=True) if compress else {}
    with h5py.File(path, "w") as f:
        f.create_dataset("observations", data=obs, **kw)
        f.create_dataset("actions", data=act, **kw)
        f.create_dataset("rewards", data=rew, **kw)
        f.create_dataset("terminals", data=term, **kw)
        f.create_dataset("timeouts", data=tout, **kw)
        if next_obs:
            f.create_dataset("next_observations", data=nxt, **kw)


def write_minari_like(path, eps, edit):
    """A Minari-layout file with h5py, `edit(group_index, group)` changing what it wants."""
    with h5py.File(path, "w") as f:
        for i, e in enumerate(eps):
            g = f.create_group(f"episode_{i}")
            for k, v in e.items():
                g.create_dataset(k, data=v)
            g.attrs["total_steps"] = len(e["actions"])
            g.attrs["rewards_sum"] = float(np.sum(e["rewards"]))
            edit(i, g)


def main():
    OUT.mkdir(parents=True, exist_ok=True)
    minari_dir = OUT / "minari" / "hopper-random-v0"
    record_minari(minari_dir)
    main_file = minari_dir / "data" / "main_data.hdf5"
    eps = episodes(main_file)

    write_d4rl(OUT / "d4rl_hopper_random.hdf5", eps)
    write_d4rl(OUT / "d4rl_no_next.hdf5", eps, next_obs=False, float_flags=True, compress=False)

    def dict_obs(i, g):
        if i == 1:
            del g["observations"]
            sub = g.create_group("observations")
            sub.create_dataset("position", data=eps[1]["observations"][:, :5])
            sub.create_dataset("velocity", data=eps[1]["observations"][:, 5:])

    def missing_rewards(i, g):
        if i == 2:
            del g["rewards"]

    def ragged(i, g):
        if i == 0:
            o = eps[0]["observations"][:-1]
            del g["observations"]
            g.create_dataset("observations", data=o)

    def nan(i, g):
        if i == 1:
            o = eps[1]["observations"].copy()
            o[7, 3] = np.nan
            del g["observations"]
            g.create_dataset("observations", data=o)

    def bad_sum(i, g):
        if i == 2:
            r = eps[2]["rewards"].copy()
            r[4] += 1.0
            del g["rewards"]
            g.create_dataset("rewards", data=r)

    write_minari_like(OUT / "minari_dict_obs.hdf5", eps, dict_obs)
    write_minari_like(OUT / "minari_missing_rewards.hdf5", eps, missing_rewards)
    write_minari_like(OUT / "minari_ragged.hdf5", eps, ragged)
    write_minari_like(OUT / "minari_nan.hdf5", eps, nan)
    write_minari_like(OUT / "minari_bad_sum.hdf5", eps, bad_sum)

    with h5py.File(OUT / "huge_declared.hdf5", "w") as f:
        f.create_dataset("observations", shape=(10**9, 11), dtype="f8", chunks=(1024, 11))
        f.create_dataset("actions", shape=(10**9, 3), dtype="f4", chunks=(1024, 3))
        f.create_dataset("rewards", shape=(10**9,), dtype="f4", chunks=(1024,))
        f.create_dataset("terminals", shape=(10**9,), dtype="?", chunks=(1024,))
    with h5py.File(OUT / "budget_bomb.hdf5", "w") as f:
        f.create_dataset("observations", shape=(6_000_000, 11), dtype="f4", chunks=(65536, 11))
        f.create_dataset("actions", shape=(6_000_000, 3), dtype="f4", chunks=(65536, 3))
        f.create_dataset("rewards", shape=(6_000_000,), dtype="f4", chunks=(65536,))
        f.create_dataset("terminals", shape=(6_000_000,), dtype="?", chunks=(65536,))

    expected = {
        "dataset_id": DATASET_ID,
        "env_id": "Hopper-v5",
        "episodes": [
            {
                "length": int(len(e["actions"])),
                "return": float(np.sum(e["rewards"])),
                "terminated": bool(e["terminations"][-1]),
                "truncated": bool(e["truncations"][-1]),
                "first_obs": [float(x) for x in e["observations"][0]],
                "last_next_obs": [float(x) for x in e["observations"][-1]],
                "first_action": [float(x) for x in e["actions"][0]],
            }
            for e in eps
        ],
    }
    (OUT / "expected.json").write_text(json.dumps(expected, indent=1) + "\n")
    repo = pathlib.Path(__file__).resolve().parent.parent
    subprocess.run(
        [sys.executable, str(repo / "tools" / "npz_to_minari.py"),
         str(repo / "data" / "demos" / "InvertedPendulum-v5.npz"), str(OUT / "minari"),
         "--episodes", "2"],
        check=True,
    )
    for p in sorted(OUT.rglob("*")):
        if p.is_file():
            print(f"{p.relative_to(OUT)}: {p.stat().st_size} bytes")


if __name__ == "__main__":
    main()
