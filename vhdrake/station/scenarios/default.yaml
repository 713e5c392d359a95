# ARMAR-6 at a table with one object (vhdrake.station.Scenario). Units: m, s, deg, kg, N.
random_seed: 0
plant_config:
  time_step: 0.002
  contact_model: hydroelastic_with_fallback
  discrete_contact_approximation: sap
robot:
  posture: nominal
  gravity_compensation: true
table:
  size: [0.6, 1.0, 0.05]
  top_height: 0.85
  center_xy: [0.65, -0.1]
object:
  name: box
  params:
    size: [0.06, 0.06, 0.1]
  resting: true
  xy: [0.65, -0.15]
  yaw_deg: 20.0
camera:
  enabled: true
  rate_hz: 30.0
  depth_noise_std_at_1m: 0.0
  dropout_probability: 0.0
hand:
  finger_command: 0.0
  thumb_command: 0.0
controller:
  p_N: 1.5
