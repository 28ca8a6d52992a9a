% sphereflakes of levels 0..3 with different axes, radii and instance
% transforms; diffuse + phong, point light, no GI
image {
   resolution 160 96
   aa 0 1
   filter box
}
camera {
   type pinhole
   eye 0 -9 3
   target 0 0 0.3
   up 0 0 1
   fov 62
   aspect 1.666667
}
light {
   type point
   color 1 1 1
   power 900
   p -4 -6 8
}
shader {
   name dif
   type diffuse
   diff 0.6 0.6 0.6
}
shader {
   name shiny
   type phong
   diff 0.2 0.3 0.5
   spec 0.5 0.5 0.5 30
   samples 0
}
object {
   shader dif
   transform { translate -4.5 0 0 }
   type sphereflake
   name l0
   level 0
}
object {
   shader shiny
   transform { rotatez 20 translate -1.6 0 0 }
   type sphereflake
   name l1
   level 1
   axis 1 0 0
}
object {
   noinstance
   type sphereflake
   name l2
   level 2
   axis 0 1 1
   radius 0.8
}
instance {
   name l2a
   geometry l2
   transform { scale 1.2 1 1 rotatex 30 translate 1.4 0 0.2 }
   shader dif
}
object {
   shader shiny
   transform { scaleu 0.9 translate 4.3 0 0 }
   type sphereflake
   name l3
   level 3
}
object {
   shader dif
   type plane
   p 0 0 -1.3
   n 0 0 1
}
