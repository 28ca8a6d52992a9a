% glass with absorption on a triangle mesh and on a sphere (see-through
% shadows), trace-depths, and a spherical light seen directly
image {
   resolution 160 120
   aa 0 1
   filter triangle
}
trace-depths {
   diff 1
   refl 2
   refr 3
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
   type spherical
   color 1 1 1
   radiance 40
   center -2 -2 4
   radius 0.3
   samples 8
}
shader {
   name ground
   type diffuse
   diff 0.7 0.7 0.7
}
shader {
   name s1
   type glass
   eta 1.4
   color 1 1 1
   absorbtion.distance 1.0
   absorbtion.color 0.3 0.6 0.9
}
shader {
   name s2
   type diffuse
   diff 0.8 0.4 0.1
}
shader {
   name s3
   type glass
   eta 1.5
   color 0.9 1 0.9
   absorbtion.distance 2.0
   absorbtion.color 0.8 0.8 0.8
}
include common_geo.inc.sc
