"""Recording, replay and review of the four-probe cell.

Pure modules (no rclpy, no message packages): :mod:`probe_cell.schemas`,
:mod:`probe_cell.mcap_io`, :mod:`probe_cell.scene`, and the review —
:mod:`probe_cell.review.render` (entry point) over :mod:`probe_cell.review.data` (loader),
:mod:`probe_cell.review.closed_loop` (closed-loop loader), :mod:`probe_cell.review.timeline`,
:mod:`probe_cell.review.view`, :mod:`probe_cell.review.page` (HTML),
:mod:`probe_cell.review.figures` (PNG, GIF); checking a page in a browser is tooling
(:mod:`probe_tools.review_browser`). ROS modules:
:mod:`probe_cell.recorder`, :mod:`probe_cell.replay`, :mod:`probe_cell.scene_node` (live)
over :mod:`probe_cell.scene_builder` (also under :mod:`probe_cell.scene_rewrite`, offline),
:mod:`probe_cell.conversions`, :mod:`probe_cell.cell`.
"""
