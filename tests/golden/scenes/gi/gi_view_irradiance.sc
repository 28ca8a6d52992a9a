% `override view-irradiance false`: the irradiance cache's values
include gi_irrcache_grid.sc
shader {
   name virr
   type view-irradiance
}
override virr false
