<!-- A synthetic fixture for the MIRL learning test: a planar right leg hanging from a fixed
     pelvis, hip and knee hinges (flexion positive), six MuJoCo muscles on spatial tendons
     (one-joint hip flexor and extensor, rectus femoris, vasti, hamstrings, biceps short head),
     with MuscleMimic's pelvis, hip, knee and ankle mimic sites (the foot is welded to the shank). Not a model of any subject. -->
<mujoco model="synthetic_planar_leg">
  <compiler angle="radian" inertiafromgeom="true"/>
  <option timestep="0.002" gravity="0 0 -9.81"/>
  <default>
    <joint type="hinge" damping="1.0" armature="0.02" limited="true"/>
    <geom contype="0" conaffinity="0" density="1000"/>
    <muscle ctrllimited="true" ctrlrange="0 1"/>
    <site size="0.01"/>
  </default>
  <worldbody>
    <body name="pelvis" pos="0 0 1.0">
      <geom type="box" size="0.08 0.12 0.06" mass="10"/>
      <site name="pelvis_mimic" pos="0 0 0"/>
      <site name="iliacus_o" pos="0.07 0 0.05"/>
      <site name="glut_o" pos="-0.08 0 0.02"/>
      <site name="rect_fem_o" pos="0.06 0 -0.02"/>
      <site name="hamstrings_o" pos="-0.06 0 -0.05"/>
      <body name="femur_r" pos="0 0 0">
        <joint name="hip_flexion_r" axis="0 -1 0" range="-0.7 1.5"/>
        <geom type="capsule" fromto="0 0 0 0 0 -0.42" size="0.05" mass="8"/>
        <site name="right_hip_mimic" pos="0 0 0"/>
        <site name="iliacus_i" pos="0.04 0 -0.1"/>
        <site name="glut_i" pos="-0.04 0 -0.12"/>
        <site name="vasti_o" pos="0.045 0 -0.2"/>
        <site name="knee_front" pos="0.055 0 -0.39"/>
        <site name="knee_back" pos="-0.05 0 -0.38"/>
        <site name="bfsh_o" pos="-0.045 0 -0.2"/>
        <body name="tibia_r" pos="0 0 -0.42">
          <joint name="knee_flexion_r" axis="0 1 0" range="0 2.2"/>
          <geom type="capsule" fromto="0 0 0 0 0 -0.4" size="0.04" mass="3.5"/>
          <site name="right_knee_mimic" pos="0 0 0"/>
          <body name="talus_r" pos="0 0 -0.4">
            <geom type="box" pos="0.05 0 -0.03" size="0.1 0.04 0.03" mass="1"/>
            <site name="right_ankle_mimic" pos="0 0 0"/>
          </body>
          <site name="patella_i" pos="0.05 0 -0.06"/>
          <site name="flexor_i" pos="-0.045 0 -0.06"/>
        </body>
      </body>
    </body>
  </worldbody>
  <tendon>
    <spatial name="iliacus_r"><site site="iliacus_o"/><site site="iliacus_i"/></spatial>
    <spatial name="glut_r"><site site="glut_o"/><site site="glut_i"/></spatial>
    <spatial name="rect_fem_r"><site site="rect_fem_o"/><site site="knee_front"/><site site="patella_i"/></spatial>
    <spatial name="vasti_r"><site site="vasti_o"/><site site="knee_front"/><site site="patella_i"/></spatial>
    <spatial name="hamstrings_r"><site site="hamstrings_o"/><site site="knee_back"/><site site="flexor_i"/></spatial>
    <spatial name="bfsh_r"><site site="bfsh_o"/><site site="knee_back"/><site site="flexor_i"/></spatial>
  </tendon>
  <actuator>
    <muscle name="iliacus_r" tendon="iliacus_r" force="1500"/>
    <muscle name="glut_r" tendon="glut_r" force="1500"/>
    <muscle name="rect_fem_r" tendon="rect_fem_r" force="1200"/>
    <muscle name="vasti_r" tendon="vasti_r" force="1500"/>
    <muscle name="hamstrings_r" tendon="hamstrings_r" force="1500"/>
    <muscle name="bfsh_r" tendon="bfsh_r" force="1000"/>
  </actuator>
</mujoco>
