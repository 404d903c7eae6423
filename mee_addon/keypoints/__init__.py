"""2D hand keypoints in the head camera's picture: what F_opt fits the wrists to.

Split by job: ``schema`` is ``keypoints.json`` (read, written, checked), ``head_view`` the
world camera the picture was taken from, ``detections`` what a detector reports in a frame,
``simulated`` the detector of synthetic takes, ``handedness`` which hand a detection is,
``flow`` bridging the detector's gaps by optical flow, ``track`` the whole pass.
"""
