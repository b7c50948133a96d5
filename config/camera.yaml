# Parameters of feeding-camera (ROS 2 parameter file: node name, then ros__parameters).
# Topics are renamed with remapping, e.g. -r /camera/color/image_raw:=/local/camera/color/image_raw
camera:
  ros__parameters:
    # Largest colour/depth stamp difference of a pair, ms (0: exact match, as realsense2_camera
    # stamps aligned depth with the colour frame's stamp).
    sync_slop_ms: 0.0
    # Unmatched images of each kind kept waiting for their partner.
    queue_size: 5
    # Publish at most this many frames per second (0: every frame).
    max_rate_hz: 0.0
    # QoS of the camera subscriptions: sensor_data (best effort) or default (reliable).
    input_qos: sensor_data
    # image_transport: raw, or compressed (<colour topic>/compressed, JPEG or PNG), and raw or
    # compressedDepth (<depth topic>/compressedDepth, compressed_depth_image_transport's 16-bit
    # PNG). The ADA robot sends both compressed between its computers.
    color_transport: raw
    depth_transport: raw
    # An input (colour, depth, camera_info) that had been flowing and is quiet this long is
    # logged as stopped (once, and again when it resumes); 0: not watched.
    input_timeout_s: 2.0
