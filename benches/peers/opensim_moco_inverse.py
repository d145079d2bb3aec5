#!/usr/bin/env python3
"""Peer: OpenSim Moco's MocoInverse (OpenSim 4.6) on a recorded trial, with compliant tendons on
every muscle, written as one CSV that musclebench's conformance test reads.

    python3 -m pip install opensim==4.6
    python3 benches/peers/opensim_moco_inverse.py MODEL.osim IK.mot LOADS.xml OUT.csv \
        [--reserve 1] [--residual 1000] [--cutoff 6] [--mesh 0.0166667] \
        [--start 0 --end 2.49999]

What it runs is what a Moco user runs on a trial (Dembia et al. 2020; Moco's
exampleMocoInverse), made to pose the problem that `musclebench`'s trajectory solve poses:
- the model without its own non-muscle actuators, and a CoordinateActuator on every free
  coordinate (`opensim_so.add_actuators`): residuals on the root joint (optimal force
  --residual, nearly free, since no muscle acts there) and reserves on the others (optimal
  force --reserve; MocoInverse's cost (F / F_opt)^2 with 1 N m, exampleMocoInverse's
  ModOpAddReserves(1.0), is the trajectory solve's reserve price), except on coordinates no muscle spans, whose reserve is as free as
  a residual (`unspanned`);
- every muscle with a compliant tendon (`ignore_tendon_compliance` false), then replaced by
  DeGrooteFregly2016Muscle (ModOpReplaceMusclesWithDeGrooteFregly2016, which keeps each
  muscle's Fiso, lengths, pennation and maximum velocity) with implicit tendon dynamics
  (ModOpUseImplicitTendonComplianceDynamicsDGF), as MocoInverse requires;
- the ExternalLoads file as given (ModOpAddExternalLoads);
- the IK file low-passed at --cutoff Hz (TabOpLowPassFilter), with absolute state names;
- MocoInverse over [--start, --end] on a mesh of --mesh s (the IK's own frames by default),
  minimising the sum of squared activations (`minimize_sum_squared_activations`), as
  musclebench does, with Moco's default tolerances.

OUT.csv: a first line `# opensim <version>, MocoInverse, <mesh points> points in <seconds> s,
status <status>`, then one row per mesh point: time, `a:NAME` per muscle, and
`f:reserve_...` / `f:residual_...` per actuator (N m or N), to 6 significant digits.
"""
import argparse
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from opensim_so import add_actuators, plain_labels, strip_actuators  # noqa: E402


def unspanned(osim, model):
    """Coordinates that no muscle spans (zero moment arm at the default pose): their reserve
    takes the whole demand whatever the muscles do, so it is given the residuals' optimal force,
    as musclebench leaves such a row's reserve out of its cost. Priced as a reserve, that
    constant dominates the objective and Moco's convergence test."""
    state = model.initSystem()
    muscles = model.getMuscles()
    out = set()
    for c in model.getCoordinateSet():
        arms = [abs(muscles.get(i).computeMomentArm(state, c)) for i in range(muscles.getSize())]
        if max(arms, default=0.0) < 1e-9:
            out.add(c.getName())
    return out


def prepared_model(osim, model_file, args):
    """The model with the reserves and residuals, every tendon compliant."""
    model = osim.Model(model_file)
    strip_actuators(osim, model)
    free = unspanned(osim, model)
    actuators = add_actuators(osim, model, args.reserve, args.residual)
    for name in actuators:
        if name.startswith("reserve_") and name[len("reserve_"):] in free:
            osim.CoordinateActuator.safeDownCast(
                model.updForceSet().get(name)).setOptimalForce(args.residual)
    model.initSystem()
    for i in range(model.getMuscles().getSize()):
        model.getMuscles().get(i).set_ignore_tendon_compliance(False)
    return model, actuators, free


def solve(osim, args, work):
    model, actuators, free = prepared_model(osim, args.model, args)
    args.unspanned = free
    processor = osim.ModelProcessor(model)
    processor.append(osim.ModOpAddExternalLoads(os.path.abspath(args.loads)))
    processor.append(osim.ModOpReplaceMusclesWithDeGrooteFregly2016())
    processor.append(osim.ModOpUseImplicitTendonComplianceDynamicsDGF())
    ik = os.path.join(work, "ik.mot")
    plain_labels(args.ik, ik)
    table = osim.TableProcessor(ik)
    table.append(osim.TabOpLowPassFilter(args.cutoff))
    table.append(osim.TabOpUseAbsoluteStateNames())
    inverse = osim.MocoInverse()
    inverse.setModel(processor)
    inverse.setKinematics(table)
    inverse.set_initial_time(args.start)
    inverse.set_final_time(args.end)
    inverse.set_mesh_interval(args.mesh)
    inverse.set_kinematics_allow_extra_columns(True)
    inverse.set_minimize_sum_squared_activations(True)
    started = time.time()
    # The MocoInverseSolution owns the MocoSolution: keep it alive while the latter is read.
    owner = inverse.solve()
    seconds = time.time() - started
    solution = owner.getMocoSolution()
    solution.unseal()
    return owner, solution, actuators, seconds


def write(path, solution, actuators, seconds, version, args):
    times = list(solution.getTimeMat())
    states = list(solution.getStateNames())
    controls = list(solution.getControlNames())
    muscles = [s for s in states if s.endswith("/activation")]
    reserves = [c for c in controls if c.split("/")[-1] in actuators]
    columns = [("a:" + m.split("/")[-2], solution.getStateMat(m)) for m in muscles]
    for c in reserves:
        name = c.split("/")[-1]
        # A control is the force per optimal force.
        cheap = name.startswith("residual_") or name[len("reserve_"):] in args.unspanned
        scale = args.residual if cheap else args.reserve
        columns.append(("f:" + name, [scale * u for u in solution.getControlMat(c)]))
    tmp = path + ".tmp"
    with open(tmp, "w") as f:
        f.write("# opensim %s, MocoInverse, %d points in %.1f s, status %s\n"
                % (version, len(times), seconds, solution.getStatus()))
        f.write(",".join(["time"] + [n for n, _ in columns]) + "\n")
        for k, t in enumerate(times):
            f.write(",".join(["%.6g" % t] + ["%.6g" % v[k] for _, v in columns]) + "\n")
    os.replace(tmp, path)


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("model")
    p.add_argument("ik")
    p.add_argument("loads")
    p.add_argument("out")
    p.add_argument("--reserve", type=float, default=1.0)
    p.add_argument("--residual", type=float, default=1000.0)
    p.add_argument("--cutoff", type=float, default=6.0)
    p.add_argument("--mesh", type=float, default=1 / 60)
    p.add_argument("--start", type=float, default=0.0)
    # OpenSim's resampled IK table ends a microsecond short of its last frame.
    p.add_argument("--end", type=float, default=2.49999)
    args = p.parse_args()
    import tempfile

    import opensim as osim
    with tempfile.TemporaryDirectory() as work:
        owner, solution, actuators, seconds = solve(osim, args, work)
        write(args.out, solution, actuators, seconds, osim.__version__, args)
        print("%s: %s in %.1f s" % (args.out, solution.getStatus(), seconds))
        del owner


if __name__ == "__main__":
    main()
