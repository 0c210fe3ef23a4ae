"""Start the AEM node graph without `ros2 launch`: in one process or one process per node."""

from __future__ import annotations

import importlib
import importlib.util
import signal
import subprocess
import sys
import tempfile
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Self

import yaml

from aem_evolver.episode_client import GraphError
from khepera_sim.ros_environment import prepare_ros_environment

EXECUTORS = ("single", "events", "multi")


@dataclass(frozen=True)
class NodeSpec:
    """One node of the graph: where its class, executable and parameter file are."""

    name: str
    package: str
    module: str
    class_name: str


NODES = {
    "khepera_sim_node": NodeSpec("khepera_sim_node", "khepera_sim", "khepera_sim_node", "KheperaSimNode"),
    "aem_behavior_node": NodeSpec("aem_behavior_node", "aem_behavior", "aem_behavior_node", "BehaviorNode"),
    "aem_recognizer_node": NodeSpec(
        "aem_recognizer_node", "aem_recognizer", "aem_recognizer_node", "RecognizerNode"
    ),
    "aem_evolver_node": NodeSpec(
        "aem_evolver_node", "aem_evolver", "aem_evolver_node", "EvolverNode"
    ),
}
DEFAULT_NODES = ("khepera_sim_node", "aem_behavior_node", "aem_recognizer_node")


class GraphConfigError(ValueError):
    """A bad `--param` override or parameter file."""


def config_path(package: str) -> Path:
    """The package's `config/<package>.yaml`: installed share directory, else source tree."""
    try:
        from ament_index_python.packages import PackageNotFoundError, get_package_share_directory

        share = Path(get_package_share_directory(package)) / "config" / f"{package}.yaml"
        if share.is_file():
            return share
    except (ImportError, LookupError, OSError, PackageNotFoundError):
        pass
    spec = importlib.util.find_spec(package)
    if spec is None or spec.origin is None:
        raise GraphConfigError(f"package {package!r} is not installed")
    return Path(spec.origin).resolve().parent.parent / "config" / f"{package}.yaml"


def _section(path: Path, key: str) -> dict[str, Any]:
    if not path.is_file():
        return {}
    document = yaml.safe_load(path.read_text()) or {}
    parameters = (document.get(key, {}) or {}).get("ros__parameters", {}) or {}
    if not isinstance(parameters, dict):
        raise GraphConfigError(f"{path}: {key}.ros__parameters must be a mapping")
    return parameters


def node_parameters(node: str) -> dict[str, Any]:
    """Graph-wide (aem_bringup's "/**") then the node's own package config parameters."""
    merged = _section(config_path("aem_bringup"), "/**")
    merged.update(_section(config_path(NODES[node].package), node))
    return merged


def parse_overrides(items: list[str]) -> dict[str, dict[str, Any]]:
    """Parse `node.param=value` items (values in YAML syntax) into {node: {param: value}}."""
    overrides: dict[str, dict[str, Any]] = {}
    for item in items:
        target, separator, text = item.partition("=")
        node, dot, parameter = target.partition(".")
        if not (separator and dot and node and parameter):
            raise GraphConfigError(f"--param {item!r}: expected NODE.PARAMETER=VALUE")
        if node not in NODES:
            raise GraphConfigError(
                f"--param {item!r}: unknown node {node!r}; nodes: {', '.join(NODES)}"
            )
        try:
            value = yaml.safe_load(text)
        except yaml.YAMLError as error:
            raise GraphConfigError(f"--param {item!r}: value is not valid YAML ({error})") from None
        overrides.setdefault(node, {})[parameter] = value
    return overrides


def make_executor(kind: str, context):
    """A rclpy executor: single-threaded (default), events-based (experimental) or multi."""
    from rclpy.executors import MultiThreadedExecutor, SingleThreadedExecutor

    if kind == "single":
        return SingleThreadedExecutor(context=context)
    if kind == "multi":
        return MultiThreadedExecutor(context=context)
    if kind == "events":
        from rclpy.experimental import EventsExecutor

        return EventsExecutor(context=context)
    raise GraphConfigError(f"executor: expected one of {EXECUTORS}, got {kind!r}")


