% irradiance caching with path-traced final gathering (no global map)
image {
   resolution 128 96
   aa 0 0
   filter box
}
trace-depths {
   diff 2
   refl 2
   refr 2
}
gi {
   type irr-cache
   samples 128
   tolerance 0.2
   spacing 1 20
}
include cornell.inc.sc
object {
   shader grey
   type sphere
   c -25 20 20
   r 20
}
object {
   shader gold
   type sphere
   c 28 -5 18
   r 18
}
