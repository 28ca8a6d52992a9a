% image-based light, locked sample set, mirror and diffuse spheres
image {
   resolution 160 120
   aa 0 1
   filter mitchell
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
   type ibl
   image textures/sky_tiny.hdr
   center 0 -1 0
   up 0 0 1
   lock true
   samples 48
}
shader {
   name ground
   type diffuse
   diff 0.6 0.6 0.6
}
shader {
   name s1
   type mirror
   refl 0.9 0.9 0.9
}
shader {
   name s2
   type diffuse
   diff 0.8 0.8 0.8
}
shader {
   name s3
   type phong
   diff 0.3 0.3 0.6
   spec 0.5 0.5 0.5 40
   samples 0
}
include common_geo.inc.sc
