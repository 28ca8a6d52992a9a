% sun and sky: low sun, turbidity 4, teapot (tessellated bezier patches)
image {
   resolution 160 120
   aa 0 1
   filter triangle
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
   type sunsky
   up 0 0 1
   east 0 1 0
   sundir 1 -1 0.6
   turbidity 4
   samples 16
}
shader {
   name ground
   type diffuse
   diff 0.5 0.5 0.5
}
shader {
   name s1
   type shiny
   diff 0.7 0.2 0.2
   refl 0.4
}
shader {
   name s2
   type diffuse
   diff 0.2 0.6 0.9
}
shader {
   name s3
   type phong
   diff 0.8 0.7 0.2
   spec 0.5 0.5 0.5 50
   samples 0
}
include common_geo.inc.sc
object {
   shader s2
   transform {
      scaleu 0.006
      translate 0 -2 0
   }
   type teapot
   subdivs 6
}
