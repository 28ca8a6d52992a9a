% shared by the caustics golden scenes: camera, floor and back wall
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
