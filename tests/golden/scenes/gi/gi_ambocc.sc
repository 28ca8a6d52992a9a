% ambient occlusion as the GI term, limited distance, with a point light
image {
   resolution 128 96
   aa 0 0
   filter box
}
gi {
   type ambocc
   bright 0.6 0.6 0.7
   dark 0.05 0.05 0.05
   samples 32
   maxdist 2
}
light {
   type point
   color { "sRGB nonlinear" 1.0 0.9 0.8 }
   power 300
   p 3 -4 6
}
include outdoor.inc.sc
