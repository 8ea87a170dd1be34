"""What every rollover node's main() does: environment defaults, rclpy init, spin, clean exit.

- `ROS_AUTOMATIC_DISCOVERY_RANGE` defaults to LOCALHOST (DDS discovery stays on loopback unless
  the user asks for more, e.g. SUBNET or ROS_STATIC_PEERS for several machines).
- SIGINT and SIGTERM end the node without a traceback (rclpy turns SIGTERM into
  ExternalShutdownException out of spin; an executor caught between its check of the context and
  building its wait set fails with RCLError "context is not valid" instead: also a clean stop);
  exit code 0.
- A configuration error (`rollover.errors.ParameterError`, `ConfigError`) is one line on stderr
  and exit code 2; anything else is a traceback and exit code 1.
"""
from __future__ import annotations

import argparse
import os
import sys
from typing import Callable, Sequence

from rollover.errors import ParameterError


WAKE_S = 0.5


class ConfigError(Exception):
    """A node cannot start with the parameters it was given."""


def ros_env_defaults(env: dict | None = None) -> dict:
    """Set the defaults every rollover rclpy process runs with (in env, default os.environ)."""
    env = os.environ if env is None else env
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    return env


def split_args(argv: Sequence[str] | None) -> tuple[list[str], list[str]]:
    """(full argv for rclpy.init, the node's own non-ROS arguments)."""
    from rclpy.utilities import remove_ros_args
    full = list(sys.argv if argv is None else argv)
    own = remove_ros_args(args=full)[1:]
    return full, own


def run(prog: str, make_node: Callable[[argparse.Namespace], object], parser: argparse.ArgumentParser,
        argv: Sequence[str] | None = None, executor_factory: Callable[[], object] | None = None,
        env_defaults: dict[str, str] | None = None) -> int:
    ros_env_defaults()
    for k, v in (env_defaults or {}).items():
        os.environ.setdefault(k, v)
    full, own = split_args(argv)
    try:
        args = parser.parse_args(own)
    except SystemExit as e:   # argparse printed its message
        return int(e.code or 0)
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
    rclpy.init(args=full)
    node = None
    executor = None
    rc = 0
    try:
        node = make_node(args)
        executor = executor_factory() if executor_factory else rclpy.executors.SingleThreadedExecutor()
        executor.add_node(node)
        # rclpy can miss the wake-up of a shutdown (SIGINT/SIGTERM) that races its wait set and
        # then wait for ever (seen under load: spin() stuck in wait_set.wait after SIGTERM); a
        # timer makes spin() look at the context again at least every WAKE_S.
        node.create_timer(WAKE_S, lambda: None)
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        rc = 0
    except (ParameterError, ConfigError) as e:
        print(f"{prog}: error: {e}", file=sys.stderr)
        rc = 2
    except _rclpy.RCLError:
        if rclpy.ok():          # a real failure, not the signal handler's shutdown racing spin
            raise
        rc = 0
    finally:
        if node is not None:
            try:
                close = getattr(node, "close", None)
                if close is not None:
                    close()
            except Exception as e:  # noqa: BLE001 - shutting down: report, do not mask
                print(f"{prog}: error while closing: {e}", file=sys.stderr)
                rc = rc or 1
        if executor is not None:
            try:
                executor.shutdown(timeout_sec=1.0)
            except Exception:  # noqa: BLE001
                pass
        if node is not None:
            try:
                node.destroy_node()
            except Exception:  # noqa: BLE001
                pass
        rclpy.try_shutdown()
    return rc
