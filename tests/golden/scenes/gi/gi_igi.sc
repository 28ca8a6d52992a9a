% instant GI (virtual point lights, one set, no bias compensation) in the
% cornell box with a mirror sphere, as cornell_box_jensen.sc uses it
image {
   resolution 128 96
   aa 0 0
   filter box
}
trace-depths {
   diff 4
   refl 3
   refr 2
}
gi {
   type igi
   samples 64
   sets 1
   b 0.00003
   bias-samples 0
}
include cornell.inc.sc
object {
   shader mirror
   type sphere
   c -30 30 20
   r 20
}
object {
   shader grey
   type sphere
   c 28 2 20
   r 20
}
