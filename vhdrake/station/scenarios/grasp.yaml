# The main app's scene (apps/grasp.py, make demo): ARMAR-6 at the table, the torso raised
# 0.2 m as when looking for S1 (the head camera then sees objects up to ~0.3 m tall whole, and
# the hand hangs above them), one object resting in front of the right hand. Units: m, s, deg, kg.
robot:
  posture: nominal
  joint_positions: {TorsoJoint: -0.1}
object:
  name: box
  params:
    size: [0.06, 0.06, 0.1]
  resting: true
  xy: [0.62, -0.18]
  yaw_deg: 20.0
camera:
  enabled: true
  rate_hz: 30.0
  snapshot: true  # S1 looks once, at the start: no later depth frames are rendered
