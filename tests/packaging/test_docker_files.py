"""Static checks of the container files (docker/, the root .dockerignore, docs/security.md).

No Docker engine runs on the development or CI machines, so the image is never built here.
These checks catch what can be caught without one: the base image, the paths the
Dockerfile copies (and that the .dockerignore lets through), the console scripts compose
runs, the compose structure (services, recordings volume, one ROS domain, one network), the
pip pins against requirements.txt / constraints.txt, the third-party imports of the
packages against what the image installs, the entry point's behaviour (run in a sandbox
with bash), and the SROS2 policy of docs/security.md against the nodes' names and topics.
"""

from __future__ import annotations

import ast
import importlib.metadata
import os
import re
import shlex
import subprocess
import sys
import textwrap
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path, PurePosixPath

import pytest
import yaml

REPO_ROOT = Path(__file__).resolve().parents[2]
DOCKER_DIR = REPO_ROOT / "docker"
DOCKERFILE = DOCKER_DIR / "Dockerfile"
COMPOSE = DOCKER_DIR / "compose.yaml"
DOCKERIGNORE = REPO_ROOT / ".dockerignore"
WS_SRC = REPO_ROOT / "ros2_ws" / "src"
SECURITY_MD = REPO_ROOT / "docs" / "security.md"

CELL_SERVICES = ("planner", "driver", "vision", "executive", "recorder")

#: requirements.txt entries the image does not pip-install, and why.
NOT_IN_IMAGE = {
    # Ubuntu's python3-numpy (1.26): the ROS debs' message bindings are built against it.
    "numpy",
    # Build, test and lint tools of the venv (the base image has colcon and catkin_pkg).
    "colcon-common-extensions",
    "catkin-pkg",
    "pytest",
    "pytest-timeout",
    "rosbags",  # an independent rosbag2 reader the tests check recordings with
    "ruff",
    "setuptools",
    "wheel",
}

#: ROS Python modules the packages may import: all are in ros-jazzy-ros-base (ros_core's
#: rclpy, common_interfaces, ament_index, ros2cli; ros_base's rosbag2). A ROS import not
#: listed here needs an apt install in the Dockerfile, or a check that ros-base has it.
ROS_BASE_MODULES = {
    "rclpy",
    "std_msgs",
    "geometry_msgs",
    "sensor_msgs",
    "visualization_msgs",  # common_interfaces, part of ros_core (REP 2001)
    "builtin_interfaces",
    "rcl_interfaces",
    "rosgraph_msgs",  # /clock; rcl_interfaces' repository, part of ros_core
    "lifecycle_msgs",  # the managed driver; rcl_interfaces' repository (rclpy needs it)
    "diagnostic_msgs",  # /diagnostics; common_interfaces
    "trajectory_msgs",  # the joint-trajectory bridge; common_interfaces
    "ament_index_python",
    "rosidl_runtime_py",
    "rosbag2_py",
}


# ---------------------------------------------------------------------------------------
# Parsing helpers


@dataclass(frozen=True)
class Instruction:
    """One Dockerfile instruction: keyword (upper case), arguments, heredoc body or None."""

    keyword: str
    args: str
    body: str | None
    line: int


_HEREDOC = re.compile(r"<<-?(['\"]?)([A-Za-z_][A-Za-z0-9_]*)\1")


def parse_dockerfile(text: str) -> list[Instruction]:
    """Split a Dockerfile into instructions (continuations joined, comments dropped)."""
    lines = text.splitlines()
    out: list[Instruction] = []
    i = 0
    while i < len(lines):
        raw = lines[i]
        i += 1
        if not raw.strip() or raw.lstrip().startswith("#"):
            continue
        start = i
        parts = [raw]
        while parts[-1].rstrip().endswith("\\") and i < len(lines):
            parts[-1] = parts[-1].rstrip()[:-1]
            nxt = lines[i]
            i += 1
            if nxt.lstrip().startswith("#"):  # comment lines inside a continuation
                parts.append("\\")
                continue
            parts.append(nxt)
        joined = " ".join(p.strip() for p in parts if p.strip() != "\\")
        keyword, _, args = joined.partition(" ")
        body = None
        heredoc = _HEREDOC.search(args)
        if heredoc:
            delim = heredoc.group(2)
            body_lines = []
            while i < len(lines) and lines[i] != delim:
                body_lines.append(lines[i])
                i += 1
            assert i < len(lines), f"Dockerfile:{start}: heredoc {delim} is not closed"
            i += 1
            body = "\n".join(body_lines) + "\n"
        out.append(Instruction(keyword.upper(), args.strip(), body, start))
    return out


