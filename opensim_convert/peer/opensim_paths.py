"""Musculotendon lengths and moment arms from OpenSim itself, for validating a converted model.

For each coordinate that is free (not locked, not the dependent of a coupler), sweeps POINTS
values across its range with every other coordinate at its default (coupled coordinates follow
their couplers), and writes, for every muscle whose length changes with that coordinate, its
length (m) and moment arm (m, OpenSim's computeMomentArm: -dL/dq with constraints) to a CSV:

    coordinate,value,muscle,length,moment_arm

Usage (OpenSim 4.6 from PyPI: python3 -m pip install opensim==4.6):
    python3 opensim_paths.py MODEL.osim OUT.csv [--points 21]
"""

import argparse
import csv
import os
import sys


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("model")
    ap.add_argument("out")
    ap.add_argument("--points", type=int, default=21)
    args = ap.parse_args()
    try:
        import opensim as osim
    except ImportError:
        sys.exit("error: OpenSim is not installed: python3 -m pip install opensim==4.6")
    osim.Logger.removeFileSink()
    osim.Logger.setLevelString("error")
    model = osim.Model(args.model)
    state = model.initSystem()
    coords = model.getCoordinateSet()
    couplers = []
    for c in model.getConstraintSet():
        cc = osim.CoordinateCouplerConstraint.safeDownCast(c)
        if cc is not None and cc.get_isEnforced():
            names = cc.getIndependentCoordinateNames()
            scale = osim.PropertyHelper.getValueDouble(cc.getPropertyByName("scale_factor"))
            couplers.append((cc.getDependentCoordinateName(), names.get(0), cc.getFunction(), scale))
    dependent = {d for d, _, _, _ in couplers}
    muscles = model.getMuscles()

    def pose(name, value):
        for k in range(coords.getSize()):
            c = coords.get(k)
            c.setValue(state, c.getDefaultValue(), False)
        coords.get(name).setValue(state, value, False)
        for d, i, f, s in couplers:
            x = coords.get(i).getValue(state)
            coords.get(d).setValue(state, s * f.calcValue(osim.Vector(1, x)), False)
        model.realizePosition(state)

    tmp = args.out + ".tmp"
    with open(tmp, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["coordinate", "value", "muscle", "length", "moment_arm"])
        for k in range(coords.getSize()):
            c = coords.get(k)
            if c.get_locked(0) or c.getName() in dependent:
                continue
            lo, hi = c.getRangeMin(), c.getRangeMax()
            values = [lo + (hi - lo) * i / (args.points - 1) for i in range(args.points)]
            rows = {}
            for v in values:
                pose(c.getName(), v)
                for m in range(muscles.getSize()):
                    mus = muscles.get(m)
                    rows.setdefault(mus.getName(), []).append(
                        (v, mus.getLength(state), mus.computeMomentArm(state, c)))
            for name, samples in rows.items():
                lengths = [s[1] for s in samples]
                if max(lengths) - min(lengths) < 1e-9:
                    continue
                for v, length, arm in samples:
                    w.writerow([c.getName(), repr(v), name, repr(length), repr(arm)])
    os.replace(tmp, args.out)


if __name__ == "__main__":
    main()
