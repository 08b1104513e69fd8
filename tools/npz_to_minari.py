"""Turn a demonstration file in sam's native npz layout into a Minari dataset, written by the
`minari` package itself (`minari.create_dataset_from_buffers`).

The episodes are the npz file's (the project's own TD3 experts recorded them on sam's
Gymnasium-v5 tasks); observations are stored one longer than actions, as Minari does, with each
episode's final next observation last. The dataset directory is `OUT/<dataset id>/`, loadable
with `--demo-file OUT/<dataset id>` by the training examples and `minari.load_dataset` in Python.

Usage (needs `pip install "minari[create]" "gymnasium[mujoco]==1.4.0" mujoco==3.17.0`):
    python3 tools/npz_to_minari.py data/demos/Hopper-v5.npz OUT_DIR [--episodes N]
e.g. python3 tools/npz_to_minari.py data/demos/Hopper-v5.npz /tmp/minari --episodes 4
    -> /tmp/minari/sam/hopper/expert-v0
"""

import argparse
import json
import os
import pathlib
import tempfile
import shutil

import numpy as np


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("npz")
    ap.add_argument("out")
    ap.add_argument("--episodes", type=int, default=None, help="first N episodes (default all)")
    args = ap.parse_args()

    d = np.load(args.npz)
    meta = json.loads(bytes(d["metadata"]).decode())
    env_id = meta["env_id"]
    lengths = d["lengths"]
    if "next_obs" in d.files:
        raise SystemExit("subsampled files (with next_obs) have no whole episodes to convert")
    n = len(lengths) if args.episodes is None else min(args.episodes, len(lengths))
    task = env_id.split("-")[0].lower()
    dataset_id = f"sam/{task}/expert-v0"

    with tempfile.TemporaryDirectory() as root:
        os.environ["MINARI_DATASETS_PATH"] = root
        import gymnasium as gym
        import minari
        from minari.data_collector import EpisodeBuffer

        buffers = []
        start = 0
        for i in range(n):
            L = int(lengths[i])
            obs = np.concatenate([d["obs"][start:start + L], d["final_next_obs"][i:i + 1]])
            buffers.append(EpisodeBuffer(
                id=i,
                observations=obs.astype(np.float64),
                actions=d["actions"][start:start + L],
                rewards=d["rewards"][start:start + L].tolist(),
                terminations=d["terminated"][start:start + L].tolist(),
                truncations=d["truncated"][start:start + L].tolist(),
            ))
            start += L
        minari.create_dataset_from_buffers(
            dataset_id=dataset_id,
            buffer=buffers,
            env=gym.make(env_id),
            algorithm_name="TD3 expert of sam (data/experts), deterministic",
            author="sam",
            description=f"{n} episodes of {args.npz}, converted by tools/npz_to_minari.py",
        )
        target = pathlib.Path(args.out) / dataset_id
        if target.exists():
            shutil.rmtree(target)
        shutil.copytree(pathlib.Path(root) / dataset_id, target)
    print(f"{target}: {n} episodes of {env_id}")


if __name__ == "__main__":
    main()
