% fisheye camera, directional beam light, background
image {
   resolution 160 120
   aa 0 1
   filter triangle
}
background {
   color 0.1 0.15 0.3
}
camera {
   type fisheye
   eye 0.2 -3.5 2.5
   target 0 0 0.5
   up 0 0 1
}
light {
   type directional
   source -2 -3 8
   target 0 0 0
   radius 3
   emit 1 1 1
   intensity 2.5
}
include shaders_basic.inc.sc
include common_geo.inc.sc
