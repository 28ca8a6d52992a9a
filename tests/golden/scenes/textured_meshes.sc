% textured shaders (diffuse, phong, shiny, ward, amb-occ), the 3-point plane's
% uvs, mesh normals/uvs in vertex and facevarying form, and face_shaders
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
   type point
   color 1 1 1
   power 300
   p -3 -4 6
}
shader {
   name tdiff
   type diffuse
   texture textures/brick_color.jpg
}
shader {
   name tphong
   type phong
   texture textures/brick_color.jpg
   spec 0.4 0.4 0.4 20
   samples 0
}
shader {
   name tshiny
   type shiny
   texture textures/brick_color.jpg
   refl 0.3
}
shader {
   name tward
   type ward
   texture textures/brick_color.jpg
   spec 0.3 0.3 0.3
   rough 0.2 0.05
   samples 0
}
shader {
   name tao
   type amb-occ
   texture textures/brick_color.jpg
   dark 0.1 0.1 0.1
   samples 8
   dist 1.5
}
shader {
   name blue
   type diffuse
   diff 0.2 0.3 0.9
}
object {
   shader tdiff
   type plane
   p 0 0 0
   p 1.5 0 0
   p 0 1.5 0
}
% vertex normals + vertex uvs (a bent quad strip)
object {
   shader tphong
   type generic-mesh
   name "strip"
   points 6
      -2.6 -1 0.1
      -2.6 -1 1.5
      -1.8 -0.4 0.1
      -1.8 -0.4 1.5
      -1.0 -1 0.1
      -1.0 -1 1.5
   triangles 4
      0 2 1
      1 2 3
      2 4 3
      3 4 5
   normals vertex
      -0.7 -0.7 0
      -0.7 -0.7 0
      0 -1 0
      0 -1 0
      0.7 -0.7 0
      0.7 -0.7 0
   uvs vertex
      0 0
      0 1
      0.5 0
      0.5 1
      1 0
      1 1
}
% facevarying normals + facevarying uvs, two face shaders
object {
   shaders 2
      tshiny
      blue
   type generic-mesh
   name "tent"
   points 4
      -0.5 0 0.05
      0.7 0 0.05
      0.1 0.3 1.3
      0.1 -1.0 0.6
   triangles 2
      0 1 2
      0 3 1
   normals facevarying
      0 -1 0.2  0 -1 0.2  0 -1 0.2
      0 -0.4 -1  0 -0.4 -1  0 -0.4 -1
   uvs facevarying
      0 0  1 0  0.5 1
      0 0  0.5 1  1 0
   face_shaders
      0 1
}
object {
   shader tward
   type sphere
   c 1.6 0.3 0.7
   r 0.7
}
object {
   shader tao
   type sphere
   c 0.2 1.4 0.5
   r 0.5
}
