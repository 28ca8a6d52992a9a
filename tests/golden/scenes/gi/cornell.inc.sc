% shared by the gi golden scenes: the cornell box light and its camera
camera {
   type pinhole
   eye 0 -205 50
   target 0 0 50
   up 0 0 1
   fov 45
   aspect 1.333333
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
   samples 8
}
shader {
   name grey
   type diffuse
   diff 0.7 0.7 0.7
}
shader {
   name gold
   type phong
   diff 0.6 0.45 0.1
   spec 0.3 0.3 0.3 30
}
shader {
   name mirror
   type mirror
   refl 0.7 0.7 0.7
}
