% caustic photons from a mesh light (a quad, listed first) and a
% directional light through a glass sphere onto a phong floor
image {
   resolution 128 96
   aa 0 0
   filter box
}
trace-depths {
   diff 1
   refl 3
   refr 4
}
photons {
   caustics 300000 kd 80 0.3
}
light {
   type meshlight
   name lamp
   emit 1 1 1
   radiance 12
   samples 4
   points 4
      -0.5 -1.5 5
       0.5 -1.5 5
       0.5 -0.5 5
      -0.5 -0.5 5
   triangles 2
      0 2 1
      0 3 2
}
light {
   type directional
   source 3 -3 6
   target 0 0 0
   radius 2.5
   emit 1.5 1.2 0.9
   intensity 1
}
shader {
   name glass
   type glass
   eta 1.6
   color 1 1 1
}
shader {
   name floor
   type phong
   diff 0.6 0.6 0.6
   spec 0.2 0.2 0.2 20
}
camera {
   type pinhole
   eye 0 -9 4
   target 0 0 1
   up 0 0 1
   fov 45
   aspect 1.333333
}
object {
   shader floor
   type plane
   p 0 0 0
   n 0 0 1
}
object {
   shader glass
   type sphere
   c 0 -0.4 1.1
   r 1.1
}
