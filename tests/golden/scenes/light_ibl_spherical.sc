% image-based light, adaptive sampling, seen through a spherical camera
image {
   resolution 160 80
   aa 0 0
   filter box
}
camera {
   type spherical
   eye 0 -1.5 0.8
   target 0 0 0.8
   up 0 0 1
}
light {
   type ibl
   image textures/sky_tiny.hdr
   center 1 0 0
   up 0 0 1
   lock false
   samples 16
}
include shaders_basic.inc.sc
include common_geo.inc.sc
