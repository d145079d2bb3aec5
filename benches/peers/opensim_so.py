#!/usr/bin/env python3
"""Peer: OpenSim 4.6's own Static Optimization (AnalyzeTool + StaticOptimization) and inverse
dynamics on a recorded trial, written as one CSV that musclebench's conformance test reads.

    python3 -m pip install opensim==4.6 scipy
    python3 benches/peers/opensim_so.py MODEL.osim IK.mot LOADS.xml OUT.csv \
        [--reserve 1] [--residual 1] [--cutoff 6] [--start T0 --end T1] [--compact]

What it runs is what an OpenSim user runs on a trial:
- the model without its own non-muscle actuators, and with a CoordinateActuator on every free
  coordinate: `residual_<coord>` on the pelvis (the root joint's coordinates, optimal force
  --residual) and `reserve_<coord>` on the others (optimal force --reserve), controls
  unbounded;
- the ExternalLoads file as given (its datafile relative to it);
- AnalyzeTool with the IK file as coordinates (OpenSim 4 path labels made plain first, which
  InverseDynamicsTool needs), low-passed at --cutoff Hz (OpenSim's 3rd-order IIR Butterworth,
  forward and backward), StaticOptimization with activation_exponent 2 and
  use_muscle_physiology true, and the Kinematics analysis (q, u OpenSim solved with);
- InverseDynamicsTool on the same files (muscles excluded): the generalised forces muscles and
  reserves must supply.

OUT.csv has one row per analysed frame: time; `converged` (0 where OpenSim's log says its
optimizer could not find a solution at that time, which OpenSim still reports, or where an
activation is more than 0.01 from the exact optimum of its own problem, built from its own
moment arms, muscle forces and inverse dynamics and solved by scipy's bounded least squares);
`q:`, `u:` per
coordinate (SI: rad, m); `id:` per coordinate (N m or N); per muscle its activation (`a:NAME`)
and force (`f:NAME`, N); per actuator its force (`f:reserve_...`, `f:residual_...`). With
--compact only the frames OpenSim solved, and of them time, converged, the activations and the
reserves, to 6 significant digits (the copy a test commits). The first line reads `# opensim
<version>, <frames> frames in <seconds> s, <solved> solved` (SO alone), for the bench.
"""
import argparse
import csv
import os
import re
import shutil
import sys
import tempfile
import time


# A frame with an activation this far from the exact optimum of its own problem is not solved.
GAP = 0.01


def strip_actuators(osim, model):
    """Removes the model's own actuators that are not muscles (a model may carry torque
    actuators on the lumbar joint and arms, or residual actuators on the pelvis), so that the
    reserves and residuals are the ones added here, the same on both sides of a comparison."""
    forces = model.updForceSet()
    removed = []
    for i in reversed(range(forces.getSize())):
        f = forces.get(i)
        if osim.Actuator.safeDownCast(f) is not None and osim.Muscle.safeDownCast(f) is None:
            removed.append(f.getName())
            forces.remove(i)
    return list(reversed(removed))


def add_actuators(osim, model, reserve, residual):
    """A CoordinateActuator per free coordinate, named as OpenSim's examples name them."""
    state = model.initSystem()
    root = None
    for j in model.getJointSet():
        if j.getParentFrame().findBaseFrame().getName() == "ground":
            root = j.getName()
    free = [(c.getName(), c.getJoint().getName() == root)
            for c in model.getCoordinateSet()
            if not c.get_locked() and not c.isConstrained(state)]
    names = []
    for name, on_root in free:
        a = osim.CoordinateActuator(name)
        a.setName(("residual_" if on_root else "reserve_") + name)
        a.setOptimalForce(residual if on_root else reserve)
        a.setMinControl(-float("inf"))
        a.setMaxControl(float("inf"))
        model.addForce(a)
        names.append(a.getName())
    model.finalizeConnections()
    return names


def read_sto(path):
    """(labels, rows) of an OpenSim storage file, rows as lists of floats."""
    with open(path) as f:
        lines = f.read().splitlines()
    k = next(i for i, l in enumerate(lines) if l.strip().lower() == "endheader")
    labels = lines[k + 1].split("\t")
    rows = [[float(x) for x in l.split()] for l in lines[k + 2:] if l.strip()]
    return [l.strip() for l in labels], rows


def plain_labels(src, dst):
    """A copy of an IK file with OpenSim 4 path labels (`/jointset/J/C/value`) as `C`."""
    with open(src) as f:
        lines = f.read().splitlines()
    k = next(i for i, l in enumerate(lines) if l.strip().lower() == "endheader")
    labels = [l.strip() for l in lines[k + 1].split("\t")]
    plain = [l.split("/")[-2] if l.startswith("/") and l.endswith("/value") else l
             for l in labels]
    lines[k + 1] = "\t".join(plain)
    with open(dst, "w") as f:
        f.write("\n".join(lines) + "\n")


