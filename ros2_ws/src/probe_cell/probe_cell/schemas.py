"""Complete ``ros2msg`` message definitions, read from the installed ``.msg`` files.

Pure Python: no rclpy, no message package is imported. The text follows rosbag2's
"complete message definition" (``docs/message_definition_encoding.md`` of ros2/rosbag2),
which the mcap ROS 2 decoder, rosbag2 and Foxglove parse: the top-level ``.msg`` text first,
then every nested type once (recursively, first use first), each after a line of 80 ``=``
and a line ``MSG: pkg/Name``.

Definitions are looked up as ``<prefix>/share/<pkg>/msg/<Name>.msg`` for every prefix of
``AMENT_PREFIX_PATH`` (a sourced ROS install or colcon workspace), then ``sys.prefix`` (the
venv, where the ROS wheels install ``share/``).
"""

from __future__ import annotations

import functools
import os
import re
import struct
import sys
from collections.abc import Iterable, Sequence
from pathlib import Path

from probe_cell.errors import MessageDefinitionError

__all__ = [
    "PRIMITIVE_TYPES",
    "SEPARATOR",
    "definition_search_paths",
    "field_types",
    "find_msg_file",
    "header_stamp_ns",
    "message_definition",
    "normalize_type_name",
    "schema_name",
    "split_definition",
    "starts_with_header",
]

SEPARATOR = "=" * 80

PRIMITIVE_TYPES = frozenset(
    {
        "bool",
        "byte",
        "char",
        "float32",
        "float64",
        "int8",
        "uint8",
        "int16",
        "uint16",
        "int32",
        "uint32",
        "int64",
        "uint64",
        "string",
        "wstring",
    }
)

_TYPE_NAME = re.compile(r"^([A-Za-z][A-Za-z0-9_]*)/(?:msg/)?([A-Z][A-Za-z0-9]*)$")
_BASE_TYPE = re.compile(r"^([A-Za-z0-9_/]+)")


def normalize_type_name(type_name: str) -> tuple[str, str]:
    """Split a message type name into package and message name.

    Parameters
    ----------
    type_name : str
        ``pkg/msg/Name`` (ROS 2 form) or ``pkg/Name`` (the form used inside ``.msg`` files).

    Returns
    -------
    package, name : tuple of str

    Raises
    ------
    MessageDefinitionError
        If ``type_name`` is not a message type name (services and actions are not messages).
    """
    match = _TYPE_NAME.match(type_name.strip()) if isinstance(type_name, str) else None
    if match is None:
        raise MessageDefinitionError(
            f"not a message type name: {type_name!r} (expected 'pkg/msg/Name' or 'pkg/Name')"
        )
    return match.group(1), match.group(2)


def schema_name(type_name: str) -> str:
    """The ``pkg/msg/Name`` form of ``type_name`` (the MCAP schema name rosbag2 writes)."""
    package, name = normalize_type_name(type_name)
    return f"{package}/msg/{name}"


def definition_search_paths(extra: Iterable[str | os.PathLike] = ()) -> tuple[Path, ...]:
    """Install prefixes searched for ``share/<pkg>/msg/<Name>.msg``, in priority order.

    Parameters
    ----------
    extra : iterable of path-like
        Prefixes searched first (each holding a ``share/`` directory).

    Returns
    -------
    tuple of Path
        ``extra``, then the entries of ``AMENT_PREFIX_PATH``, then ``sys.prefix``; duplicates
        removed.
    """
    ament = os.environ.get("AMENT_PREFIX_PATH", "")
    candidates = [*map(str, extra), *(p for p in ament.split(os.pathsep) if p), sys.prefix]
    seen: dict[Path, None] = {}
    for candidate in candidates:
        seen.setdefault(Path(candidate), None)
    return tuple(seen)


def find_msg_file(type_name: str, search_paths: Sequence[Path] | None = None) -> Path:
    """Locate the installed ``.msg`` file of a message type.

    Parameters
    ----------
    type_name : str
        ``pkg/msg/Name`` or ``pkg/Name``.
    search_paths : sequence of Path, optional
        Install prefixes; default :func:`definition_search_paths`.

    Returns
    -------
    Path

    Raises
    ------
    MessageDefinitionError
        If no prefix holds the file; the message lists the prefixes searched.
    """
    package, name = normalize_type_name(type_name)
    prefixes = definition_search_paths() if search_paths is None else tuple(search_paths)
    for prefix in prefixes:
        path = Path(prefix) / "share" / package / "msg" / f"{name}.msg"
        if path.is_file():
            return path
    raise MessageDefinitionError(
        f"no message definition for {package}/msg/{name}: share/{package}/msg/{name}.msg "
        f"is not under any of {[str(p) for p in prefixes]} (is the package built and "
        "AMENT_PREFIX_PATH set?)"
    )


