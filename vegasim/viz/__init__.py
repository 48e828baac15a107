"""3D views of a run (``vegasim viz``): pyvista, offscreen, no X server needed.

- :mod:`.headless`: pyvista set up for offscreen rendering (EGL through Mesa where there is
  no display; see docs/guide.md for what the machine needs).
- :mod:`.runview`: what a view needs from a run directory: the resolved scenario it played
  (scenario.json), the scene's Gaussians, each object's box and state, the camera per frame.
- :mod:`.scene3d`: one frame as a picture (point cloud, boxes by state with priorities,
  frustum and trajectory), and an animation over a frame range (mp4 or gif).
- The timeline view (why a frame missed its deadline) is a 2D lane chart from
  :func:`vegasim.report.timeline.fig_frame_timeline`.
"""
