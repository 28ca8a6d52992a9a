% Frame 12 of 12 of a camera orbit (see README, "Rendering a sequence").
image {
   resolution 64 48
   aa 0 0
   filter box
}
bucket 16 row
camera {
   type pinhole
   eye 5.1962 -3.0000 3
   target 0 0 0.5
   up 0 0 1
   fov 50
   aspect 1.333333
}
include orbit.inc.sc
