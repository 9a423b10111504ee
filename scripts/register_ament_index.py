"""Register the venv's ROS Python packages in its ament index, as colcon would install them.

``ros2 run PKG EXE`` finds a package's prefix through the ament index
(``<prefix>/share/ament_index/resource_index/packages/PKG``) and runs the executable
``<prefix>/lib/PKG/EXE``; ``ros2 pkg`` and ``get_package_share_directory`` read
``<prefix>/share/PKG/package.xml``. A PEP 660 editable install (scripts/setup.sh, step 4)
writes none of these, only the console scripts in ``<venv>/bin``. This writes, for every
package directory given (prefix = the venv):

- ``share/ament_index/resource_index/packages/PKG`` (an empty marker, as colcon's);
- ``share/PKG/package.xml`` (a symbolic link to the source's, so it stays current);
- ``lib/PKG/EXE`` for each of the distribution's console scripts: a symbolic link to
  ``bin/EXE`` (whose shebang is the venv's python). ``lib/PKG`` is rebuilt each time, so a
  script removed from ``setup.py`` does not linger.

Usage (scripts/setup.sh runs it): ``python register_ament_index.py VENV PKG_DIR...``.
"""

from __future__ import annotations

import importlib.metadata
import shutil
import sys
import xml.etree.ElementTree as ET
from pathlib import Path


def package_name(package_dir: Path) -> str:
    """The ``<name>`` of ``package_dir/package.xml``."""
    name = ET.parse(package_dir / "package.xml").getroot().findtext("name")
    if not name:
        raise SystemExit(f"register_ament_index: no <name> in {package_dir / 'package.xml'}")
    return name.strip()


def console_scripts(distribution: str) -> list[str]:
    """Names of the console scripts of an installed distribution."""
    dist = importlib.metadata.distribution(distribution)
    return sorted(ep.name for ep in dist.entry_points if ep.group == "console_scripts")


def _link(target: Path, link: Path) -> None:
    if link.is_symlink() or link.exists():
        link.unlink()
    link.symlink_to(target)


def register(venv: Path, package_dir: Path) -> list[str]:
    """Register one package; returns the executables written under ``lib/PKG``."""
    name = package_name(package_dir)
    index = venv / "share" / "ament_index" / "resource_index" / "packages"
    index.mkdir(parents=True, exist_ok=True)
    (index / name).write_text("", encoding="utf-8")
    share = venv / "share" / name
    share.mkdir(parents=True, exist_ok=True)
    _link((package_dir / "package.xml").resolve(), share / "package.xml")
    lib = venv / "lib" / name
    shutil.rmtree(lib, ignore_errors=True)
    lib.mkdir(parents=True)
    written = []
    for script in console_scripts(name):
        target = venv / "bin" / script
        if not target.exists():
            raise SystemExit(f"register_ament_index: {name}'s script {target} is missing")
        _link(target, lib / script)
        written.append(script)
    return written


def main(argv: list[str]) -> int:
    if len(argv) < 2:
        print(__doc__.strip().splitlines()[-1], file=sys.stderr)
        return 2
    venv = Path(argv[0]).resolve()
    for d in argv[1:]:
        register(venv, Path(d))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
