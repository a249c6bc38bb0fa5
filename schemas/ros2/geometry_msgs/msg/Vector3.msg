# Free vector in 3D space.
float64 x
float64 y
float64 z
