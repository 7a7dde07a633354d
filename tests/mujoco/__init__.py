"""The MuJoCo plant (visrhc.mujoco): models, camera, bad input, the closed loop."""
