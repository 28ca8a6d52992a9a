% the fake ambient term (sky/ground blend) beside a directional light
image {
   resolution 128 96
   aa 0 1
   filter gaussian
}
gi {
   type fake
   up 0 0 1
   sky 0.25 0.3 0.45
   ground 0.15 0.1 0.05
}
light {
   type directional
   source 4 -6 8
   target 0 0 0
   radius 20
   emit 2 2 1.8
   intensity 1
}
include outdoor.inc.sc
