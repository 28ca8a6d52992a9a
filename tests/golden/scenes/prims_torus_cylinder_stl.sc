% torus, cylinder and a binary .stl file-mesh (smooth normals) on a plane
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
      rotatex 60
      translate -1.7 0 0.9
   }
   type torus
   r 0.25 0.7
}
object {
   shader s2
   transform {
      scale 0.5 0.5 0.8
      rotatey 20
      translate 0.2 0.6 0.8
   }
   type cylinder
}
object {
   shader s3
   transform {
      rotatez 10
      translate 1.9 -0.3 0.6
   }
   type file-mesh
   name "gem"
   filename gem.stl
   smooth_normals true
}
