"""probe_driver: the driver interface of the four-probe cell, apart from any implementation.

What every driver of the cell shares, simulated or real: plans as the driver sees them
(:mod:`~probe_driver.plan_records`), the checks a plan must pass before anything moves
(:mod:`~probe_driver.validation`), the stages and their motion (:mod:`~probe_driver.stages`,
:mod:`~probe_driver.profiles`, :mod:`~probe_driver.segments`, :mod:`~probe_driver.trajectory`),
plan acceptance off the control loop (:mod:`~probe_driver.acceptance`), the message
conversions (:mod:`~probe_driver.conversions`) and the errors (:mod:`~probe_driver.errors`).
``probe_driver_sim`` is one implementation; the executive depends on this package only.
"""

__version__ = "0.1.0"
