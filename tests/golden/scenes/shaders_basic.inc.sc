shader {
   name ground
   type diffuse
   diff 0.7 0.7 0.7
}
shader {
   name s1
   type diffuse
   diff 0.8 0.2 0.2
}
shader {
   name s2
   type phong
   diff 0.2 0.3 0.8
   spec 0.6 0.6 0.6 30
   samples 0
}
shader {
   name s3
   type diffuse
   diff 0.3 0.8 0.3
}
