"""Checks a musclebench reference .npz against MuscleMimic / LocoMuJoCo's trajectory layout.

    python3 docs/scripts/check_npz.py REF.npz [path/to/loco_mujoco]

Needs numpy. With the path of a loco_mujoco source tree (e.g. unpacked from the musclemimic
0.1.0 wheel; it also needs jax and flax), it also loads the file with LocoMuJoCo's own
Trajectory.load.
"""
import sys

import numpy as np

DATA = ["qpos", "qvel", "xpos", "xquat", "cvel", "subtree_com", "site_xpos", "site_xmat", "split_points"]
INFO = ["joint_names", "frequency", "body_names", "site_names"]
MODEL = ["njnt", "jnt_type", "nbody", "body_rootid", "body_weldid", "body_mocapid", "body_pos",
         "body_quat", "body_ipos", "body_iquat", "nsite", "site_bodyid", "site_pos", "site_quat"]

d = np.load(sys.argv[1], allow_pickle=True)
missing = [k for k in DATA + INFO + MODEL if k not in d.files]
assert not missing, f"missing keys: {missing}"
t, nq = d["qpos"].shape
nv = d["qvel"].shape[1]
nb, ns = int(d["nbody"]), int(d["nsite"])
assert d["qvel"].shape[0] == t and d["split_points"].tolist() == [0, t]
assert d["xpos"].shape == (t, nb, 3) and d["xquat"].shape == (t, nb, 4) and d["cvel"].shape == (t, nb, 6)
assert d["site_xpos"].shape == (t, ns, 3) and d["site_xmat"].shape == (t, ns, 9)
assert len(d["joint_names"]) == int(d["njnt"]) == len(d["jnt_type"])
sizes = {0: (7, 6), 2: (1, 1), 3: (1, 1)}
assert sum(sizes[int(j)][0] for j in d["jnt_type"]) == nq and sum(sizes[int(j)][1] for j in d["jnt_type"]) == nv
assert np.allclose(np.linalg.norm(d["xquat"], axis=2), 1.0, atol=1e-5)
print(f"ok: {t} frames at {float(d['frequency']):.1f} Hz, nq {nq}, nv {nv}, {nb} bodies, {ns} sites")

if len(sys.argv) > 2:
    sys.path.insert(0, sys.argv[2])
    from loco_mujoco.trajectory.dataclasses import Trajectory

    traj = Trajectory.load(sys.argv[1], backend=np)
    print("LocoMuJoCo Trajectory.load:", traj.data.qpos.shape, traj.info.frequency)
