#!/usr/bin/env python3
"""Peer: OpenSim 4.6's DeGrooteFregly2016Muscle curves (the muscle MocoInverse solves with),
sampled for musclebench's `muscle::degroote` test.

    python3 -m pip install opensim==4.6
    python3 benches/peers/opensim_degroote_curves.py OUT.csv

The muscle takes Millard2012EquilibriumMuscle's default strains at Fiso (passive 0.7, tendon
0.049), as `replaceMuscles` copies them from a Millard muscle. OUT.csv has one row per point:
`curve` (active, passive, velocity, tendon), `x` (normalised fiber length, fiber velocity or
tendon length), `value` and `slope` (OpenSim's own derivative; none for velocity), 17
significant digits. The first line reads `# opensim VERSION`.
"""

import sys

import opensim as osim


def main(out):
    m = osim.DeGrooteFregly2016Muscle()
    m.set_passive_fiber_strain_at_one_norm_force(0.7)
    m.set_tendon_strain_at_one_norm_force(0.049)
    m.finalizeFromProperties()
    rows = []
    for i in range(17):
        x = 0.3 + 0.1 * i
        rows.append(("active", x, m.calcActiveForceLengthMultiplier(x),
                     m.calcActiveForceLengthMultiplierDerivative(x)))
        rows.append(("passive", x, m.calcPassiveForceMultiplier(x),
                     m.calcPassiveForceMultiplierDerivative(x)))
    for i in range(21):
        v = -1.0 + 0.1 * i
        rows.append(("velocity", v, osim.DeGrooteFregly2016Muscle.calcForceVelocityMultiplier(v),
                     float("nan")))
    for i in range(13):
        lt = 0.99 + 0.006 * i
        rows.append(("tendon", lt, m.calcTendonForceMultiplier(lt),
                     m.calcTendonForceMultiplierDerivative(lt)))
    with open(out, "w") as f:
        f.write(f"# opensim {osim.__version__}\n")
        f.write("curve,x,value,slope\n")
        for name, x, value, slope in rows:
            f.write(f"{name},{x:.17g},{value:.17g},{slope:.17g}\n")


if __name__ == "__main__":
    if len(sys.argv) != 2:
        sys.exit(__doc__)
    main(sys.argv[1])
