"""The camera block: its calibration, renderer, detector and their benchmark."""
