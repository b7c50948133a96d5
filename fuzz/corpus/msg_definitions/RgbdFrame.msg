# One synchronised, validated RGB-D frame from the wrist camera.
# header: stamp and frame of the colour image (camera_color_optical_frame).
std_msgs/Header header
# Colour, always rgb8.
sensor_msgs/Image color
# Depth aligned to colour, always 16UC1 in millimetres (0 = no reading).
sensor_msgs/Image depth
sensor_msgs/CameraInfo camera_info
