% shared test geometry: ground plane, three spheres, a box mesh
object {
   shader ground
   type plane
   p 0 0 0
   n 0 0 1
}
object {
   shader s1
   type sphere
   c -1.6 0 0.7
   r 0.7
}
object {
   shader s2
   type sphere
   c 0 0.8 0.7
   r 0.7
}
object {
   shader s3
   type generic-mesh
   name "cube"
   points 8
      0.9 -0.5 0
      2.1 -0.5 0
      2.1 0.7 0
      0.9 0.7 0
      0.9 -0.5 1.2
      2.1 -0.5 1.2
      2.1 0.7 1.2
      0.9 0.7 1.2
   triangles 12
      0 2 1
      0 3 2
      4 5 6
      4 6 7
      0 1 5
      0 5 4
      1 2 6
      1 6 5
      2 3 7
      2 7 6
      3 0 4
      3 4 7
   normals none
   uvs none
}
