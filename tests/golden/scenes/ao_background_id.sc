% amb-occ with unlimited distance under a background (every ray counts as
% occluded: Sunflow's infinite-sky quirk), limited distance, and the id shader
image {
   resolution 160 120
   aa 0 1
   filter gaussian
}
background {
   color 0.4 0.5 0.7
}
camera {
   type pinhole
   eye 1 -7 4
   target 0 0 0.6
   up 0 0 1
   fov 45
   aspect 1.333333
}
shader {
   name ground
   type amb-occ
   bright 0.9 0.9 0.9
   dark 0.1 0.1 0.1
   samples 16
   dist 2
}
shader {
   name s1
   type amb-occ
   bright 1 1 1
   dark 0.2 0 0
   samples 16
   dist 0
}
shader {
   name s2
   type amb-occ
   bright 0.3 0.6 1
   dark 0 0 0
   samples 16
   dist 1
}
shader {
   name s3
   type constant
   color 0.2 0.9 0.3
}
include common_geo.inc.sc
