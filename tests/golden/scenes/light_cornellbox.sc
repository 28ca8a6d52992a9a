% the built-in cornell box light with a mirror and a diffuse sphere
image {
   resolution 120 120
   aa 0 1
   filter gaussian
}
camera {
   type pinhole
   eye 0 -205 50
   target 0 0 50
   up 0 0 1
   fov 45
   aspect 1
}
light {
   type cornellbox
   corner0 -60 -60 0
   corner1 60 60 100
   left 0.80 0.25 0.25
   right 0.25 0.25 0.80
   top 0.70 0.70 0.70
   bottom 0.70 0.70 0.70
   back 0.70 0.70 0.70
   emit 15 15 15
   samples 16
}
shader {
   name mirror
   type mirror
   refl 0.7 0.7 0.7
}
shader {
   name white
   type diffuse
   diff 0.8 0.8 0.8
}
object {
   shader mirror
   type sphere
   c -23 30 20
   r 20
}
object {
   shader white
   type sphere
   c 22 -27 20
   r 20
}
