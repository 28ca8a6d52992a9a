% reconstruction filter lanczos with aa 1 2 (first pass at 2^min sub-pixels) and jitter
image {
   resolution 160 120
   aa 1 2
   filter lanczos
   jitter true
}
camera {
   type pinhole
   eye 1 -7 4
   target 0 0 0.6
   up 0 0 1
   fov 45
   aspect 1.333333
}
light {
   type point
   color 1 1 1
   power 300
   p -3 -4 6
}
include shaders_basic.inc.sc
include common_geo.inc.sc
