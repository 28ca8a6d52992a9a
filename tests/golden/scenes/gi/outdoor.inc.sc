% shared by the gi golden scenes: a floor, a back wall and three spheres
camera {
   type pinhole
   eye 0 -9 4
   target 0 0 1
   up 0 0 1
   fov 45
   aspect 1.333333
}
shader {
   name floor
   type diffuse
   diff 0.7 0.7 0.7
}
shader {
   name red
   type diffuse
   diff 0.8 0.2 0.15
}
shader {
   name shinyblue
   type phong
   diff 0.15 0.25 0.7
   spec 0.4 0.4 0.4 40
}
object {
   shader floor
   type plane
   p 0 0 0
   n 0 0 1
}
object {
   shader floor
   type plane
   p 0 3 0
   n 0 -1 0
}
object {
   shader red
   type sphere
   c -1.6 0 1
   r 1
}
object {
   shader shinyblue
   type sphere
   c 1.2 0.5 0.8
   r 0.8
}
object {
   shader floor
   type sphere
   c 0.1 -1.4 0.45
   r 0.45
}
