% thin lens depth of field with a hexagonal aperture, several rays per sample
image {
   resolution 160 120
   aa 0 1
   samples 4
   filter gaussian
}
camera {
   type thinlens
   eye 1 -7 4
   target 0 0 0.6
   up 0 0 1
   fov 45
   aspect 1.333333
   fdist 7.5
   lensr 0.25
   sides 6
   rotation 15
}
light {
   type point
   color 1 1 1
   power 300
   p -3 -4 6
}
include shaders_basic.inc.sc
include common_geo.inc.sc
