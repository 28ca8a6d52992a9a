% instant GI with several light sets, a larger clamp and bias compensation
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
   type igi
   samples 48
   sets 4
   c 0.0005
   bias-samples 16
}
include cornell.inc.sc
object {
   shader gold
   type sphere
   c -25 20 20
   r 20
}
object {
   shader grey
   type sphere
   c 28 -5 18
   r 18
}
