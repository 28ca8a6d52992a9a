% ambocc GI with unlimited distance under a background: Sunflow counts
% every unlimited ray as blocked by the infinite background, so all
% surfaces get the dark colour
image {
   resolution 128 96
   aa 0 0
   filter box
}
background {
   color 0.3 0.4 0.6
}
gi {
   type ambocc
   bright 1 1 1
   dark 0.3 0.1 0.1
   samples 16
}
light {
   type point
   color 1 1 1
   power 300
   p 3 -4 6
}
include outdoor.inc.sc
