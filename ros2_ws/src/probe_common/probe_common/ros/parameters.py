"""Node parameters that are either read-only or applied live: one place for every node (ROS).

A parameter a node reads once at start-up is declared **read-only** (the descriptor's
``read_only``): ``ros2 param set`` is refused with rclpy's reason instead of answering
"successful" and being ignored. A parameter the node can honour while it runs is declared
**live**: an on-set callback hands every change to the node's ``apply`` function, which
checks the new values and applies them before the set is reported successful (a
``ValueError`` refuses the whole set with its message). rclpy's own ``use_sim_time`` is
applied live by rclpy; a node that reads it only at start-up names it in ``fixed``, and
changes of it are refused with a reason.

Every declared parameter has a value, so ``ros2 param dump`` (list + get) is complete: an
empty array default is declared with its type (:attr:`ParameterSpec.array_type`) and then
given its empty value (rclpy infers no type from ``[]``).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass

from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter

__all__ = ["ParameterSpec", "declare_parameters", "describe_mode"]


@dataclass(frozen=True)
class ParameterSpec:
    """One parameter of a node.

    Attributes
    ----------
    name : str
    default : object
        Value when no override is given (its type is the parameter's type).
    description : str
        Meaning, with the unit in brackets.
    live : bool
        True: applied while the node runs (through the ``apply`` function of
        :func:`declare_parameters`); False: read once at start-up, declared read-only.
    array_type : rclpy.parameter.Parameter.Type, optional
        The type of an array parameter whose default may be empty (``[]`` has none).
    """

    name: str
    default: object
    description: str
    live: bool = False
    array_type: Parameter.Type | None = None


def describe_mode(spec: ParameterSpec) -> str:
    """``"live"`` or ``"read-only"`` (for tables and logs)."""
    return "live" if spec.live else "read-only"


def declare_parameters(
    node: Node,
    specs: Iterable[ParameterSpec],
    *,
    apply: Callable[[Mapping[str, object]], None] | None = None,
    fixed: Iterable[str] = (),
) -> dict[str, object]:
    """Declare ``specs`` on ``node`` and return their values (overrides applied).

    Parameters
    ----------
    node : rclpy.node.Node
    specs : iterable of ParameterSpec
    apply : callable, optional
        Called with ``{name: new value}`` of the live parameters of each accepted
        ``set_parameters`` request; raises ``ValueError`` to refuse it (its message is the
        reason the client sees). Required when a spec is live.
    fixed : iterable of str
        Parameters declared elsewhere (rclpy's ``use_sim_time``) that this node reads only
        at start-up: a change is refused with a reason.

    Returns
    -------
    dict
        name → value, in the order of ``specs``.
    """
    specs = list(specs)
    live = {s.name for s in specs if s.live}
    if live and apply is None:
        raise ValueError(f"live parameters {sorted(live)} need an apply function")
    values: dict[str, object] = {}
    for spec in specs:
        values[spec.name] = _declare(node, spec)
    fixed = set(fixed)

    def on_set(params: list[Parameter]) -> SetParametersResult:
        refused = sorted(p.name for p in params if p.name in fixed)
        if refused:
            return SetParametersResult(
                successful=False,
                reason=f"{', '.join(refused)}: read at start-up only (restart the node)",
            )
        changes = {p.name: p.value for p in params if p.name in live}
        if changes:
            try:
                apply(changes)
            except ValueError as exc:
                return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    # After the declarations: rclpy calls on-set callbacks for declarations too.
    node.add_on_set_parameters_callback(on_set)
    return values


def _declare(node: Node, spec: ParameterSpec) -> object:
    descriptor = ParameterDescriptor(description=spec.description, read_only=not spec.live)
    default = spec.default
    if spec.array_type is None or (isinstance(default, list | tuple) and default):
        return node.declare_parameter(spec.name, default, descriptor).value
    # An empty array: declare the type (NOT_SET unless overridden), give it its empty value
    # while still writable, then make it read-only if it is not live.
    writable = ParameterDescriptor(description=spec.description)
    value = node.declare_parameter(spec.name, spec.array_type, writable).value
    if value is None:
        node.set_parameters([Parameter(spec.name, spec.array_type, list(default or []))])
        value = list(default or [])
    if not spec.live:
        node.set_descriptor(
            spec.name,
            ParameterDescriptor(
                description=spec.description, read_only=True, type=spec.array_type.value
            ),
        )
    return value
