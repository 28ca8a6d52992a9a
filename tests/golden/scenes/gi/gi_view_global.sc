% `override view-global false`: what final-gather rays see, here the
% global grid photon map
include gi_irrcache_grid.sc
shader {
   name vglobal
   type view-global
}
override vglobal false
