# The right hand above a YCB tomato soup can (005), ready to close. Units: m, s, deg.
object:
  name: 005_tomato_soup_can
  collision: convex_hull
  resting: true
  xy: [0.551, -0.249]
camera:
  enabled: true
