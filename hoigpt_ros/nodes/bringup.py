"""The one description of a HOIGPT-ROS bring-up: its arguments and the nodes it starts.

Both ``launch/hoigpt_bringup.launch.py`` / ``launch/hoigpt_sim.launch.py`` (for
``ros2 launch``) and ``hoigpt serve`` (child processes, where the ROS 2 launch tools are
not installed) read :data:`ARGUMENTS` and :func:`bringup_nodes`, so the two ways start
the same executables with the same ``config/*.yaml`` and the same overrides.
No rclpy here: this module is plain data.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Dict, List, Mapping, Tuple

from ..core.errors import InvalidInput


@dataclass(frozen=True)
class Argument:
    """One launch argument: name, default (a string, as ``ros2 launch`` passes it), meaning."""

    name: str
    default: str
    description: str
    choices: Tuple[str, ...] = ()


ARGUMENTS: Tuple[Argument, ...] = (
    Argument("hand", "allegro", "robot hand of the planner and the simulated hand: a shipped "
             "name (allegro, leap, shadow, inspire) or a hand YAML under allowed_dirs"),
    Argument("side", "right", "hand side the planner retargets to and the sim hand is",
             ("right", "left", "both")),
    Argument("model_dir", "", "model directory of the generator, planner and captioner "
             "('' = $HOIGPT_MODEL_DIR or the embedded default)"),
    Argument("generator", "action", "how the planner turns text into a sequence: action (the "
             "generator node's generate_hoi) or in_process (its own copy of the model)",
             ("action", "in_process")),
    Argument("max_samples", "4", "samples the planner draws for a text goal until one "
             "passes the gate (its max_samples)"),
    Argument("use_sim_time", "false", "nodes follow /clock", ("true", "false")),
    Argument("rate_factor", "1.0", "simulated hand: simulated seconds per wall second"),
    Argument("namespace", "", "ROS namespace of every node ('' = none)"),
    Argument("log_level", "info", "log level of every node",
             ("debug", "info", "warn", "error")),
)
DEFAULTS: Dict[str, str] = {a.name: a.default for a in ARGUMENTS}


@dataclass(frozen=True)
class NodeSpec:
    """One node of the bring-up.

    ``params_file``: a ``config/`` YAML in ``ros__parameters`` form ('' = none);
    ``overrides``: parameter -> launch argument whose value it takes; ``fixed``:
    parameter -> literal value; ``remaps``: name -> name, so that two nodes of one
    namespace never serve the same service (the planner keeps ``list_objects``, the
    generator ``caption_hoi``).
    """

    name: str  # the node's own name (the YAML's top-level key)
    executable: str  # console script in lib/hoigpt_ros
    module: str  # python -m module (hoigpt serve)
    params_file: str = ""
    overrides: Mapping[str, str] = field(default_factory=dict)
    fixed: Mapping[str, str] = field(default_factory=dict)
    remaps: Mapping[str, str] = field(default_factory=dict)


def bringup_nodes(sim: bool = False) -> List[NodeSpec]:
    """Return the generator, planner and captioner, plus the simulated hand when ``sim``."""
    nodes = [
        NodeSpec("hoigpt_generator", "hoigpt_generator", "hoigpt_ros.nodes.generator_node",
                 "generator_node.yaml", {"model_dir": "model_dir",
                                         "use_sim_time": "use_sim_time"},
                 remaps={"list_objects": "generator/list_objects"}),
        NodeSpec("hoigpt_plan", "hoigpt_planner", "hoigpt_ros.nodes.plan_node",
                 "plan_node.yaml", {"model_dir": "model_dir", "default_hand": "hand",
                                    "default_side": "side", "generator": "generator",
                                    "max_samples": "max_samples",
                                    "use_sim_time": "use_sim_time"}),
        NodeSpec("hoigpt_captioner", "hoigpt_captioner", "hoigpt_ros.nodes.captioner_node",
                 "captioner_node.yaml", {"model_dir": "model_dir",
                                         "use_sim_time": "use_sim_time"},
                 remaps={"caption_hoi": "captioner/caption_hoi"}),
    ]
    if sim:
        nodes.append(NodeSpec("sim_hand", "hoigpt_sim_hand", "hoigpt_ros.nodes.sim_hand_node",
                              "", {"hand": "hand", "side": "side",
                                   "rate_factor": "rate_factor",
                                   "use_sim_time": "use_sim_time"}))
    return nodes


def parse_arguments(pairs: List[str]) -> Dict[str, str]:
    """Parse ``name:=value`` words (as ``ros2 launch`` takes them) over :data:`DEFAULTS`."""
    values = dict(DEFAULTS)
    known = {a.name: a for a in ARGUMENTS}
    for pair in pairs:
        name, sep, value = pair.partition(":=")
        if not sep:
            raise InvalidInput(f"expected name:=value, got {pair!r}", "arguments")
        if name not in known:
            raise InvalidInput(f"unknown launch argument {name!r}; known: "
                               f"{', '.join(sorted(known))}", "arguments")
        choices = known[name].choices
        if choices and value not in choices:
            raise InvalidInput(f"must be one of {', '.join(choices)}, got {value!r}", name)
        values[name] = value
    return values


def ros_arguments(spec: NodeSpec, values: Mapping[str, str], params_path: str) -> List[str]:
    """``--ros-args`` words for one node: name, namespace, YAML, overrides, log level."""
    words = ["--ros-args", "-r", f"__node:={spec.name}"]
    if values.get("namespace"):
        words += ["-r", f"__ns:=/{values['namespace'].strip('/')}"]
    for source, target in spec.remaps.items():
        words += ["-r", f"{source}:={target}"]
    if params_path:
        words += ["--params-file", params_path]
    for param, argument in spec.overrides.items():
        if values[argument]:  # '' keeps the YAML's value (e.g. model_dir: the default)
            words += ["-p", f"{param}:={values[argument]}"]
    for param, value in spec.fixed.items():
        words += ["-p", f"{param}:={value}"]
    words += ["--log-level", values.get("log_level", "info")]
    return words


__all__ = ["Argument", "ARGUMENTS", "DEFAULTS", "NodeSpec", "bringup_nodes",
           "parse_arguments", "ros_arguments"]