def run_so(osim, model_file, ik, loads, args, work):
    """AnalyzeTool with StaticOptimization and Kinematics; returns the seconds SO took."""
    tool = osim.AnalyzeTool()
    tool.setName("so")
    tool.setModelFilename(model_file)
    tool.setCoordinatesFileName(ik)
    tool.setLowpassCutoffFrequency(args.cutoff)
    tool.setExternalLoadsFileName(loads)
    tool.setInitialTime(args.t0)
    tool.setFinalTime(args.t1)
    tool.setResultsDir(work)
    so = osim.StaticOptimization()
    so.setUseModelForceSet(True)
    so.setActivationExponent(2.0)
    so.setUseMusclePhysiology(True)
    so.setStartTime(args.t0)
    so.setEndTime(args.t1)
    tool.getAnalysisSet().cloneAndAppend(so)
    kin = osim.Kinematics()
    kin.setStartTime(args.t0)
    kin.setEndTime(args.t1)
    kin.setInDegrees(False)
    tool.getAnalysisSet().cloneAndAppend(kin)
    setup = os.path.join(work, "setup_so.xml")
    tool.printToXML(setup)
    tool = osim.AnalyzeTool(setup)
    started = time.perf_counter()
    tool.run()
    return time.perf_counter() - started


def run_id(osim, model_file, ik, loads, args, work):
    """InverseDynamicsTool on the same files, muscles excluded."""
    idt = osim.InverseDynamicsTool()
    idt.setName("id")
    idt.setModelFileName(model_file)
    idt.setCoordinatesFileName(ik)
    idt.setLowpassCutoffFrequency(args.cutoff)
    idt.setExternalLoadsFileName(loads)
    idt.setStartTime(args.t0)
    idt.setEndTime(args.t1)
    excluded = osim.ArrayStr()
    excluded.append("Muscles")
    idt.setExcludedForces(excluded)
    idt.setResultsDir(work)
    idt.setOutputGenForceFileName("id.sto")
    setup = os.path.join(work, "setup_id.xml")
    idt.printToXML(setup)
    osim.InverseDynamicsTool(setup).run()


def optimality_gaps(osim, model_file, tables, coords, reserve):
    """Per frame, how far OpenSim's activations are from the exact optimum of its own problem,
    built from its own quantities: each muscle's optimal force
    (calcInextensibleTendonActiveFiberForce) and moment arms at OpenSim's state, the inverse
    dynamics tool's generalised forces, the activation bounds. The problem is strictly convex,
    min |a|^2 + |(tau - R a) / F|^2 over the bounds, so scipy's bounded least squares finds its
    one optimum; the gap is the largest activation difference from it. IPOPT can stop short of
    the optimum without saying so (next to frames where it says it failed, where large reserves
    dominate the cost and a muscle off by 0.9 changes it by under 0.1%)."""
    import numpy as np
    from scipy.optimize import lsq_linear
    model = osim.Model(model_file)
    state = model.initSystem()
    cs = model.getCoordinateSet()
    muscles = [model.getMuscles().get(i) for i in range(model.getMuscles().getSize())]
    names = [m.getName() for m in muscles]
    free = [c for c in coords if "reserve_" + c in tables["f"][0]]
    lo = np.array([m.getMinControl() for m in muscles])
    hi = np.array([m.getMaxControl() for m in muscles])
    gaps = []
    for r in tables["a"][1]:
        t = r[0]
        def value(table, name):
            labels, rows = tables[table]
            row = min(rows, key=lambda x: abs(x[0] - t))
            return row[labels.index(name)]
        for c in coords:
            cs.get(c).setValue(state, value("q", c), False)
            cs.get(c).setSpeedValue(state, value("u", c))
        model.realizeVelocity(state)
        fopt = np.array([m.calcInextensibleTendonActiveFiberForce(state, 1.0) for m in muscles])
        arms = {c: [m.computeMomentArm(state, cs.get(c)) for m in muscles] for c in free}
        # A coordinate no muscle spans has its reserve fixed by inverse dynamics: a constant
        # of both costs, left out so that it does not hide the gap.
        spanned = [c for c in free if any(abs(x) > 1e-9 for x in arms[c])]
        rm = np.array([arms[c] for c in spanned])
        tau = np.array([value("id", next(l for l in tables["id"][0]
                                         if l in (c + "_moment", c + "_force"))) for c in spanned])
        a = np.array([value("a", n) for n in names])
        res = np.array([value("f", "reserve_" + c) for c in spanned])
        big = np.vstack([np.eye(len(names)), rm * fopt / reserve])
        exact = lsq_linear(big, np.concatenate([np.zeros(len(names)), tau / reserve]),
                           bounds=(lo, hi), tol=1e-12, lsmr_tol="auto", max_iter=5000)
        gaps.append(float(np.max(np.abs(a - exact.x))))
    return gaps


