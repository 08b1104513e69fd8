"""Convert the SAM authors' demonstration files (one pickled object array per key) to dense arrays.

The original files hold, for each key of obs0, acs, env_rews, dones1, obs1, an object array with
one per-trajectory array inside. sam refuses pickled arrays (loading a pickle can run code), so
this script pads them to (trajectories, T, dim) with zeros and writes ep_lens with the true
lengths. Only run it on files you trust.

Usage: python3 tools/convert_object_npz.py IN.npz OUT.npz
"""

import sys

import numpy as np

KEYS = ["obs0", "acs", "env_rews", "dones1", "obs1"]


def main(src, dst):
    d = np.load(src, allow_pickle=True)
    per_key = {k: [np.asarray(x) for x in d[k]] for k in KEYS}
    lens = np.array([len(x) for x in per_key["obs0"]], np.int64)
    T = int(lens.max())
    out = {}
    for k, trajs in per_key.items():
        tail = trajs[0].shape[1:]
        dense = np.zeros((len(trajs), T) + tail, np.float64 if k in ("env_rews", "dones1") else np.float32)
        for i, x in enumerate(trajs):
            dense[i, : len(x)] = x
        out[k] = dense
    out["ep_lens"] = lens
    out["ep_env_rets"] = np.asarray(d["ep_env_rets"], np.float64).reshape(-1) if "ep_env_rets" in d else out["env_rews"].sum(axis=1)
    np.savez(dst, **out)
    print(f"wrote {dst}: {len(lens)} trajectories, T = {T}")


if __name__ == "__main__":
    main(*sys.argv[1:3])