def _normalize(name: str) -> str:
    """PEP 503 name normalisation."""
    return re.sub(r"[-_.]+", "-", name).lower()


def parse_pins(path: Path) -> dict[str, str]:
    """``name==version`` lines of a requirements file → {normalised name: version}.

    ``-r FILE`` includes are followed (relative to the including file).
    """
    pins = {}
    for line in path.read_text().splitlines():
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        include = re.fullmatch(r"(?:-r|--requirement)\s*=?\s*(\S+)", line)
        if include:
            pins.update(parse_pins(path.parent / include.group(1)))
            continue
        m = re.fullmatch(r"([A-Za-z0-9][A-Za-z0-9._-]*)(\[[^\]]*\])?==([^\s;]+)", line)
        assert m, f"{path.name}: not an exact pin: {line!r}"
        pins[_normalize(m.group(1))] = m.group(3)
    return pins


def dockerfile_pip_installs(instructions: list[Instruction]) -> dict[str, str]:
    """Requirements of every ``pip install`` in RUN instructions → {name: version}.

    Every requirement must be an exact ``name==version`` pin.
    """
    options_with_value = {"-c", "--constraint", "-r", "--requirement", "-i", "--index-url"}
    pins: dict[str, str] = {}
    for ins in instructions:
        if ins.keyword != "RUN":
            continue
        for command in ins.args.split("&&"):
            tokens = shlex.split(command)
            if "pip" not in tokens or "install" not in tokens:
                continue
            k = tokens.index("install") + 1
            while k < len(tokens):
                tok = tokens[k]
                k += 1
                if tok.startswith("-"):
                    if tok in options_with_value:
                        k += 1
                    continue
                m = re.fullmatch(r"([A-Za-z0-9][A-Za-z0-9._-]*)(\[[^\]]*\])?==([^\s;]+)", tok)
                assert m, f"Dockerfile:{ins.line}: pip requirement {tok!r} is not pinned (==)"
                pins[_normalize(m.group(1))] = m.group(3)
    return pins


def console_scripts() -> dict[str, set[str]]:
    """Console scripts of every setup.py under ros2_ws/src: {package name: {script}}."""
    out: dict[str, set[str]] = {}
    for setup_py in sorted(WS_SRC.glob("*/setup.py")):
        tree = ast.parse(setup_py.read_text())
        consts = {
            t.id: n.value.value
            for n in tree.body
            if isinstance(n, ast.Assign) and isinstance(n.value, ast.Constant)
            for t in n.targets
            if isinstance(t, ast.Name)
        }
        for node in ast.walk(tree):
            if not (isinstance(node, ast.Call) and getattr(node.func, "id", "") == "setup"):
                continue
            kw = {k.arg: k.value for k in node.keywords}
            name_node = kw["name"]
            name = (
                name_node.value
                if isinstance(name_node, ast.Constant)
                else consts[name_node.id]  # name=package_name
            )
            scripts = set()
            if "entry_points" in kw:
                entry_points = ast.literal_eval(kw["entry_points"])
                for spec in entry_points.get("console_scripts", []):
                    scripts.add(spec.split("=", 1)[0].strip())
            out[name] = scripts
    assert out, "no setup.py found under ros2_ws/src"
    return out


def command_argvs(service: dict) -> list[list[str]]:
    """The command of a compose service as argv lists (``bash -c`` scripts split too)."""
    cmd = service.get("command")
    if cmd is None:
        return []
    argv = shlex.split(cmd) if isinstance(cmd, str) else [str(a) for a in cmd]
    argvs = [argv]
    if len(argv) >= 3 and argv[0] in ("bash", "sh") and argv[1] == "-c":
        # $$ is compose's escape for a literal $.
        script = argv[2].replace("$$", "$")
        argvs.append(shlex.split(script))
    return argvs


def ros2_runs(argv: list[str]) -> list[tuple[str, str, list[str]]]:
    """Every ``ros2 run PKG EXE ARGS...`` in an argv: (PKG, EXE, ARGS)."""
    out = []
    for k in range(len(argv) - 3):
        if argv[k] == "ros2" and argv[k + 1] == "run":
            out.append((argv[k + 2], argv[k + 3], argv[k + 4 :]))
    return out


