"""OpenSim's own values of SimmSpline on knots taken from real models
(gait10dof18musc's knee translation and rect_fem moving point, Rajagopal2016's walker knee),
inside and outside the knots, for the converter's function tests.

    python3 opensim_splines.py OUT.csv      (OpenSim 4.6: python3 -m pip install opensim==4.6)
"""

import csv
import os
import sys

import opensim as osim

KNOTS = {
    "gait10dof18musc knee_r translation1": (
        [-2.0944, -1.74533, -1.39626, -1.0472, -0.698132, -0.349066, -0.174533, 0.197344, 0.337395, 0.490178, 1.52146, 2.0944],
        [-0.0032, 0.00179, 0.00411, 0.0041, 0.00212, -0.001, -0.0031, -0.005227, -0.005435, -0.005574, -0.005435, -0.00525],
    ),
    "gait10dof18musc rect_fem_r-P3 x": (
        [-2.0944, -1.99997, -1.5708, -1.45752, -1.39626, -1.0472, -0.698132, -0.526391, -0.349066, -0.174533, 0, 0.00017453, 0.00034907, 0.0279253, 0.0872665, 0.174533, 2.0944],
        [0.0155805, 0.0179938, 0.0275081, 0.0296564, 0.0307615, 0.0365695, 0.0422074, 0.0450902, 0.048391, 0.0534299, 0.0617576, 0.0617669, 0.0617762, 0.0633083, 0.066994, 0.0733035, 0.0573481],
    ),
    "Rajagopal2016 walker_knee_r rotation2": (
        [0, 0.174533, 0.349066, 0.523599, 0.698132, 0.872665, 1.0472, 1.22173, 1.39626, 1.5708, 1.74533, 1.91986, 2.0944],
        [0, 0.0126809, 0.0226969, 0.0296054, 0.0332049, 0.0335354, 0.0308779, 0.0257548, 0.0189295, 0.011407, 0.00443314, -0.00050475, -0.0016782],
    ),
    "three knots": ([0.0, 0.5, 2.0], [1.0, -0.5, 0.25]),
}


def main():
    osim.Logger.removeFileSink()
    out = sys.argv[1]
    with open(out + ".tmp", "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["spline", "kind", "knots_x", "knots_y", "x", "value"])
        for name, (x, y) in KNOTS.items():
            for kind in ("SimmSpline",):
                f = getattr(osim, kind)()
                for a, b in zip(x, y):
                    f.addPoint(a, b)
                lo, hi = x[0], x[-1]
                span = hi - lo
                for i in range(41):
                    v = lo - 0.1 * span + 1.2 * span * i / 40
                    w.writerow([name, kind, " ".join(map(repr, x)), " ".join(map(repr, y)), repr(v),
                                repr(f.calcValue(osim.Vector(1, v)))])
    os.replace(out + ".tmp", out)


if __name__ == "__main__":
    main()
