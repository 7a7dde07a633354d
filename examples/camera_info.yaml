# A ROS camera_info file (the format camera_calibration writes): a 640x480 camera with
# plumb_bob distortion. examples/ros_camera_info.py reads it.
image_width: 640
image_height: 480
camera_name: example_camera
camera_matrix:
  rows: 3
  cols: 3
  data: [612.3, 0.0, 318.2, 0.0, 608.9, 243.7, 0.0, 0.0, 1.0]
distortion_model: plumb_bob
distortion_coefficients:
  rows: 1
  cols: 5
  data: [-0.08, 0.02, 0.0005, -0.0003, 0.0]
rectification_matrix:
  rows: 3
  cols: 3
  data: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
projection_matrix:
  rows: 3
  cols: 4
  data: [612.3, 0.0, 318.2, 0.0, 0.0, 608.9, 243.7, 0.0, 0.0, 0.0, 1.0, 0.0]
