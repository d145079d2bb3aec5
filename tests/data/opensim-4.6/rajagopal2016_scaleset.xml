<?xml version="1.0" encoding="UTF-8" ?>
<OpenSimDocument Version="40600">
	<ScaleSet name="ScaleSet">
		<objects>
			<Scale>
				<scales> 1 1 1</scales>
				<segment>ground</segment>
				<apply>true</apply>
			</Scale>
			<Scale>
				<scales> 1.08 1.02 1.12</scales>
				<segment>pelvis</segment>
				<apply>true</apply>
			</Scale>
			<Scale>
				<scales> 1.04 1.1 1.04</scales>
				<segment>femur_r</segment>
				<apply>true</apply>
			</Scale>
			<Scale>
				<scales> 1.03 1.07 1.03</scales>
				<segment>tibia_r</segment>
				<apply>true</apply>
			</Scale>
			<Scale>
				<scales> 0.95 0.95 0.95</scales>
				<segment>patella_r</segment>
				<apply>true</apply>
			</Scale>
			<Scale>
				<scales> 0.95 0.95 0.95</scales>
				<segment>talus_r</segment>
				<apply>true</apply>
			</Scale>
			<Scale>
				<scales> 0.95 0.95 0.95</scales>
				<segment>calcn_r</segment>
				<apply>true</apply>
			</Scale>
			<Scale>
				<scales> 0.95 0.95 0.95</scales>
				<segment>toes_r</segment>
				<apply>true</apply>
			</Scale>
			<Scale>
				<scales> 1.04 1.1 1.04</scales>
				<segment>femur_l</segment>
				<apply>true</apply>
			</Scale>
			<Scale>
				<scales> 1.03 1.07 1.03</scales>
				<segment>tibia_l</segment>
				<apply>true</apply>
			</Scale>
			<Scale>
				<scales> 0.95 0.95 0.95</scales>
				<segment>patella_l</segment>
				<apply>true</apply>
			</Scale>
			<Scale>
				<scales> 0.95 0.95 0.95</scales>
				<segment>talus_l</segment>
				<apply>true</apply>
			</Scale>
			<Scale>
				<scales> 0.95 0.95 0.95</scales>
				<segment>calcn_l</segment>
				<apply>true</apply>
			</Scale>
			<Scale>
				<scales> 0.95 0.95 0.95</scales>
				<segment>toes_l</segment>
				<apply>true</apply>
			</Scale>
			<Scale>
				<scales> 1 0.97 1.05</scales>
				<segment>torso</segment>
				<apply>true</apply>
			</Scale>
			<Scale>
				<scales> 0.95 0.95 0.95</scales>
				<segment>humerus_r</segment>
				<apply>true</apply>
			</Scale>
			<Scale>
				<scales> 0.95 0.95 0.95</scales>
				<segment>ulna_r</segment>
				<apply>true</apply>
			</Scale>
			<Scale>
				<scales> 0.95 0.95 0.95</scales>
				<segment>radius_r</segment>
				<apply>true</apply>
			</Scale>
			<Scale>
				<scales> 0.95 0.95 0.95</scales>
				<segment>hand_r</segment>
				<apply>true</apply>
			</Scale>
			<Scale>
				<scales> 0.95 0.95 0.95</scales>
				<segment>humerus_l</segment>
				<apply>true</apply>
			</Scale>
			<Scale>
				<scales> 0.95 0.95 0.95</scales>
				<segment>ulna_l</segment>
				<apply>true</apply>
			</Scale>
			<Scale>
				<scales> 0.95 0.95 0.95</scales>
				<segment>radius_l</segment>
				<apply>true</apply>
			</Scale>
			<Scale>
				<scales> 0.95 0.95 0.95</scales>
				<segment>hand_l</segment>
				<apply>true</apply>
			</Scale>
			<Scale>
				<scales> 1 1 1</scales>
				<segment>ground_offset</segment>
				<apply>true</apply>
			</Scale>
			<Scale>
				<scales> 1 1 1</scales>
				<segment>pelvis_offset</segment>
				<apply>true</apply>
			</Scale>
			<Scale>
				<scales> 1 1 1</scales>
				<segment>pelvis_offset</segment>
				<apply>true</apply>
			</Scale>
			<Scale>
				<scales> 1 1 1</scales>
				<segment>femur_r_offset</segment>
				<apply>true</apply>
			</Scale>
			<Scale>
				<scales> 1 1 1</scales>
				<segment>femur_r_offset</segment>
				<apply>true</apply>
			</Scale>
			<Scale>
				<scales> 1 1 1</scales>
				<segment>tibia_r_offset</segment>
				<apply>true</apply>
			</Scale>
			<Scale>
				<scales> 1 1 1</scales>
				<segment>femur_r_offset</segment>
				<apply>true</apply>
			</Scale>
			<Scale>
				<scales> 1 1 1</scales>
				<segment>patella_r_offset</segment>
				<apply>true</apply>
			</Scale>
			<Scale>
				<scales> 1 1 1</scales>
				<segment>tibia_r_offset</segment>
				<apply>true</apply>
			</Scale>
			<Scale>
				<scales> 1 1 1</scales>
				<segment>talus_r_offset</segment>
				<apply>true</apply>
			</Scale>
			<Scale>
				<scales> 1 1 1</scales>
				<segment>talus_r_offset</segment>
				<apply>true</apply>
			</Scale>
			<Scale>
				<scales> 1 1 1</scales>
				<segment>calcn_r_offset</segment>
				<apply>true</apply>
			</Scale>
			<Scale>
				<scales> 1 1 1</scales>
				<segment>calcn_r_offset</segment>
				<apply>true</apply>
			</Scale>
			<Scale>
				<scales> 1 1 1</scales>
				<segment>toes_r_offset</segment>
				<apply>true</apply>
			</Scale>
			<Scale>
				<scales> 1 1 1</scales>
				<segment>pelvis_offset</segment>
				<apply>true</apply>
			</Scale>
			<Scale>
				<scales> 1 1 1</scales>
				<segment>femur_l_offset</segment>
				<apply>true</apply>
			</Scale>
			<Scale>
				<scales> 1 1 1</scales>
				<segment>femur_l_offset</segment>
				<apply>true</apply>
			</Scale>
			<Scale>
				<scales> 1 1 1</scales>
				<segment>tibia_l_offset</segment>
				<apply>true</apply>
			</Scale>
			<Scale>
				<scales> 1 1 1</scales>
				<segment>femur_l_offset</segment>
				<apply>true</apply>
			</Scale>
			<Scale>
				<scales> 1 1 1</scales>
				<segment>patella_l_offset</segment>
				<apply>true</apply>
			</Scale>
			<Scale>
				<scales> 1 1 1</scales>
				<segment>tibia_l_offset</segment>
				<apply>true</apply>
			</Scale>
			<Scale>
				<scales> 1 1 1</scales>
				<segment>talus_l_offset</segment>
				<apply>true</apply>
			</Scale>
			<Scale>
				<scales> 1 1 1</scales>
				<segment>talus_l_offset</segment>
				<apply>true</apply>
			</Scale>
			<Scale>
				<scales> 1 1 1</scales>
				<segment>calcn_l_offset</segment>
				<apply>true</apply>
			</Scale>
			<Scale>
				<scales> 1 1 1</scales>
				<segment>calcn_l_offset</segment>
				<apply>true</apply>
			</Scale>
			<Scale>
				<scales> 1 1 1</scales>
				<segment>toes_l_offset</segment>
				<apply>true</apply>
			</Scale>
			<Scale>
				<scales> 1 1 1</scales>
				<segment>pelvis_offset</segment>
				<apply>true</apply>
			</Scale>
			<Scale>
				<scales> 1 1 1</scales>
				<segment>torso_offset</segment>
				<apply>true</apply>
			</Scale>
			<Scale>
				<scales> 1 1 1</scales>
				<segment>torso_offset</segment>
				<apply>true</apply>
			</Scale>
			<Scale>
				<scales> 1 1 1</scales>
				<segment>humerus_r_offset</segment>
				<apply>true</apply>
			</Scale>
			<Scale>
				<scales> 1 1 1</scales>
				<segment>humerus_r_offset</segment>
				<apply>true</apply>
			</Scale>
			<Scale>
				<scales> 1 1 1</scales>
				<segment>ulna_r_offset</segment>
				<apply>true</apply>
			</Scale>
			<Scale>
				<scales> 1 1 1</scales>
				<segment>ulna_r_offset</segment>
				<apply>true</apply>
			</Scale>
			<Scale>
				<scales> 1 1 1</scales>
				<segment>radius_r_offset</segment>
				<apply>true</apply>
			</Scale>
			<Scale>
				<scales> 1 1 1</scales>
				<segment>radius_r_offset</segment>
				<apply>true</apply>
			</Scale>
			<Scale>
				<scales> 1 1 1</scales>
				<segment>hand_r_offset</segment>
				<apply>true</apply>
			</Scale>
			<Scale>
				<scales> 1 1 1</scales>
				<segment>torso_offset</segment>
				<apply>true</apply>
			</Scale>
			<Scale>
				<scales> 1 1 1</scales>
				<segment>humerus_l_offset</segment>
				<apply>true</apply>
			</Scale>
			<Scale>
				<scales> 1 1 1</scales>
				<segment>humerus_l_offset</segment>
				<apply>true</apply>
			</Scale>
			<Scale>
				<scales> 1 1 1</scales>
				<segment>ulna_l_offset</segment>
				<apply>true</apply>
			</Scale>
			<Scale>
				<scales> 1 1 1</scales>
				<segment>ulna_l_offset</segment>
				<apply>true</apply>
			</Scale>
			<Scale>
				<scales> 1 1 1</scales>
				<segment>radius_l_offset</segment>
				<apply>true</apply>
			</Scale>
			<Scale>
				<scales> 1 1 1</scales>
				<segment>radius_l_offset</segment>
				<apply>true</apply>
			</Scale>
			<Scale>
				<scales> 1 1 1</scales>
				<segment>hand_l_offset</segment>
				<apply>true</apply>
			</Scale>
		</objects>
		<groups />
	</ScaleSet>
</OpenSimDocument>
