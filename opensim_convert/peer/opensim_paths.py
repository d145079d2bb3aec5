"""Musculotendon lengths and moment arms from OpenSim itself, for validating a converted model.

For each coordinate that is free (not locked, not the dependent of a coupler), sweeps POINTS
values across its range with every other coordinate at its default (coupled coordinates follow
their couplers), and writes, for every muscle whose length changes with that coordinate, its
length (m), moment arm (m, OpenSim's computeMomentArm: -dL/dq with constraints) and the
length of OpenSim's own current path (m) to a CSV:

    coordinate,value,muscle,length,moment_arm,path_length

`length` is GeometryPath::getLength. `path_length` sums the straight segments between the
points of getCurrentPath and, between a wrap's two tangent points, the wrap length OpenSim
stored with them. The two agree to round-off except where a path wraps over more than one
object: there OpenSim moves the tangent points after measuring the wraps
(WrapCylinder::_adjust_tangent_point), and getLength is the length of no path through its own
points (Rajagopal2016's gastrocnemii: up to 6.3 mm shorter). Its moment arms follow the path.

Usage (OpenSim 4.6 from PyPI: python3 -m pip install opensim==4.6):
    python3 opensim_paths.py MODEL.osim OUT.csv [--points 21]
"""

import argparse
import csv
import math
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

    def path_length(path):
        points = path.getCurrentPath(state)
        total, prev = 0.0, None
        for i in range(points.getSize()):
            p = points.get(i)
            wrap = osim.PathWrapPoint.safeDownCast(p)
            x = p.getParentFrame().findStationLocationInGround(state, p.getLocation(state))
            here = ([x.get(k) for k in range(3)], wrap)
            if prev is not None:
                (a, wa), (b, wb) = prev, here
                same = (wa is not None and wb is not None
                        and wa.getWrapObject().getName() == wb.getWrapObject().getName())
                total += wb.getWrapLength(state) if same else math.dist(a, b)
            prev = here
        return total

    tmp = args.out + ".tmp"
    with open(tmp, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["coordinate", "value", "muscle", "length", "moment_arm", "path_length"])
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
                        (v, mus.getLength(state), mus.computeMomentArm(state, c),
                         path_length(mus.getGeometryPath())))
            for name, samples in rows.items():
                lengths = [s[1] for s in samples]
                if max(lengths) - min(lengths) < 1e-9:
                    continue
                for v, length, arm, along in samples:
                    w.writerow([c.getName(), repr(v), name, repr(length), repr(arm), repr(along)])
    os.replace(tmp, args.out)


if __name__ == "__main__":
    main()