@dataclass
class Graph:
    """The nodes of one AEM graph plus a driver node, started and stopped together.

    In-process (default) every node lives on one executor in this process; with
    `multiprocess=True` each node runs its console script in a process of its own and only
    the driver lives here.
    """

    overrides: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)
    nodes: tuple[str, ...] = DEFAULT_NODES
    multiprocess: bool = False
    executor_kind: str = "single"

    def __post_init__(self) -> None:
        self.context = None
        self.executor = None
        self.driver = None
        self.local_nodes: list = []
        self.processes: list[subprocess.Popen] = []
        self._params_dir: tempfile.TemporaryDirectory | None = None

    def parameters(self, node: str) -> dict[str, Any]:
        """Config-file values, then overrides; an integer given for a float becomes a float."""
        merged = node_parameters(node)
        for name, value in self.overrides.get(node, {}).items():
            default = merged.get(name)
            is_int = isinstance(value, int) and not isinstance(value, bool)
            merged[name] = float(value) if isinstance(default, float) and is_int else value
        return merged

    def __enter__(self) -> Self:
        prepare_ros_environment()
        import rclpy
        from rclpy.node import Node

        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        try:
            self.executor = make_executor(self.executor_kind, self.context)
            if self.multiprocess:
                self._spawn_processes()
            else:
                self._create_nodes()
            self.driver = Node("aem_driver", context=self.context)
            self.executor.add_node(self.driver)
        except BaseException:
            self.__exit__(None, None, None)
            raise
        return self

    def _create_nodes(self) -> None:
        from rclpy.exceptions import ParameterException
        from rclpy.parameter import Parameter

        for name in self.nodes:
            spec = NODES[name]
            module = importlib.import_module(f"{spec.package}.{spec.module}")
            overrides = [Parameter(k, value=v) for k, v in self.parameters(name).items()]
            try:
                node = getattr(module, spec.class_name)(
                    context=self.context, parameter_overrides=overrides
                )
            except ParameterException as error:  # e.g. a string where a number is declared
                raise GraphConfigError(f"{name}: {error}") from None
            self.local_nodes.append(node)
            self.executor.add_node(node)

    def _spawn_processes(self) -> None:
        self._params_dir = tempfile.TemporaryDirectory(prefix="aem-params-")
        bin_dir = Path(sys.executable).parent
        for name in self.nodes:
            params_file = Path(self._params_dir.name) / f"{name}.yaml"
            params_file.write_text(yaml.safe_dump({name: {"ros__parameters": self.parameters(name)}}))
            executable = bin_dir / name
            command = [str(executable), "--ros-args", "--params-file", str(params_file)]
            self.processes.append(subprocess.Popen(command, stdin=subprocess.DEVNULL))

    def check_processes(self) -> None:
        """Raise if a node process died (the evolver's process ends by itself, with 0)."""
        for process in self.processes:
            if process.poll() not in (None, 0):
                raise GraphError(
                    f"node process {process.args[0]} exited with code {process.returncode}"
                )

    def __exit__(self, *_exc) -> None:
        import rclpy

        for process in self.processes:
            if process.poll() is None:
                process.send_signal(signal.SIGINT)
        for process in self.processes:
            try:
                process.wait(timeout=10)
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait()
        for node in [*self.local_nodes, *([self.driver] if self.driver else [])]:
            if self.executor is not None:
                self.executor.remove_node(node)
            node.destroy_node()
        if self.executor is not None:
            self.executor.shutdown()
        if self._params_dir is not None:
            self._params_dir.cleanup()
        if self.context is not None:
            rclpy.try_shutdown(context=self.context)