def dockerignore_included(path: str, patterns: list[str]) -> bool:
    """Whether Docker sends ``path`` (relative, POSIX) given .dockerignore ``patterns``.

    Docker's rules: the last matching pattern wins, ``!`` re-includes, a pattern matching a
    parent directory matches everything below it, ``**`` matches any number of directories.
    """

    def regex(pattern: str) -> re.Pattern:
        out = ""
        k = 0
        while k < len(pattern):
            if pattern.startswith("**/", k):
                out += "(?:.*/)?"
                k += 3
            elif pattern.startswith("**", k):
                out += ".*"
                k += 2
            elif pattern[k] == "*":
                out += "[^/]*"
                k += 1
            elif pattern[k] == "?":
                out += "[^/]"
                k += 1
            else:
                out += re.escape(pattern[k])
                k += 1
        return re.compile(out)

    parts = PurePosixPath(path).parts
    candidates = ["/".join(parts[: n + 1]) for n in range(len(parts))]
    included = True
    for raw in patterns:
        negate = raw.startswith("!")
        pat = os.path.normpath(raw[1:] if negate else raw).lstrip("/")
        rx = regex(pat)
        if any(rx.fullmatch(c) for c in candidates):
            included = negate
    return included


def dockerignore_patterns() -> list[str]:
    lines = [ln.strip() for ln in DOCKERIGNORE.read_text().splitlines()]
    return [ln for ln in lines if ln and not ln.startswith("#")]


# ---------------------------------------------------------------------------------------
# Fixtures


@pytest.fixture(scope="module")
def instructions() -> list[Instruction]:
    return parse_dockerfile(DOCKERFILE.read_text())


@pytest.fixture(scope="module")
def compose() -> dict:
    data = yaml.safe_load(COMPOSE.read_text())
    assert isinstance(data, dict) and isinstance(data.get("services"), dict)
    return data


def _entrypoint(instructions: list[Instruction]) -> tuple[str, str]:
    """(path, script) of the ENTRYPOINT, whose script the Dockerfile writes as a heredoc."""
    entry = [i for i in instructions if i.keyword == "ENTRYPOINT"]
    assert len(entry) == 1, "exactly one ENTRYPOINT expected"
    path = yaml.safe_load(entry[0].args)[0]
    writers = [
        i for i in instructions if i.keyword == "COPY" and i.body and i.args.split()[-1] == path
    ]
    assert writers, f"the ENTRYPOINT {path} is not written by a COPY heredoc"
    return path, writers[0].body


# ---------------------------------------------------------------------------------------
# The Dockerfile


def test_from_is_the_official_ros_jazzy_image(instructions):
    froms = [i for i in instructions if i.keyword == "FROM"]
    assert froms, "no FROM"
    for ins in froms:
        image = next(t for t in ins.args.split() if not t.startswith("--"))
        assert re.fullmatch(r"ros:jazzy(-[a-z-]+)?", image), (
            f"Dockerfile:{ins.line}: FROM {image}: expected the official ros:jazzy image"
        )
    assert froms[-1].args.split()[-1] == "ros:jazzy-ros-base"


def test_copied_paths_exist_and_pass_the_dockerignore(instructions, compose):
    # The build context is the repository root (compose's build.context, relative to it).
    for name in CELL_SERVICES:
        build = compose["services"][name]["build"]
        context = (COMPOSE.parent / build["context"]).resolve()
        assert context == REPO_ROOT, f"{name}: build context {context} is not the repo root"
        assert (context / build["dockerfile"]).resolve() == DOCKERFILE
    patterns = dockerignore_patterns()
    copies = [i for i in instructions if i.keyword in ("COPY", "ADD") and i.body is None]
    assert copies, "the Dockerfile copies nothing from the context"
    for ins in copies:
        tokens = [t for t in shlex.split(ins.args) if not t.startswith("--")]
        assert not any(t.startswith("--from") for t in shlex.split(ins.args))
        for src in tokens[:-1]:
            assert (REPO_ROOT / src).exists(), f"Dockerfile:{ins.line}: COPY {src}: no such path"
            assert dockerignore_included(src, patterns), (
                f"Dockerfile:{ins.line}: COPY {src} is excluded by .dockerignore"
            )
    assert any("ros2_ws/src" in shlex.split(i.args) for i in copies)


