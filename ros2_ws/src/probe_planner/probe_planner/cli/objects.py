"""Regenerate the bundled objects' mesh files from their generators (``--write``)."""

from __future__ import annotations

import argparse
import pathlib

from probe_planner.core.objects import write_bundled


def main(argv: list[str] | None = None) -> int:
    """Command line: ``--write`` regenerates the bundled files (pictures of them:
    ``python -m probe_tools.object_pictures DIR``)."""
    parser = argparse.ArgumentParser(
        prog="python -m probe_planner.cli.objects", description=__doc__.splitlines()[0]
    )
    parser.add_argument("--write", action="store_true", help="regenerate the bundled meshes")
    parser.add_argument("--out", type=pathlib.Path, help="directory for --write (default: package)")
    args = parser.parse_args(argv)
    if not args.write:
        parser.error("nothing to do: give --write")
    for path in write_bundled(args.out):
        print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
