% `override view-caustics false`: the caustic photon map alone
include caustics_point_sphere.sc
shader {
   name vcaustics
   type view-caustics
}
override vcaustics false
