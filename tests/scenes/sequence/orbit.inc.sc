% Shared by every frame of the example sequence: shaders (one textured),
% a light, a ground plane and three spheres. textures/brick.jpg is a copy of
% the Sunflow examples' textures/brick_color.jpg (see tests/scenes/sunflow).
light {
   type point
   color 1 1 1
   power 1500
   p -3 -4 6
}
shader {
   name brick
   type diffuse
   texture textures/brick.jpg
}
shader {
   name red
   type diffuse
   diff 0.8 0.2 0.2
}
shader {
   name blue
   type phong
   diff 0.2 0.3 0.8
   spec 0.6 0.6 0.6 30
   samples 0
}
object {
   shader brick
   type plane
   p 0 0 0
   n 0 0 1
}
object {
   shader red
   type sphere
   c -1.2 0 0.6
   r 0.6
}
object {
   shader blue
   type sphere
   c 0.9 0.6 0.6
   r 0.6
}
object {
   shader red
   type sphere
   c 0.4 -1.3 0.35
   r 0.35
}
