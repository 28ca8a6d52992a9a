% quaternion julia sets (default and custom q) under instance transforms,
% diffuse + phong, one point light and a directional light, no GI
image {
   resolution 128 96
   aa 0 1
   filter box
}
camera {
   type pinhole
   eye -6 0.5 1.5
   target 0 0 0
   up 0 1 0
   fov 50
   aspect 1.333333
}
light {
   type point
   color 1 1 0.9
   power 1500
   p -6 6 4
}
light {
   type directional
   source 3 6 -2
   target 0 0 0
   radius 100
   emit 0.8 0.8 1.0
}
shader {
   name dif
   type diffuse
   diff 0.7 0.6 0.5
}
shader {
   name shiny
   type phong
   diff 0.3 0.4 0.6
   spec 0.4 0.4 0.4 40
   samples 0
}
object {
   shader dif
   transform { rotatey 30 translate 0 0 1.6 }
   type julia
   name a
}
object {
   shader shiny
   transform { scaleu 0.9 rotatey 45 rotatex -55 translate 0 0 -1.6 }
   type julia
   name b
   q -0.125 -0.256 0.847 0.0895
   iterations 8
   epsilon 0.001
}
object {
   shader dif
   type plane
   p 0 -1.8 0
   n 0 1 0
}
