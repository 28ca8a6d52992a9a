% path-traced GI with two diffuse bounces in the cornell box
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
   type path
   samples 32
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
