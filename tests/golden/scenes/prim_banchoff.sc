% the banchoff quartic, scaled and turned, on a plane
image {
   resolution 160 120
   aa 0 1
   filter gaussian
}
camera {
   type pinhole
   eye 1 -7 4
   target 0 0 0.9
   up 0 0 1
   fov 40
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
   shader s2
   transform {
      rotatez 30
      rotatex 20
      scaleu 1.1
      translate -0.2 0 1.4
   }
   type banchoff
}
object {
   shader s1
   transform {
      scaleu 0.5
      translate 2.3 -0.5 0.6
   }
   type banchoff
}
