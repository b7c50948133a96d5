# The plate as the environment classifier found it in the colour image.
bool found
float32 center_u
float32 center_v
float32 radius_px
# a, b, c of the table plane fitted around the plate: depth = a*u + b*v + c (metres).
float32[3] table_plane
