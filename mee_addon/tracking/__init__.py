"""Camera tracking: a pose for every frame of the head camera's video, with pycolmap on a CPU.

Structure from motion on every frame is far too slow on a laptop (minutes for ten seconds of
video), so the work is split by what each step is good at: a cheap optical-flow pass picks
keyframes where the view has changed enough (``keyframes``), pycolmap maps only those
(``colmap_map``), and every other frame is registered against the map's 3D points, tracked
into it by optical flow from the keyframes on both sides (``register``). ``trajectory`` turns
the per-frame results into the ``camera.npz`` arrays; ``solve`` runs the whole thing and
``ply`` writes the point cloud. ``lens_choice`` decides which lens all of it uses (given, the
ChArUco board in view, the GoPro table, or self-calibration), and the lens is a model in the
map and in PnP, never a resampling of the frames. ``accuracy`` scores a trajectory against
ground truth (the ``eval`` keys ``slam_*``; ``synth.demo_clip`` renders a short clip with
known poses for the tests), ``walk_clip`` a forward walk down a street through any lens
(``plane_render``), and ``benchmark`` (``bench --only slam``) compares with a plain pycolmap run.

Poses are in the map's own coordinates and scale; the calibration stage aligns them to the
world with the board placements.
"""
