"""``colcon test`` runs this package's share of the repository's unit tier.

The unit tests live with the others in ``tests/unit``; ``tests/helpers/tiers.py`` lists
which are this package's and runs them (``run_package_unit_tier``).
"""

import runpy
from pathlib import Path

TIERS = Path(__file__).resolve().parents[4] / "tests" / "helpers" / "tiers.py"


def test_the_packages_unit_tier_passes():
    status, output = runpy.run_path(str(TIERS))["run_package_unit_tier"]("probe_cell")
    assert status == 0, output
