% one-sided mesh light; constant, uber (mirror and glossy), shiny, mirror, ward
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
   type meshlight
   name "panel"
   emit 1 1 1
   radiance 12
   samples 6
   points 4
      -2 -2 4
      -2 -1 4
      -1 -1 4.3
      -1 -2 4.3
   triangles 2
      0 2 1
      0 3 2
}
shader {
   name ground
   type uber
   diff 0.6 0.6 0.6
   spec 0.3 0.3 0.3
   glossy 0.2
   samples 2
}
shader {
   name s1
   type shiny
   diff 0.8 0.3 0.1
   refl 0.6
}
shader {
   name s2
   type uber
   diff 0.1 0.1 0.5
   spec 0.5 0.5 0.5
}
shader {
   name s3
   type ward
   diff 0.2 0.5 0.2
   spec 0.4 0.4 0.4
   rough 0.1 0.3
   samples 2
}
shader {
   name c
   type constant
   color 1.0 0.8 0.2
}
shader {
   name m
   type mirror
   refl 0.8 0.8 0.9
}
include common_geo.inc.sc
object {
   shader c
   type sphere
   c -0.3 -1.4 0.3
   r 0.3
}
object {
   shader m
   type sphere
   c 2.6 1.5 0.6
   r 0.6
}
