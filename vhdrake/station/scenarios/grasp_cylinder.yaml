# The right hand above a soup-can-sized cylinder, ready to close; head camera on at 30 Hz.
# Units: m, s, deg. Used by apps/bench_station.py.
object:
  name: cylinder
  params:
    radius: [0.033]
    length: [0.10]
  resting: true
  xy: [0.551, -0.249]
camera:
  enabled: true
  rate_hz: 30.0
