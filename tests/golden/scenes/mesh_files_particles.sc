% file-mesh (.obj with a quad, .ra3 with smooth normals) and particles
% read from a big-endian float file
image {
   resolution 160 120
   aa 0 1
   filter gaussian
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
object {
   shader ground
   type plane
   p 0 0 0
   n 0 0 1
}
object {
   shader s1
   transform {
      translate -1 0 0
   }
   type file-mesh
   name "pyramid"
   filename pyramid.obj
   smooth_normals false
}
object {
   shader s2
   transform {
      scaleu 1.4
      translate 1 0.4 0.7
   }
   type file-mesh
   name "ball"
   filename ball.ra3
   smooth_normals true
}
object {
   shader s3
   type particles
   filename ring.dat
   radius 0.2
}
