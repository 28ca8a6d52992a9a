% spherical (lat-long) camera among the objects, spherical area light
image {
   resolution 160 80
   aa 0 0
   filter box
}
background {
   color 0.05 0.05 0.1
}
camera {
   type spherical
   eye 0 -1.5 0.8
   target 0 0 0.8
   up 0 0 1
}
light {
   type spherical
   color 1 0.9 0.8
   radiance 20
   center -1 -3 3
   radius 0.4
   samples 8
}
include shaders_basic.inc.sc
include common_geo.inc.sc