def test_dockerignore_sends_only_the_sources():
    patterns = dockerignore_patterns()
    sent = [
        "ros2_ws/src/probe_planner/setup.py",
        "ros2_ws/src/probe_msgs_py/msg",
        "ros2_ws/src/probe_planner/probe_planner/objects/bracket.ply",
    ]
    kept_out = [
        ".venv/bin/python",
        ".git/HEAD",
        "tests/conftest.py",
        "out/demo/run.mcap",
        "ros2_ws/build/probe_msgs/Makefile",
        "ros2_ws/src/probe_planner/probe_planner.egg-info/PKG-INFO",
        "ros2_ws/src/probe_planner/probe_planner/__pycache__/node.cpython-311.pyc",
    ]
    for path in sent:
        assert dockerignore_included(path, patterns), f"{path} would not be sent"
    for path in kept_out:
        assert not dockerignore_included(path, patterns), f"{path} would be sent"


def test_pip_pins_equal_requirements(instructions):
    installed = dockerfile_pip_installs(instructions)
    requirements = parse_pins(REPO_ROOT / "requirements.txt")
    constraints = parse_pins(REPO_ROOT / "constraints.txt")
    assert installed, "no pip install in the Dockerfile"
    for name, version in installed.items():
        assert not name.startswith("ros-"), f"{name}: the base image provides ROS, not pip"
        assert name not in NOT_IN_IMAGE, f"{name} must not be pip-installed in the image"
        expected = requirements.get(name, constraints.get(name))
        assert expected is not None, f"{name} is in neither requirements.txt nor constraints.txt"
        assert version == expected, f"{name}=={version} in the Dockerfile, {expected} pinned"
    runtime = {n for n in requirements if not n.startswith("ros-") and n not in NOT_IN_IMAGE}
    missing = runtime - set(installed)
    assert not missing, f"requirements.txt packages not installed in the image: {missing}"


def test_numpy_stays_ubuntus(instructions):
    """numpy is not pip-installed, and pip is constrained to the system's version."""
    runs = " ".join(i.args for i in instructions if i.keyword == "RUN")
    assert "numpy" not in dockerfile_pip_installs(instructions)
    assert re.search(r"import numpy.*numpy==", runs), "no constraint pinning the system numpy"
    assert "--system-site-packages" in runs, "the venv must see ROS and Ubuntu's numpy"


def test_third_party_imports_are_installed_in_the_image(instructions):
    installed = set(dockerfile_pip_installs(instructions))
    first_party = {init.parent.name for init in WS_SRC.glob("*/*/__init__.py")}
    first_party |= {ET.parse(x).getroot().findtext("name") for x in WS_SRC.glob("*/package.xml")}
    modules: dict[str, str] = {}
    for path in sorted(WS_SRC.rglob("*.py")):
        if path.name == "setup.py":  # build time: the base image's setuptools runs it
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and not node.level:
                names = [node.module or ""]
            else:
                continue
            for name in names:
                top = name.split(".")[0]
                modules.setdefault(top, f"{path.relative_to(REPO_ROOT)}:{node.lineno}")
    assert "rclpy" in modules and "trimesh" in modules  # the scan sees the packages
    dists = importlib.metadata.packages_distributions()
    problems = []
    for top, where in sorted(modules.items()):
        if top in sys.stdlib_module_names or top in first_party or top in ROS_BASE_MODULES:
            continue
        provided = {_normalize(d) for d in dists.get(top, [])}
        if not provided:
            problems.append(f"{top} ({where}): no installed distribution provides it")
        elif any(d.startswith("ros-") for d in provided):
            problems.append(f"{top} ({where}): ROS module not known to be in ros-base")
        elif not provided & (installed | {"numpy"}):
            problems.append(f"{top} ({where}): {sorted(provided)} not pip-installed in the image")
    assert not problems, "\n".join(problems)


