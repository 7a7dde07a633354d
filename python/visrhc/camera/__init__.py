"""The camera in pixels: what a real camera and its detector deliver to the loop.

- :mod:`visrhc.camera.calibration`: ROS ``camera_info`` and OpenCV calibration files to a
  pixel camera's numbers (intrinsics, plumb_bob distortion).
- :mod:`visrhc.camera.render`: point targets and AprilTags drawn into an 8-bit sensor image.
- :mod:`visrhc.camera.detect`: OpenCV and pupil-apriltags detection, matched to the model points.
- :mod:`visrhc.camera.rendered`: the rendered camera's detector in the closed loop
  (``simulation.measurement = "rendered"``): render, detect and match at each sample.

The pixel camera itself (:class:`visrhc.Intrinsics`) and PnP (:func:`visrhc.solve_pnp`) live in
the core and are importable from :mod:`visrhc`.
"""
