"""Review of a recorded run, split by job (pure Python, no rclpy).

- :mod:`~probe_cell.review.data`: the recording as arrays, its plan read by the typed
  reader; poses, steps and roles at a time;
- :mod:`~probe_cell.review.closed_loop`: a live run's closed-loop series (measured vs
  planned orientation, replans, disturbances);
- :mod:`~probe_cell.review.timeline`: the timeline's axis, label rows and frame choice;
- :mod:`~probe_cell.review.view`: the data of the page's 3D view and timeline (JSON);
- :mod:`~probe_cell.review.page`: the self-contained HTML page (three.js inlined);
- :mod:`~probe_cell.review.figures`: the static PNG timeline, GIF animation and
  closed-loop PNG;
- :mod:`~probe_cell.review.render`: ties them together (``render_review``) and is the
  ``probe-review`` console script.
"""