def test_workspace_build_user_and_volumes(instructions):
    runs = [i.args for i in instructions if i.keyword == "RUN"]
    colcon = [r for r in runs if "colcon build" in r]
    assert len(colcon) == 1, "one colcon build expected"
    assert "--symlink-install" not in colcon[0]
    assert "source /opt/ros/jazzy/setup.bash" in colcon[0]
    # The sources are copied to <ws>/src and the entry point sources <ws>/install.
    copy = next(i for i in instructions if i.keyword == "COPY" and "ros2_ws/src" in i.args)
    ws = PurePosixPath(shlex.split(copy.args)[-1]).parent
    _, script = _entrypoint(instructions)
    assert "source /opt/ros/jazzy/setup.bash" in script
    assert f"source {ws}/install/setup.bash" in script
    assert script.rstrip().endswith('exec "$@"')
    users = [i.args.split(":")[0] for i in instructions if i.keyword == "USER"]
    assert users and users[-1] not in ("root", "0"), "the image must run as a non-root user"
    volumes = [v for i in instructions if i.keyword == "VOLUME" for v in yaml.safe_load(i.args)]
    env = " ".join(i.args for i in instructions if i.keyword == "ENV")
    cache = re.search(r"PROBE_PLANNER_CACHE=(\S+)", env)
    assert cache and cache.group(1) in volumes, "the graph cache must be a volume"
    assert any("recordings" in v for v in volumes)
    cmd = yaml.safe_load(next(i.args for i in instructions if i.keyword == "CMD"))
    scripts = console_scripts()
    for pkg, exe, _ in ros2_runs(cmd):
        assert exe in scripts.get(pkg, set()), f"CMD runs {pkg} {exe}: no such console script"


def test_ros2_run_executables_are_where_the_entrypoint_looks():
    """The entry point execs install/<pkg>/lib/<pkg>/<exe>: setup.cfg must install there."""
    for pkg in console_scripts():
        setup_cfg = (WS_SRC / pkg / "setup.cfg").read_text()
        assert f"install_scripts=$base/lib/{pkg}" in setup_cfg.replace(" ", ""), pkg


