<?xml version="1.0" encoding="UTF-8" ?>
<!-- OpenSim's Gait10dof18musc example loads (subject01_walk_grf.mot): ground_force_* on calcn_r,
     1_ground_force_* on calcn_l, forces, points and torques in ground. The data file is resolved
     relative to this file, so it points at the checkout's ../shared. -->
<OpenSimDocument Version="30000">
	<ExternalLoads name="WalkingGRF">
		<objects>
			<ExternalForce name="right">
				<applied_to_body>calcn_r</applied_to_body>
				<force_expressed_in_body>ground</force_expressed_in_body>
				<point_expressed_in_body>ground</point_expressed_in_body>
				<force_identifier>ground_force_v</force_identifier>
				<point_identifier>ground_force_p</point_identifier>
				<torque_identifier>ground_torque_</torque_identifier>
			</ExternalForce>
			<ExternalForce name="left">
				<applied_to_body>calcn_l</applied_to_body>
				<force_expressed_in_body>ground</force_expressed_in_body>
				<point_expressed_in_body>ground</point_expressed_in_body>
				<force_identifier>1_ground_force_v</force_identifier>
				<point_identifier>1_ground_force_p</point_identifier>
				<torque_identifier>1_ground_torque_</torque_identifier>
			</ExternalForce>
		</objects>
		<groups />
		<datafile>../../../../shared/data/opensim-models/Gait10dof18musc/subject01_walk_grf.mot</datafile>
	</ExternalLoads>
</OpenSimDocument>
