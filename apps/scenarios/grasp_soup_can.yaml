# The right hand above a YCB tomato soup can (005), ready to close. Units: m, s, deg.
# The camera is off: RenderEngineVtk rejects the library's cached YCB OBJ files (written
# without vertex normals, "OBJ has no normals"); use a primitive for camera scenes until then.
object:
  name: 005_tomato_soup_can
  collision: convex_hull
  resting: true
  xy: [0.551, -0.249]
camera:
  enabled: false
