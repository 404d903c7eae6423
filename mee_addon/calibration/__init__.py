"""Calibration, camera alignment and time synchronisation (supplement section 3.2).

The one place where the watches' arbitrary frames and clocks and the camera's arbitrary SLAM
coordinates are tied to the world of the T-pose and to the video's clock. Each step is its
own module so that a wrong answer can be traced to the signal that caused it; the
``calibrate`` stage (``mee_addon.stages.calibrate``) runs them in order.
"""
