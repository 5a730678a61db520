# Reallusion CC3 rig (the IClone conversion of the CMU takes in ../shared/data/mocap/cmu).
# Centimetres, y up; every file starts with a T-pose frame, used as the reference.
name: cc3
units_to_m: 0.01
up_axis: y
reference_frame: 0
head_joint: CC_Base_Head
detect: [CC_Base_Hip, CC_Base_L_Thigh, CC_Base_NeckTwist01]
joints:
  pelvis: CC_Base_Hip
  spine_03: CC_Base_Spine02
  neck_01: CC_Base_NeckTwist01
  head: CC_Base_Head
  upperarm_l: CC_Base_L_Upperarm
  upperarm_r: CC_Base_R_Upperarm
  lowerarm_l: CC_Base_L_Forearm
  lowerarm_r: CC_Base_R_Forearm
  hand_l: CC_Base_L_Hand
  hand_r: CC_Base_R_Hand
  thigh_l: CC_Base_L_Thigh
  thigh_r: CC_Base_R_Thigh
  calf_l: CC_Base_L_Calf
  calf_r: CC_Base_R_Calf
  foot_l: CC_Base_L_Foot
  foot_r: CC_Base_R_Foot
  ball_l: CC_Base_L_ToeBase
  ball_r: CC_Base_R_ToeBase
