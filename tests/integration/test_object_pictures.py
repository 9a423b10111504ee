"""Pictures of the bundled objects (probe_tools.object_pictures, matplotlib off-screen).

One object rendered with its contact points to a small PNG, and the command that draws
every bundled object (what docs/img holds). The objects themselves are tested in
tests/unit/test_objects.py.
"""

from __future__ import annotations

import numpy as np

from probe_planner.core.objects import bundled_object_names, load_bundled
from probe_tools.object_pictures import render_object_png

NAMES = bundled_object_names()


def test_render_png(tmp_path):
    from probe_planner.core.contacts import sample_contacts

    obj = load_bundled("lpart")
    contacts = sample_contacts(obj, 12, np.random.default_rng(0))
    path = render_object_png(obj, tmp_path / "lpart.png", contacts)
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    assert len(data) < 150_000


def test_pictures_cli_draws_every_bundled_object(tmp_path, capsys):
    from probe_tools.object_pictures import main as pictures

    assert pictures([str(tmp_path)]) == 0
    for name in NAMES:
        assert (tmp_path / f"{name}.png").read_bytes()[:4] == b"\x89PNG"
    assert capsys.readouterr().out.count("contacts, extent") == len(NAMES)
