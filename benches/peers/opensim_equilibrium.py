#!/usr/bin/env python3
"""Peer benchmark: OpenSim 4.6's Millard2012EquilibriumMuscle equilibrium solves against ours,
on the same cases (../shared/reference/millard-opensim-4.6/static.csv), in the same run.

    python3 -m pip install opensim==4.6
    python3 benches/peers/opensim_equilibrium.py [--reps 20] [--rounds 7]

The two sides' rounds alternate, and each reports its best round.

Each case is one muscle from the ground origin to a body on a slider along x, so the MTU length
is the slider coordinate (as in the reference's README). OpenSim is timed on
Muscle.computeInitialFiberEquilibrium (what Model.equilibrateMuscles runs per muscle); ours on
Millard::equilibrium through `cargo bench --bench muscle -- --equilibrium-only`.
"""
import argparse
import csv
import json
import os
import platform
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.abspath(os.path.join(HERE, "..", ".."))
CASES = os.path.join(ROOT, "..", "shared", "reference", "millard-opensim-4.6", "static.csv")


def build(row, osim):
    model = osim.Model()
    model.setGravity(osim.Vec3(0, 0, 0))
    body = osim.Body("b", 1.0, osim.Vec3(0), osim.Inertia(1e-3))
    model.addBody(body)
    joint = osim.SliderJoint("slider", model.getGround(), body)
    coord = joint.updCoordinate()
    coord.setName("x")
    coord.setRangeMin(0.0)
    coord.setRangeMax(10.0)
    model.addJoint(joint)
    m = osim.Millard2012EquilibriumMuscle(
        row["muscle"], float(row["max_isometric_force"]), float(row["optimal_fiber_length"]),
        float(row["tendon_slack_length"]), float(row["pennation_angle_at_optimal"]))
    m.setFiberDamping(float(row["fiber_damping"]))
    m.addNewPathPoint("origin", model.getGround(), osim.Vec3(0, 0, 0))
    m.addNewPathPoint("insertion", body, osim.Vec3(0, 0, 0))
    model.addForce(m)
    state = model.initSystem()
    coord = model.getCoordinateSet().get("x")
    coord.setValue(state, float(row["mtu_length"]))
    m.setActivation(state, float(row["activation_in"]))
    return model, m, state


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--reps", type=int, default=20)
    ap.add_argument("--rounds", type=int, default=7)
    args = ap.parse_args()
    try:
        import opensim as osim
    except ImportError:
        sys.exit("error: OpenSim is not installed: python3 -m pip install opensim==4.6")
    osim.Logger.setLevelString("error")
    osim.Logger.removeFileSink()  # no opensim.log in the working directory
    with open(CASES) as f:
        rows = list(csv.DictReader(f))
    built = [build(r, osim) for r in rows]
    worst = 0.0
    for (model, m, state), r in zip(built, rows):
        m.computeInitialFiberEquilibrium(state)
        worst = max(worst, abs(m.getFiberLength(state) - float(r["fiber_length"])) / float(r["fiber_length"]))
    # Rounds alternate between the two sides, and each side reports its best round: noise on a
    # shared machine only slows a round down, and alternating keeps a slow spell of the machine
    # from landing on one side only.
    opensim_rate, ours = 0.0, 0.0
    for _ in range(args.rounds):
        t0 = time.perf_counter()
        for _ in range(args.reps):
            for model, m, state in built:
                m.computeInitialFiberEquilibrium(state)
        opensim_rate = max(opensim_rate, args.reps * len(built) / (time.perf_counter() - t0))
        out = subprocess.run(
            ["cargo", "bench", "--quiet", "--bench", "muscle", "--", "--equilibrium-only",
             "--rounds", "1"],
            cwd=ROOT, check=True, capture_output=True, text=True).stdout
        ours = max(ours, json.loads(out.strip().splitlines()[-1])["equilibrium_solves_per_s"])
    print(f"OpenSim {osim.GetVersion()} on {platform.processor() or platform.machine()}, one core")
    print(f"  cases: {len(rows)} (static.csv); OpenSim reproduces its reference to {worst:.1e} (rel. fiber length)")
    print(f"  OpenSim     {opensim_rate:12.0f} equilibrium solves/s")
    print(f"  musclebench {ours:12.0f} equilibrium solves/s")
    print(f"  ratio       {ours / opensim_rate:12.1f}x")


if __name__ == "__main__":
    main()
