% caustic photon map from a point light and a spherical light through a
% glass sphere and off a mirror sphere
image {
   resolution 128 96
   aa 0 0
   filter box
}
trace-depths {
   diff 1
   refl 3
   refr 4
}
photons {
   caustics 400000 kd 100 0.3
}
light {
   type point
   color 1 1 1
   power 400
   p -1 -2 5
}
light {
   type spherical
   color 1 0.9 0.7
   radiance 20
   center 3 -1 3.5
   radius 0.3
   samples 8
}
shader {
   name glass
   type glass
   eta 1.5
   color 0.95 0.95 1
}
shader {
   name chrome
   type mirror
   refl 0.9 0.9 0.9
}
include outdoor-bare.inc.sc
object {
   shader glass
   type sphere
   c -0.9 -0.6 1
   r 1
}
object {
   shader chrome
   type sphere
   c 1.5 0.4 0.8
   r 0.8
}
