"""Write small demonstration files with numpy, in the layouts sam-data reads.

The Rust tests (sam-data/tests/demos.rs) load them and check every value, so the expected
numbers are derived here from a fixed formula: trajectory i, step t has
obs = [i, t, 0.5] (+ per-dim offsets), action = [i + t / 10, -t], reward = i + t / 100.
Usage: python3 tools/gen_demo_fixtures.py   (needs numpy)
"""

import pathlib

import numpy as np

OUT = pathlib.Path(__file__).resolve().parent.parent / "sam-data" / "tests" / "fixtures"
OUT.mkdir(parents=True, exist_ok=True)
LENS = [5, 3, 4]
T = max(LENS)
OBS, ACT = 3, 2


def obs(i, t):
    return [i, t, 0.5 + i]


def act(i, t):
    return [i + t / 10, -t]


def rew(i, t):
    return i + t / 100


# SAM layout: dense (N, T, dim), zero padded, ep_lens gives true lengths.
obs0 = np.zeros((3, T, OBS), np.float32)
obs1 = np.zeros((3, T, OBS), np.float32)
acs = np.zeros((3, T, ACT), np.float32)
env_rews = np.zeros((3, T), np.float64)
dones1 = np.zeros((3, T), np.float64)
for i, n in enumerate(LENS):
    for t in range(n):
        obs0[i, t] = obs(i, t)
        obs1[i, t] = obs(i, t + 1)
        acs[i, t] = act(i, t)
        env_rews[i, t] = rew(i, t)
    dones1[i, n - 1] = 1.0 if i != 1 else 0.0  # trajectory 1 ends without a done flag
ep_lens = np.array(LENS, np.int64)
ep_env_rets = env_rews.sum(axis=1)
np.savez(OUT / "sam_layout.npz", obs0=obs0, acs=acs, env_rews=env_rews, dones1=dones1,
         obs1=obs1, ep_lens=ep_lens, ep_env_rets=ep_env_rets)
np.savez_compressed(OUT / "sam_layout_compressed.npz", obs0=obs0, acs=acs, env_rews=env_rews,
                    dones1=dones1, obs1=obs1, ep_lens=ep_lens, ep_env_rets=ep_env_rets)

# The authors' original files: one object array per key (pickled). Must be refused.
obj = np.empty(3, dtype=object)
for i, n in enumerate(LENS):
    obj[i] = obs0[i, :n]
np.savez(OUT / "sam_object_arrays.npz", obs0=obj, acs=obj, env_rews=obj, dones1=obj, obs1=obj,
         ep_lens=ep_lens, ep_env_rets=ep_env_rets)

# OpenAI baselines GAIL layout: (N, T, dim), all trajectories of length T (time-limited).
N = 2
b_obs = np.array([[obs(i, t) for t in range(4)] for i in range(N)], np.float64)
b_acs = np.array([[act(i, t) for t in range(4)] for i in range(N)], np.float32)
b_rews = np.array([[rew(i, t) for t in range(4)] for i in range(N)], np.float32)
np.savez(OUT / "baselines_layout.npz", obs=b_obs, acs=b_acs, rews=b_rews, ep_rets=b_rews.sum(axis=1))

# Flat baselines-style layout with episode starts: 7 transitions, episodes of 4 and 3.
f_obs = np.array([obs(0, t) for t in range(4)] + [obs(1, t) for t in range(3)], np.float32)
f_acs = np.array([act(0, t) for t in range(4)] + [act(1, t) for t in range(3)], np.float32)
f_rews = np.array([rew(0, t) for t in range(4)] + [rew(1, t) for t in range(3)], np.float32)
starts = np.array([1, 0, 0, 0, 1, 0, 0], bool)
np.savez(OUT / "baselines_flat_starts.npz", obs=f_obs, acs=f_acs, rews=f_rews,
         episode_starts=starts, ep_rets=np.array([f_rews[:4].sum(), f_rews[4:].sum()]))

# Broken files.
np.savez(OUT / "missing_key.npz", obs0=obs0, acs=acs, ep_lens=ep_lens)
bad = env_rews.copy()
bad[0, 2] = np.nan
np.savez(OUT / "nan_reward.npz", obs0=obs0, acs=acs, env_rews=bad, dones1=dones1, obs1=obs1,
         ep_lens=ep_lens, ep_env_rets=ep_env_rets)
np.savez(OUT / "ragged.npz", obs0=obs0, acs=acs[:2], env_rews=env_rews, dones1=dones1, obs1=obs1,
         ep_lens=ep_lens, ep_env_rets=ep_env_rets)
np.savez(OUT / "bad_lengths.npz", obs0=obs0, acs=acs, env_rews=env_rews, dones1=dones1,
         obs1=obs1, ep_lens=np.array([5, 9, 4]), ep_env_rets=ep_env_rets)
# A well-formed zip whose ep_lens npy header claims 10^15 rows (correct CRC, lying header).
import zipfile

desc = "{'descr': '<i8', 'fortran_order': False, 'shape': (1000000000000000,), }"
pad = (64 - (10 + len(desc) + 1) % 64) % 64
header = b"\x93NUMPY\x01\x00" + (len(desc) + 1 + pad).to_bytes(2, "little") + desc.encode() + b" " * pad + b"\n"
src = zipfile.ZipFile(OUT / "sam_layout.npz")
with zipfile.ZipFile(OUT / "absurd_header.npz", "w") as z:
    for name in src.namelist():
        z.writestr(name, header + ep_lens.tobytes() if name == "ep_lens.npy" else src.read(name))

for p in sorted(OUT.glob("*.npz")):
    print(p.name, p.stat().st_size)
