"""Helpers of the tests, imported as modules (``from helpers.ros import wait_for``).

pytest puts ``tests/`` on ``sys.path`` (its root conftest lives there), so this package is
importable from every tier; conftests hold hooks and fixtures only.
"""