def field_types(msg_text: str, package: str) -> list[str]:
    """Nested (non-primitive) field types of one ``.msg`` text, in order of first use.

    Parameters
    ----------
    msg_text : str
        The text of one ``.msg`` file.
    package : str
        Package the text belongs to (resolves unqualified names such as ``Probe``).

    Returns
    -------
    list of str
        ``pkg/Name`` names, each once. An unqualified name is in ``package`` (ROS 2 has no
        ROS 1 style ``Header`` shorthand).
    """
    found: dict[str, None] = {}
    for line in msg_text.splitlines():
        tokens = line.split()
        # A field or constant line starts with its type; comments and blank lines do not.
        if len(tokens) < 2 or tokens[0].startswith("#"):
            continue
        match = _BASE_TYPE.match(tokens[0])
        if match is None:
            continue
        base = match.group(1)
        if base in PRIMITIVE_TYPES:
            continue
        if "/" in base:
            dep_package, dep_name = normalize_type_name(base)
        else:
            dep_package, dep_name = package, base
        found.setdefault(f"{dep_package}/{dep_name}", None)
    return list(found)


@functools.lru_cache(maxsize=256)
def _definition_cached(type_name: str, search_paths: tuple[Path, ...]) -> str:
    root = "/".join(normalize_type_name(type_name))
    texts: dict[str, str] = {}
    # Depth-first, first use first; `texts` doubles as the visited set so each type is
    # emitted once however often it is nested (Point appears many times in a plan).
    stack: list[tuple[str, str | None]] = [(root, None)]
    order: list[str] = []
    while stack:
        name, parent = stack.pop()
        if name in texts:
            continue
        try:
            path = find_msg_file(name, search_paths)
        except MessageDefinitionError as exc:
            needed = f" (a field type of {parent})" if parent else ""
            raise MessageDefinitionError(f"{exc}{needed}") from None
        text = path.read_text(encoding="utf-8")
        texts[name] = text
        order.append(name)
        package = name.split("/")[0]
        deps = [d for d in field_types(text, package) if d not in texts]
        stack.extend((d, name) for d in reversed(deps))
    parts = [texts[root].rstrip("\n")]
    for name in order[1:]:
        parts.append(f"{SEPARATOR}\nMSG: {name}\n{texts[name].rstrip(chr(10))}")
    return "\n".join(parts) + "\n"


def message_definition(type_name: str, search_paths: Sequence[Path] | None = None) -> str:
    """The complete ``ros2msg`` definition of a message type.

    Parameters
    ----------
    type_name : str
        ``pkg/msg/Name`` or ``pkg/Name``, e.g. ``probe_msgs/msg/ManipulationPlan``.
    search_paths : sequence of Path, optional
        Install prefixes; default :func:`definition_search_paths`.

    Returns
    -------
    str
        The ``.msg`` text of ``type_name``, then every nested type exactly once, each
        preceded by ``"=" * 80`` and ``MSG: pkg/Name`` lines. Ends with a newline.

    Raises
    ------
    MessageDefinitionError
        If the type or any nested type has no installed definition; the message names the
        missing type and which type needs it.
    """
    prefixes = definition_search_paths() if search_paths is None else tuple(search_paths)
    return _definition_cached(type_name, tuple(Path(p) for p in prefixes))


def split_definition(definition: str) -> dict[str, str]:
    """Split a complete definition back into ``{"pkg/Name": msg_text}`` (top level first).

    The top-level text is returned under the key ``""`` since the text does not name it.
    """
    sections = re.split(rf"^{SEPARATOR}\n", definition, flags=re.MULTILINE)
    result = {"": sections[0]}
    for section in sections[1:]:
        header, _, body = section.partition("\n")
        if not header.startswith("MSG: "):
            raise MessageDefinitionError(f"section without a 'MSG: ' line: {header!r}")
        result[header[len("MSG: ") :].strip()] = body
    return result


def starts_with_header(type_name: str, search_paths: Sequence[Path] | None = None) -> bool:
    """True when the first field of ``type_name`` is a ``std_msgs/Header``.

    Then the header stamp sits at a fixed offset of the CDR bytes (see
    :func:`header_stamp_ns`), which lets the recorder take ``publish_time`` from it without
    deserialising.
    """
    text = find_msg_file(type_name, search_paths).read_text(encoding="utf-8")
    for line in text.splitlines():
        tokens = line.split("#", 1)[0].split()
        if len(tokens) < 2 or "=" in line.split("#", 1)[0]:
            continue  # comment, blank line or constant
        return tokens[0] in ("std_msgs/Header", "std_msgs/msg/Header")
    return False


def header_stamp_ns(cdr: bytes) -> int | None:
    """The header stamp [ns] of a CDR message whose first field is a ``std_msgs/Header``.

    Parameters
    ----------
    cdr : bytes
        Serialised message: a 4-byte encapsulation header, then ``int32 sec``,
        ``uint32 nanosec`` of ``header.stamp``.

    Returns
    -------
    int or None
        ``sec * 1e9 + nanosec``; None when the bytes are too short or the stamp is zero or
        negative (unset, so not a useful publish time).
    """
    if len(cdr) < 12:
        return None
    # Encapsulation byte 1: 0x01 = CDR little-endian, 0x00 = big-endian (XCDR1/2 alike).
    endian = "<" if cdr[1] & 0x01 else ">"
    sec, nanosec = struct.unpack_from(f"{endian}iI", cdr, 4)
    stamp = sec * 1_000_000_000 + nanosec
    return stamp if stamp > 0 else None
