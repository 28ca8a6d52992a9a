% motion blur: a teapot moving and turning over three transform steps while
% the shutter is open, next to a still one
image {
   resolution 160 120
   aa 0 1
   samples 4
   filter gaussian
}
camera {
   type pinhole
   shutter 0 1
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
   shader s2
   transform steps 3 times 0 1
   {
      scaleu 0.012
      rotatez 0
      translate -2.0 0 0
   }
   {
      scaleu 0.012
      rotatez 25
      translate -0.9 0.3 0.3
   }
   {
      scaleu 0.012
      rotatez 40
      translate 0.0 0.2 0
   }
   type teapot
   name moving
   subdivs 5
}
object {
   shader s1
   transform {
      scaleu 0.01
      rotatez -30
      translate 1.8 0.6 0
   }
   type teapot
   name still
   subdivs 5
}
