# The 21-joint MotionBuilder-style rig of assimp-testmodels' Boxing_Toes.bvh (Hips, Ab, Chest,
# Left/RightCollar, ...). y up; the rest pose is a T-pose.
name: mocap_boxing
units_to_m: 0.01
up_axis: y
reference_frame: -1
head_joint: Head
detect: [Hips, Ab, Chest, LeftCollar, LeftToes]
joints:
  pelvis: Hips
  spine_03: Chest
  neck_01: Neck
  head: Head
  upperarm_l: LeftShoulder
  upperarm_r: RightShoulder
  lowerarm_l: LeftElbow
  lowerarm_r: RightElbow
  hand_l: LeftWrist
  hand_r: RightWrist
  thigh_l: LeftHip
  thigh_r: RightHip
  calf_l: LeftKnee
  calf_r: RightKnee
  foot_l: LeftAnkle
  foot_r: RightAnkle
  ball_l: LeftToes
  ball_r: RightToes
