# cgspeed's BVH conversion of the CMU database (Debian's assimp-testmodels installs two takes
# under /usr/share/assimp/models/BVH/). Units are CMU lengths (about 0.0564 m); the scale cancels:
# the pelvis path is rescaled by leg length. y up; the rest pose is a T-pose.
name: cgspeed
units_to_m: 0.05644
up_axis: y
reference_frame: -1
head_joint: Head
detect: [Hips, LHipJoint, LeftUpLeg, Neck1]
joints:
  pelvis: Hips
  spine_03: Spine1
  neck_01: Neck
  head: Head
  upperarm_l: LeftArm
  upperarm_r: RightArm
  lowerarm_l: LeftForeArm
  lowerarm_r: RightForeArm
  hand_l: LeftHand
  hand_r: RightHand
  thigh_l: LeftUpLeg
  thigh_r: RightUpLeg
  calf_l: LeftLeg
  calf_r: RightLeg
  foot_l: LeftFoot
  foot_r: RightFoot
  ball_l: LeftToeBase
  ball_r: RightToeBase
