% override with photons: every surface, for camera rays and for the
% virtual-light photons of instant GI, is the grey diffuse shader
image {
   resolution 128 96
   aa 0 0
   filter box
}
trace-depths {
   diff 3
   refl 2
   refr 2
}
gi {
   type igi
   samples 64
   sets 1
   c 0.0001
   bias-samples 0
}
include cornell.inc.sc
override grey true
object {
   shader mirror
   type sphere
   c -30 30 20
   r 20
}
object {
   shader gold
   type sphere
   c 28 2 20
   r 20
}
