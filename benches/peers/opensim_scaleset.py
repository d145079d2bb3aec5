#!/usr/bin/env python3
"""Peer: a ScaleSet as OpenSim 4.6's ScaleTool writes it (`output_scale_file`), for the tests
of `mjcf scale` and data sets' `scale` key: Rajagopal2016 scaled manually (the ModelScaler's
`manualScale` step, given factors per body), so the file has what every ScaleTool output has:
the ground, every body with the arms, and the `*_offset` frames of OpenSim 4 models (some
twice), each with its factors.

    python3 -m pip install opensim==4.6
    python3 benches/peers/opensim_scaleset.py RAJAGOPAL2016.osim OUT.xml
"""
import os
import sys
import tempfile


def main():
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    model_file, out = os.path.abspath(sys.argv[1]), os.path.abspath(sys.argv[2])
    try:
        import opensim as osim
    except ImportError:
        sys.exit("error: OpenSim is not installed: python3 -m pip install opensim==4.6")
    osim.Logger.setLevelString("error")
    osim.Logger.removeFileSink()
    model = osim.Model(model_file)
    work = tempfile.mkdtemp(prefix="opensim_scale_")
    # Longer legs, a wider pelvis, shorter arms: factors that differ per body and axis.
    factors = {"pelvis": (1.08, 1.02, 1.12), "femur": (1.04, 1.10, 1.04),
               "tibia": (1.03, 1.07, 1.03), "torso": (1.0, 0.97, 1.05)}
    scales = osim.ScaleSet()
    for body in model.getBodySet():
        name = body.getName()
        f = next((v for k, v in factors.items() if name.startswith(k)), (0.95, 0.95, 0.95))
        s = osim.Scale()
        s.setName(name)
        s.setSegmentName(name)
        s.setScaleFactors(osim.Vec3(*f))
        s.setApply(True)
        scales.cloneAndAppend(s)
    manual = os.path.join(work, "manual_scales.xml")
    scales.printToXML(manual)
    tool = osim.ScaleTool()
    tool.setName("subject")
    tool.setSubjectMass(72.0)
    tool.getGenericModelMaker().setModelFileName(model_file)
    ms = tool.getModelScaler()
    ms.setApply(True)
    order = osim.ArrayStr()
    order.append("manualScale")
    ms.setScalingOrder(order)
    ms.setScaleSetFile(manual)
    ms.setPreserveMassDist(True)
    ms.setOutputScaleFileName(out)
    ms.setOutputModelFileName(os.path.join(work, "scaled.osim"))
    tool.getMarkerPlacer().setApply(False)
    setup = os.path.join(work, "setup_scale.xml")
    tool.printToXML(setup)
    # run() reports false without a marker placement step; the scale file is what it wrote.
    osim.ScaleTool(setup).run()
    if not os.path.isfile(out):
        sys.exit("error: OpenSim's ScaleTool wrote no scale file")
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
