# DeepMimic's humanoid3d (../shared/data/mocap/deepmimic). Metres, y up; the zero pose stands
# upright. It has no head or toe joints: the head point sits above the neck joint, the ball of
# the foot in front of and below the ankle (from its foot box), in those joints' frames.
name: deepmimic
units_to_m: 1.0
up_axis: y
reference_frame: -1
head_joint: neck
detect: [root, chest, neck, left_hip, right_knee, left_ankle]
joints:
  pelvis: root
  spine_03: chest
  neck_01: neck
  head: {joint: neck, offset: [0.0, 0.09, 0.0]}
  upperarm_l: left_shoulder
  upperarm_r: right_shoulder
  lowerarm_l: left_elbow
  lowerarm_r: right_elbow
  hand_l: left_wrist
  hand_r: right_wrist
  thigh_l: left_hip
  thigh_r: right_hip
  calf_l: left_knee
  calf_r: right_knee
  foot_l: left_ankle
  foot_r: right_ankle
  ball_l: {joint: left_ankle, offset: [0.11, -0.05, 0.0]}
  ball_r: {joint: right_ankle, offset: [0.11, -0.05, 0.0]}