def failed_times(log):
    """The times at which OpenSim's log says its optimizer found no solution."""
    out = []
    with open(log) as f:
        for line in f:
            m = re.search(r"could not find a solution at time = ([-+0-9.eE]+)", line)
            if m:
                out.append(float(m.group(1).rstrip(".")))
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("model")
    ap.add_argument("ik")
    ap.add_argument("loads")
    ap.add_argument("out")
    ap.add_argument("--reserve", type=float, default=1.0)
    ap.add_argument("--residual", type=float, default=1.0)
    ap.add_argument("--cutoff", type=float, default=6.0)
    ap.add_argument("--start", type=float)
    ap.add_argument("--end", type=float)
    ap.add_argument("--compact", action="store_true")
    args = ap.parse_args()
    try:
        import opensim as osim
    except ImportError:
        sys.exit("error: OpenSim is not installed: python3 -m pip install opensim==4.6")
    osim.Logger.removeFileSink()
    osim.Logger.setLevelString("warn")
    ik_in = os.path.abspath(args.ik)
    storage = osim.Storage(ik_in)
    args.t0 = storage.getFirstTime() if args.start is None else args.start
    args.t1 = storage.getLastTime() if args.end is None else args.end
    work = tempfile.mkdtemp(prefix="opensim_so_")
    log = os.path.join(work, "opensim.log")
    # OpenSim says which frames its optimizer failed on only in its log.
    osim.Logger.addFileSink(log)
    cwd = os.getcwd()
    try:
        ik = os.path.join(work, "ik.mot")
        plain_labels(ik_in, ik)
        model = osim.Model(os.path.abspath(args.model))
        removed = strip_actuators(osim, model)
        if removed:
            print(f"removed the model's own actuators: {', '.join(removed)}")
        actuators = add_actuators(osim, model, args.reserve, args.residual)
        model_file = os.path.join(work, "model.osim")
        model.printToXML(model_file)
        # The loads file names its data file relative to itself; OpenSim resolves it against the
        # working directory, so run from the loads file's folder.
        loads = os.path.abspath(args.loads)
        os.chdir(os.path.dirname(loads))
        seconds = run_so(osim, model_file, ik, loads, args, work)
        run_id(osim, model_file, ik, loads, args, work)
        os.chdir(cwd)
        osim.Logger.removeFileSink()
        failed = failed_times(log)

        tables = {name: read_sto(os.path.join(work, f)) for name, f in [
            ("a", "so_StaticOptimization_activation.sto"),
            ("f", "so_StaticOptimization_force.sto"),
            ("q", "so_Kinematics_q.sto"),
            ("u", "so_Kinematics_u.sto"),
            ("id", "id.sto"),
        ]}
        coords = [c.getName() for c in model.getCoordinateSet()]
        muscles = [m.getName() for m in model.getMuscles()]
        id_labels = tables["id"][0]
        id_names = {c: next(l for l in id_labels if l in (c + "_moment", c + "_force"))
                    for c in coords}

        def at(table, t, name):
            labels, rows = tables[table]
            k = labels.index(name)
            r = min(rows, key=lambda row: abs(row[0] - t))
            if abs(r[0] - t) > 1e-6:
                raise SystemExit(f"error: {table}: no row at t = {t} for {name}")
            return r[k]

        columns = [("a", m, f"a:{m}") for m in muscles] + [
            ("f", a, f"f:{a}") for a in actuators if a.startswith("reserve_")]
        if not args.compact:
            columns = ([("q", c, f"q:{c}") for c in coords] + [("u", c, f"u:{c}") for c in coords]
                       + [("id", id_names[c], f"id:{c}") for c in coords]
                       + [("a", m, f"a:{m}") for m in muscles]
                       + [("f", m, f"f:{m}") for m in muscles]
                       + [("f", a, f"f:{a}") for a in actuators])
        header = ["time", "converged"] + [c[2] for c in columns]
        gaps = optimality_gaps(osim, model_file, tables, coords, args.reserve)
        rows = []
        for r, gap in zip(tables["a"][1], gaps):
            t = r[0]
            failed_here = any(abs(t - x) < 1e-6 for x in failed)
            ok = 0.0 if failed_here or gap > GAP else 1.0
            if args.compact and not ok:
                continue
            rows.append([t, ok] + [at(table, t, name) for table, name, _ in columns])
        digits = "{:.6g}" if args.compact else "{:.10g}"
        tmp = args.out + ".tmp"
        with open(tmp, "w", newline="") as f:
            frames = len(tables["a"][1])
            f.write(f"# opensim {osim.GetVersion()}, {frames} frames in {seconds:.3f} s, "
                    f"{sum(1 for r in rows if r[1] == 1.0)} solved\n")
            w = csv.writer(f)
            w.writerow(header)
            for row in rows:
                w.writerow([digits.format(v) for v in row])
        os.replace(tmp, args.out)
        short = sum(1 for g in gaps if g > GAP)
        print(f"{args.out}: {len(rows)} frames ({len(failed)} where OpenSim's optimizer failed, "
              f"{short} where an activation is over {GAP} from its problem's optimum), "
              f"SO {len(rows) / seconds:.1f} frames/s")
    finally:
        os.chdir(cwd)
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