def test_entrypoint_execs_our_executables_directly(instructions, tmp_path):
    """Run the entry point in a sandbox: ros2 run of our package becomes an exec of the file."""
    _, script = _entrypoint(instructions)
    ws = tmp_path / "ws"
    ros = tmp_path / "opt" / "ros" / "jazzy"
    exe_dir = ws / "install" / "probe_cell" / "lib" / "probe_cell"
    exe_dir.mkdir(parents=True)
    (ws / "install" / "probe_msgs" / "lib").mkdir(parents=True)
    ros.mkdir(parents=True)
    (ros / "setup.bash").write_text('echo "ros-setup-args:$#:$*" >&2\n')
    (ws / "install" / "setup.bash").write_text('echo "ws-setup-args:$#:$*" >&2\n')
    exe = exe_dir / "probe-recorder"
    exe.write_text('#!/bin/bash\necho "pid=$$"\nprintf "arg=%s\\n" "$@"\n')
    exe.chmod(0o755)
    sandboxed = script.replace("/opt/ros/jazzy/", f"{ros}/").replace("/ws/", f"{ws}/")
    entry = tmp_path / "probe-entrypoint"
    entry.write_text(sandboxed)
    entry.chmod(0o755)

    proc = subprocess.Popen(
        [str(entry), "ros2", "run", "probe_cell", "probe-recorder", "--output", "a b.mcap"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    out, err = proc.communicate(timeout=20)
    assert proc.returncode == 0, err
    lines = out.splitlines()
    assert lines[0] == f"pid={proc.pid}", "the executable must replace the entry point (exec)"
    assert lines[1:] == ["arg=--output", "arg=a b.mcap"]
    # The setup scripts get "--", not the command's arguments.
    assert "ros-setup-args:1:--" in err and "ws-setup-args:1:--" in err

    # Console scripts are on PATH; other commands run unchanged.
    out = subprocess.run(
        [str(entry), "bash", "-c", 'command -v probe-recorder; echo "$1"', "_", "x y"],
        capture_output=True,
        text=True,
        timeout=20,
        check=True,
    ).stdout.splitlines()
    assert out == [str(exe), "x y"]
    # ros2 run of a package that is not ours is left to ros2 (missing here: exit 127).
    res = subprocess.run(
        [str(entry), "ros2", "run", "demo_nodes_cpp", "talker"],
        capture_output=True,
        timeout=20,
        env={**os.environ, "PATH": "/usr/bin:/bin"},
    )
    assert res.returncode == 127


# ---------------------------------------------------------------------------------------
# compose.yaml


def test_compose_console_scripts_exist(compose):
    scripts = console_scripts()
    every_script = set().union(*scripts.values())
    seen_runs = {}
    for name, service in compose["services"].items():
        for argv in command_argvs(service):
            for pkg, exe, _ in ros2_runs(argv):
                assert pkg in scripts, f"{name}: ros2 run {pkg}: no such package in ros2_ws/src"
                assert exe in scripts[pkg], f"{name}: {pkg} has no console script {exe}"
                seen_runs[name] = (pkg, exe)
            for tok in argv:
                if re.fullmatch(r"probe-[a-z-]+", tok) and tok != "probe-entrypoint":
                    assert tok in every_script, f"{name}: {tok} is no console script"
    assert seen_runs.get("planner") == ("probe_planner", "probe-planner")
    assert seen_runs.get("driver") == ("probe_driver_sim", "probe-driver-sim")
    assert seen_runs.get("recorder") == ("probe_cell", "probe-recorder")


def test_documented_ros2_runs_exist():
    scripts = console_scripts()
    text = "".join(p.read_text() for p in (DOCKER_DIR / "README.md", COMPOSE, SECURITY_MD))
    runs = re.findall(r"ros2 run ([a-z_]+) ([a-z_-]+)", text)
    assert len(runs) >= 5
    for pkg, exe in runs:
        assert exe in scripts.get(pkg, set()), f"documented `ros2 run {pkg} {exe}` does not exist"


def _mounts(service: dict) -> dict[str, str]:
    """Named-volume or bind mounts of a service: {target: source}."""
    out = {}
    for vol in service.get("volumes", []):
        if isinstance(vol, str):
            source, target = vol.split(":")[:2]
        else:
            source, target = vol.get("source", ""), vol["target"]
        out[target] = source
    return out


def test_compose_services_share_recordings_domain_and_network(compose):
    services = compose["services"]
    for name in CELL_SERVICES:
        assert name in services, f"service {name} missing"
    named_volumes = set(compose.get("volumes") or {})
    networks = set(compose.get("networks") or {})

    # The recorder writes into a named volume: the --output file lies in its mount.
    recorder = services["recorder"]
    outputs = [
        args[args.index("--output") + 1]
        for argv in command_argvs(recorder)
        for pkg, exe, args in ros2_runs(argv)
        if "--output" in args
    ]
    assert outputs, "the recorder has no --output"
    mounts = _mounts(recorder)
    target = str(PurePosixPath(outputs[-1]).parent)
    assert target in mounts, f"recorder --output {outputs[-1]}: {target} is not mounted"
    assert mounts[target] in named_volumes, "recordings must be on a named volume"
    recordings = mounts[target]
    sharing = [n for n, s in services.items() if recordings in _mounts(s).values()]
    assert "recorder" in sharing and len(sharing) >= 2, (
        f"volume {recordings} should be shared with the tools that read it: {sharing}"
    )

    # The planner's graph cache on a named volume, where PROBE_PLANNER_CACHE points.
    planner = services["planner"]
    cache = planner["environment"]["PROBE_PLANNER_CACHE"]
    assert _mounts(planner).get(cache) in named_volumes

    # One ROS domain, one discovery range, one network for the cell; nothing published.
    def env(name: str, key: str) -> str:
        return str(services[name].get("environment", {}).get(key))

    for key in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE", "FASTDDS_BUILTIN_TRANSPORTS"):
        values = {env(n, key) for n in services}
        assert len(values) == 1 and "None" not in values, f"{key} differs: {values}"
    assert env("planner", "ROS_AUTOMATIC_DISCOVERY_RANGE") == "SUBNET"
    for name, service in services.items():
        assert set(service["networks"]) <= networks and service["networks"], name
        assert "ports" not in service and "network_mode" not in service, name
        assert service.get("init") is True, f"{name}: init: true passes signals on"
    nets = {tuple(s["networks"]) for s in services.values()}
    assert len(nets) == 1, f"services on different networks: {nets}"


# ---------------------------------------------------------------------------------------
# Documentation


def test_docker_readme_says_it_is_not_built_by_ci():
    text = (DOCKER_DIR / "README.md").read_text()
    assert re.search(r"not built by CI", text, re.IGNORECASE)
    assert re.search(r"not built by CI", DOCKERFILE.read_text(), re.IGNORECASE)
    assert re.search(r"not built or run by CI", COMPOSE.read_text(), re.IGNORECASE)


POLICY_XML = DOCKER_DIR / "sros2" / "cell-policy.xml"
COMPOSE_SROS2 = DOCKER_DIR / "compose.sros2.yaml"


def _policy() -> ET.Element:
    return ET.fromstring(POLICY_XML.read_bytes())


def test_security_doc_shows_the_shipped_policy_and_compose_override():
    text = SECURITY_MD.read_text()
    blocks = [b for b in re.findall(r"```xml\n(.*?)```", text, re.S) if "<policy" in b]
    assert blocks == [POLICY_XML.read_text()], "docs/security.md and cell-policy.xml differ"
    yaml_blocks = [
        textwrap.dedent(b) + "\n" for b in re.findall(r"\n   ```yaml\n(.*?)\n   ```", text, re.S)
    ]
    assert COMPOSE_SROS2.read_text() in yaml_blocks, (
        "docs/security.md and compose.sros2.yaml differ"
    )
    override = yaml.safe_load(COMPOSE_SROS2.read_text())
    base = yaml.safe_load(COMPOSE.read_text())
    assert set(override["services"]) <= set(base["services"])
    for service in override["services"].values():
        assert service["environment"]["ROS_SECURITY_STRATEGY"] == "Enforce"


def _allowed(enclave: ET.Element, kind: str, permission: str) -> set[str]:
    return {
        el.text.strip()
        for group in enclave.iter(kind + "s")
        if group.get(permission) == "ALLOW"
        for el in group.iter(kind)
    }


#: The cell's interface names (topics, services, actions): one module, read without ROS.
INTERFACES = WS_SRC / "probe_common" / "probe_common" / "ros" / "interfaces.py"


def _interface_names() -> dict[str, str]:
    """{constant: name} of the string constants of ``probe_common.ros.interfaces``."""
    out = {}
    for node in ast.parse(INTERFACES.read_text()).body:
        if isinstance(node, ast.Assign) and isinstance(node.value, ast.Constant):
            if isinstance(node.value.value, str):
                out.update({t.id: node.value.value for t in node.targets})
    return out


def _name_value(node: ast.AST) -> str | None:
    """The interface name an argument gives: a literal, an interfaces constant or
    ``absolute(CONSTANT)``; None for anything else."""
    if isinstance(node, ast.Call) and getattr(node.func, "id", "") == "absolute" and node.args:
        node = node.args[0]
    if isinstance(node, ast.Constant) and isinstance(node.value, str):
        return node.value
    if isinstance(node, ast.Name):
        return _interface_names().get(node.id)
    return None


def _string_calls(path: Path, func: str, arg: int) -> set[str]:
    """Names (literal or from the interfaces module) of argument ``arg`` of calls to ``func``."""
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Call):
            name = node.func.attr if isinstance(node.func, ast.Attribute) else ""
            name = name or getattr(node.func, "id", "")
            if name == func and len(node.args) > arg:
                value = _name_value(node.args[arg])
                if value is not None:
                    # An absolute name ("/clock": one per graph) is the policy's topic too.
                    out.add(value.lstrip("/"))
    return out


def test_security_policy_matches_the_nodes():
    policy = _policy()
    assert policy.tag == "policy" and policy.get("version") == "0.2.0"
    enclaves = {e.get("path"): e for e in policy.iter("enclave")}
    assert set(enclaves) == {
        "/probe_planner",
        "/probe_driver_sim",
        "/probe_recorder",
        "/probe_scene",
        "/probe_executive",
        "/probe_vision_sim",
        "/probe_operator",
    }

    # Only the planner and the executive may publish /execute (docs/security.md, the rule).
    publishers = [p for p, e in enclaves.items() if "execute" in _allowed(e, "topic", "publish")]
    assert sorted(publishers) == ["/probe_executive", "/probe_planner"]

    planner_py = WS_SRC / "probe_planner" / "probe_planner" / "node.py"
    driver_py = WS_SRC / "probe_driver_sim" / "probe_driver_sim" / "node.py"
    recorder_py = WS_SRC / "probe_cell" / "probe_cell" / "recorder.py"
    scene_py = WS_SRC / "probe_cell" / "probe_cell" / "scene_node.py"
    executive_py = WS_SRC / "probe_executive" / "probe_executive" / "node.py"
    vision_py = WS_SRC / "probe_driver_sim" / "probe_driver_sim" / "vision_node.py"

    # Profile node names are the nodes' real names.
    def node_names(path: Path) -> set[str]:
        names = _string_calls(path, "create_node", 0)
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.FunctionDef) and node.name == "__init__":
                args = node.args.args[-len(node.args.defaults) :] if node.args.defaults else []
                for a, d in zip(args, node.args.defaults, strict=True):
                    if a.arg == "node_name" and isinstance(d, ast.Constant):
                        names.add(d.value)
        return names

    for enclave, path in (
        ("/probe_planner", planner_py),
        ("/probe_driver_sim", driver_py),
        ("/probe_recorder", recorder_py),
        ("/probe_scene", scene_py),
        ("/probe_executive", executive_py),
        ("/probe_vision_sim", vision_py),
    ):
        profiles = {p.get("node") for p in enclaves[enclave].iter("profile")}
        assert profiles <= node_names(path), f"{enclave}: {profiles} vs {node_names(path)}"

    # What the code creates is allowed.
    planner, driver, recorder = (
        enclaves[e] for e in ("/probe_planner", "/probe_driver_sim", "/probe_recorder")
    )
    # The names are read (a test that compared empty sets could not fail).
    assert _string_calls(planner_py, "create_publisher", 1) == {"execute"}
    assert _string_calls(planner_py, "create_service", 1) == {"plan"}
    assert {"execute", "cancel"} <= _string_calls(driver_py, "create_subscription", 1)
    assert {"tip_poses", "clock"} <= _string_calls(driver_py, "create_publisher", 1)
    assert _string_calls(planner_py, "create_publisher", 1) <= _allowed(planner, "topic", "publish")
    assert _string_calls(planner_py, "create_service", 1) <= _allowed(planner, "service", "reply")
    assert _string_calls(driver_py, "create_publisher", 1) <= _allowed(driver, "topic", "publish")
    assert _string_calls(driver_py, "create_subscription", 1) <= _allowed(
        driver, "topic", "subscribe"
    )
    cell_topics = next(
        {_name_value(k) for k in n.value.keys}
        for n in ast.walk(ast.parse(recorder_py.read_text()))
        if isinstance(n, ast.AnnAssign) and getattr(n.target, "id", "") == "CELL_TOPICS"
    )
    assert None not in cell_topics and len(cell_topics) == 8
    assert {t.lstrip("/") for t in cell_topics} <= _allowed(recorder, "topic", "subscribe")
    scene = enclaves["/probe_scene"]
    assert _string_calls(scene_py, "create_publisher", 1) <= _allowed(scene, "topic", "publish")
    assert _string_calls(scene_py, "create_subscription", 1) <= _allowed(
        scene, "topic", "subscribe"
    )
    # Only the scene node publishes /scene.
    scene_publishers = [
        p for p, e in enclaves.items() if "scene" in _allowed(e, "topic", "publish")
    ]
    assert scene_publishers == ["/probe_scene"]
    # The executive serves /reorient, calls /plan, and its topics are allowed; the camera too.
    executive, vision = enclaves["/probe_executive"], enclaves["/probe_vision_sim"]
    for path, enclave in ((executive_py, executive), (vision_py, vision)):
        assert _string_calls(path, "create_publisher", 1) <= _allowed(enclave, "topic", "publish")
        assert _string_calls(path, "create_subscription", 1) <= _allowed(
            enclave, "topic", "subscribe"
        )
    assert _string_calls(executive_py, "create_client", 1) <= _allowed(
        executive, "service", "request"
    )
    assert "reorient" in _allowed(executive, "action", "execute")
    assert "reorient" in _allowed(enclaves["/probe_operator"], "action", "call")
    # The recorder only listens (and reports its own health, as every node does).
    assert _allowed(recorder, "topic", "publish") <= {"rosout", "parameter_events", "diagnostics"}
    for enclave in ("/probe_planner", "/probe_driver_sim", "/probe_executive", "/probe_vision_sim"):
        assert "diagnostics" in _allowed(enclaves[enclave], "topic", "publish"), enclave
    # The operator calls /plan and may cancel; the planner serves /plan.
    assert "plan" in _allowed(enclaves["/probe_operator"], "service", "request")
    assert "cancel" in _allowed(enclaves["/probe_operator"], "topic", "publish")
