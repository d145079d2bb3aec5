#!/usr/bin/env python3
"""Peer for `retarget`: mink (differential IK, PyPI `mink`) fitting the same site targets onto
the same MJCF models, against ours, in one run.

The targets are the MuscleMimic sites of a Schwartz 2008 walk (Free bin) on MM240-3D, written
by our `retarget` as a trajectory .npz; both solvers fit those sites (positions and
orientations, with the default match table's weights) onto MM240-3D and MM240-2D, frame by
frame, warm-started from the previous frame. mink is run as a correct QP: one equality task
holding every joint coupling (cost 1e3), configuration limits, and iterations per
frame until the weighted error stops falling (MuscleMimic stops at a 1e-3 drop; we iterate to
a 1e-9 relative drop so its accuracy is the best mink reaches).

Printed per target: ms per frame for both, the speed ratio, the mean per-site position RMSE
of each per-frame fit (before our smoothing), and the coupling residual mink leaves.

Run from the repository root, in a virtual environment with the pinned peers:
    python3 -m venv /tmp/peer && /tmp/peer/bin/pip install mujoco==3.17.0 mink==1.3.0 daqp numpy
    /tmp/peer/bin/python benches/peers/mink_retarget.py
"""

import json
import subprocess
import sys
import tempfile
import time
import tomllib
from pathlib import Path

import mink
import mujoco
import numpy as np

ROOT = Path(__file__).resolve().parents[2]
TARGETS = ["mm240-3d", "mm240-2d"]
MAX_ITERATIONS = 50
RELATIVE_DROP = 1e-9


def cargo(*args):
    cmd = ["cargo", "run", "--quiet", "--release", "--bin", *args]
    return subprocess.run(cmd, cwd=ROOT, check=True, capture_output=True, text=True).stdout


def model_path(name):
    return json.loads(cargo("mjcf", "--", "info", name, "--json"))["model"]


def weights():
    text = (ROOT / "src/retarget/default_match.toml").read_text()
    return tomllib.loads(text)["sites"]


def fit_mink(xml, names, w, site_xpos, site_xmat):
    model = mujoco.MjModel.from_xml_path(xml)
    config = mink.Configuration(model)
    tasks = [
        mink.FrameTask(n, "site", position_cost=w[n]["position"],
                       orientation_cost=w[n]["rotation"], lm_damping=1e-3)
        for n in names
    ]
    # One equality task for every coupling (MuscleMimic 0.1.0 builds one per equality, 9x
    # slower); as a hard constraint daqp finds the QP infeasible at the coupled limits.
    equality = [mink.EqualityConstraintTask(model, cost=1e3)] if model.neq else []
    limits = [mink.ConfigurationLimit(model)]

    def cost():
        return sum(float(np.sum(t.compute_error(config) ** 2 * np.repeat(
            [t.cost[0] ** 2, t.cost[3] ** 2], 3))) for t in tasks)

    q = []
    worst_coupling = 0.0
    started = time.perf_counter()
    for f in range(site_xpos.shape[0]):
        for t, (p, m) in zip(tasks, zip(site_xpos[f], site_xmat[f])):
            t.set_target(mink.SE3.from_rotation_and_translation(
                mink.SO3.from_matrix(m.reshape(3, 3).astype(float)), p.astype(float)))
        before = cost()
        for _ in range(MAX_ITERATIONS):
            v = mink.solve_ik(config, tasks + equality, 1.0, "daqp", damping=1e-6,
                              limits=limits)
            config.integrate_inplace(v, 1.0)
            now = cost()
            if before - now <= RELATIVE_DROP * max(before, 1e-300):
                break
            before = now
        q.append(config.q.copy())
        if equality:
            worst_coupling = max(worst_coupling,
                                 float(np.max(np.abs(equality[0].compute_error(config)))))
    per_frame = (time.perf_counter() - started) / site_xpos.shape[0]
    # Site RMSE of the fitted frames.
    data = mujoco.MjData(model)
    ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, n) for n in names]
    err = np.zeros((len(q), len(names)))
    for f, qf in enumerate(q):
        data.qpos[:] = qf
        mujoco.mj_kinematics(model, data)
        err[f] = np.linalg.norm(data.site_xpos[ids] - site_xpos[f], axis=1)
    return per_frame, err, worst_coupling


def main():
    w = weights()
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        src = tmp / "free_mm240-3d.npz"
        cargo("retarget", "--", "--motion", "schwartz2008:Free", "--target", "mm240-3d",
              "--out", str(src))
        npz = np.load(src)
        all_names = [str(s) for s in npz["site_names"]]
        names = sorted(w)
        cols = [all_names.index(n) for n in names]
        site_xpos = npz["site_xpos"][:, cols]
        site_xmat = npz["site_xmat"][:, cols]
        print(f"targets: {len(names)} MuscleMimic sites x {site_xpos.shape[0]} frames "
              f"(Schwartz 2008 Free, on MM240-3D)")
        print(f"{'target':10} {'ours ms/frame':>14} {'mink ms/frame':>14} {'speed-up':>9} "
              f"{'ours RMSE mm':>13} {'mink RMSE mm':>13} {'mink coupling':>17}")
        for target in TARGETS:
            report = tmp / f"{target}.json"
            cargo("retarget", "--", "--motion", str(src), "--target", target,
                  "--out", str(tmp / f"{target}.npz"), "--report", str(report))
            ours = json.loads(report.read_text())
            ours_rmse = 1e3 * ours["mean_fit_site_position_rmse"]
            per_frame, err, coupling = fit_mink(model_path(target), names, w, site_xpos,
                                                site_xmat)
            mink_rmse = 1e3 * float(np.mean(np.sqrt(np.mean(err ** 2, axis=0))))
            print(f"{target:10} {ours['fit_ms_per_frame']:14.2f} {1e3 * per_frame:14.2f} "
                  f"{1e3 * per_frame / ours['fit_ms_per_frame']:8.0f}x "
                  f"{ours_rmse:13.3f} {mink_rmse:13.3f} {coupling:17.1e}")
        print("RMSE: mean over sites of each site's position RMSE over all frames, of the "
              "per-frame fits (before our smoothing; after it ours is in the --report JSON).")
        print("mink coupling: largest joint-equality residual mink leaves (ours holds them "
              "exactly: dependent joints follow their polynomials).")


if __name__ == "__main__":
    sys.exit(main())
