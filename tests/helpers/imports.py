"""The one way a test imports an optional module (ROS, a built interface package).

Missing: the test is skipped, except under ``PROBE_REQUIRE_ROS=1`` (``scripts/test.sh``
sets it), where a missing module is an error, so a broken install fails instead of skipping.
"""

from __future__ import annotations

import importlib
import os
from types import ModuleType

import pytest


def require_module(name: str) -> ModuleType:
    """Import ``name``, or skip the test when it is missing (fail under PROBE_REQUIRE_ROS=1).

    Parameters
    ----------
    name : str
        Dotted module name, e.g. ``"rclpy"`` or ``"probe_msgs.srv"``.

    Returns
    -------
    module
        The imported module.
    """
    if os.environ.get("PROBE_REQUIRE_ROS") == "1":
        return importlib.import_module(name)
    # ImportError too, not only ModuleNotFoundError: a half-installed ROS (a missing shared
    # library) is "no ROS here" as well.
    return pytest.importorskip(
        name, reason=f"{name} is not importable (run scripts/setup.sh)", exc_type=ImportError
    )
