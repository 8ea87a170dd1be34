"""rollover-launch: start the rollover nodes as separate processes from one parameters YAML.

    rollover-launch [params.yaml] [--gait-servers N] [--no-sim] [--no-sweep] [--grace S]

`ros2 launch` is not on PyPI, so this is the launcher of the PyPI set-up (ros2_ws/launch has a
launch_ros file for users with a full ROS install). The YAML is in the ROS 2 params-file format,
one section per kind of node (default: ros2_ws/config/params.yaml of this repository):

    rollover_sim:          {ros__parameters: {...}}   -> node /rollover_sim
    rollover_gait_server:  {ros__parameters: {...}}   -> nodes /rollover/gait_0 ... gait_<N-1>
    rollover_sweep:        {ros__parameters: {...}}   -> node /rollover/rollover_sweep
    rollover_launch:       {ros__parameters: {gait_servers: 2, sim: true, sweep: true}}

Each child gets its own section as a params file (under the `/**` wildcard) and runs with
ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST unless that is set. SIGINT and SIGTERM are forwarded to
every child (children run in their own process groups, so a terminal's Ctrl-C reaches them once,
through here); a child still running `--grace` seconds later gets SIGTERM, and SIGKILL after as
long again. A child that dies on its own does not stop the others. Exit code: 0 if every node
ended cleanly (exit 0, also after a forwarded signal), 1 if any died with an error or a signal,
2 for a bad command line or YAML. After a child was killed (SIGKILL, by anyone), `fastdds shm
clean` removes the shared-memory segments it left, and `remove_orphan_ports` the port files
that outlive it: a killed process never releases the ports of the other processes it had opened,
so their files stay in /dev/shm after those processes exit cleanly, without the lock files by
which `fastdds shm clean` recognises a dead port.
"""
from __future__ import annotations

import argparse
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import yaml

from ._node import ros_env_defaults

REPO_PARAMS = Path(__file__).resolve().parents[2] / "ros2_ws" / "config" / "params.yaml"
SECTIONS = ("rollover_sim", "rollover_gait_server", "rollover_sweep", "rollover_launch")


class LaunchError(Exception):
    pass


def load_params(path: Path | None) -> dict[str, dict[str, Any]]:
    """{section: ros__parameters dict} from a params YAML (missing sections: {})."""
    out: dict[str, dict[str, Any]] = {s: {} for s in SECTIONS}
    if path is None:
        return out
    try:
        doc = yaml.safe_load(path.read_text()) or {}
    except OSError as e:
        raise LaunchError(f"cannot read {path}: {e.strerror}") from None
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        where = f" (line {mark.line + 1}, column {mark.column + 1})" if mark is not None else ""
        what = getattr(e, "problem", None) or str(e).splitlines()[0]
        raise LaunchError(f"{path} is not valid YAML: {what}{where}") from None
    if not isinstance(doc, dict):
        raise LaunchError(f"{path}: expected a mapping of node names to {{ros__parameters: ...}}")
    for name, body in doc.items():
        key = str(name).lstrip("/")
        if key not in SECTIONS:
            raise LaunchError(f"{path}: unknown section {name!r} (expected one of {', '.join(SECTIONS)})")
        if not isinstance(body, dict) or not isinstance(body.get("ros__parameters", {}), dict):
            raise LaunchError(f"{path}: section {name!r} must hold 'ros__parameters: {{...}}'")
        out[key] = dict(body.get("ros__parameters") or {})
    return out


class Child:
    def __init__(self, label: str, cmd: list[str], env: dict[str, str]) -> None:
        self.label = label
        self.cmd = cmd
        self.proc = subprocess.Popen(cmd, env=env, start_new_session=True)
        self.rc: int | None = None

    def poll(self) -> int | None:
        if self.rc is None:
            self.rc = self.proc.poll()
        return self.rc

    def signal(self, sig: int) -> None:
        if self.poll() is None:
            try:
                self.proc.send_signal(sig)
            except ProcessLookupError:
                pass


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="rollover-launch", description=__doc__.split("\n\n")[0])
    p.add_argument("params", nargs="?", default=None,
                   help=f"parameters YAML (default: {REPO_PARAMS} if it exists)")
    p.add_argument("--gait-servers", type=int, default=None, help="number of gait servers (YAML, else 2)")
    p.add_argument("--no-sim", action="store_true", help="do not start the simulator")
    p.add_argument("--no-sweep", action="store_true", help="do not start the sweep manager")
    p.add_argument("--grace", type=float, default=10.0, help="s to wait after forwarding a signal (10)")
    return p


def _write_params(d: Path, label: str, params: dict[str, Any]) -> Path:
    f = d / f"{label}.yaml"
    f.write_text(yaml.safe_dump({"/**": {"ros__parameters": params}}, sort_keys=True))
    return f


def main(argv: list[str] | None = None) -> int:
    try:
        a = build_parser().parse_args(argv)
    except SystemExit as e:
        return int(e.code or 0) and 2
    try:
        path = Path(a.params) if a.params else (REPO_PARAMS if REPO_PARAMS.exists() else None)
        cfg = load_params(path)
        lcfg = cfg["rollover_launch"]
        n = a.gait_servers if a.gait_servers is not None else lcfg.get("gait_servers", 2)
        if isinstance(n, bool) or not isinstance(n, int) or not 0 <= n <= 256:
            raise LaunchError(f"the number of gait servers must be an integer in [0, 256], got {n!r}")
        sim = bool(lcfg.get("sim", True)) and not a.no_sim
        sweep = bool(lcfg.get("sweep", True)) and not a.no_sweep
        if a.grace <= 0:
            raise LaunchError("--grace must be positive")
    except LaunchError as e:
        print(f"rollover-launch: error: {e}", file=sys.stderr)
        return 2

    env = ros_env_defaults(dict(os.environ))
    py = sys.executable
    tmp = Path(tempfile.mkdtemp(prefix="rollover-launch-"))
    specs: list[tuple[str, list[str]]] = []
    if sim:
        specs.append(("rollover_sim", [py, "-m", "rollover_ros.sim_node", "--ros-args", "--params-file",
                                       str(_write_params(tmp, "rollover_sim", cfg["rollover_sim"]))]))
    if n:
        gp = str(_write_params(tmp, "rollover_gait_server", cfg["rollover_gait_server"]))
        for i in range(n):
            specs.append((f"gait_{i}", [py, "-m", "rollover_ros.gait_server", "--index", str(i),
                                        "--ros-args", "--params-file", gp]))
    if sweep:
        specs.append(("rollover_sweep", [py, "-m", "rollover_ros.sweep_manager", "--ros-args", "--params-file",
                                         str(_write_params(tmp, "rollover_sweep", cfg["rollover_sweep"]))]))
    if not specs:
        print("rollover-launch: nothing to start", file=sys.stderr)
        shutil.rmtree(tmp, ignore_errors=True)
        return 2

    stopping = {"sig": None, "at": 0.0, "stage": 0}
    children: list[Child] = []

    def on_signal(signum: int, frame: Any) -> None:
        stopping["sig"] = signum
        stopping["at"] = time.monotonic()
        stopping["stage"] = max(stopping["stage"], 1)
        for c in children:
            c.signal(signum)

    shm_before = _shm_names()
    old = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    failed = False
    killed = False
    try:
        for label, cmd in specs:
            children.append(Child(label, cmd, env))
            if stopping["sig"] is not None:
                children[-1].signal(stopping["sig"])
        print(f"[rollover-launch] started {', '.join(f'{c.label} (pid {c.proc.pid})' for c in children)}",
              file=sys.stderr, flush=True)
        reported: set[str] = set()
        while True:
            alive = 0
            for c in children:
                rc = c.poll()
                if rc is None:
                    alive += 1
                elif c.label not in reported:
                    reported.add(c.label)
                    if rc != 0:
                        failed = True
                        how = f"signal {-rc}" if rc < 0 else f"exit code {rc}"
                        print(f"[rollover-launch] {c.label} died ({how})", file=sys.stderr, flush=True)
                    if rc == -signal.SIGKILL:
                        killed = True
            if not alive:
                break
            if stopping["stage"]:
                waited = time.monotonic() - stopping["at"]
                if stopping["stage"] == 1 and waited > a.grace:
                    stopping["stage"], stopping["at"] = 2, time.monotonic()
                    for c in children:
                        c.signal(signal.SIGTERM)
                elif stopping["stage"] == 2 and waited > a.grace:
                    stopping["stage"] = 3
                    for c in children:
                        if c.poll() is None:
                            print(f"[rollover-launch] {c.label} did not stop; killing it", file=sys.stderr)
                            c.signal(signal.SIGKILL)
            time.sleep(0.05)
    finally:
        for s, h in old.items():
            signal.signal(s, h)
        for c in children:   # only if something above raised
            if c.poll() is None:
                c.signal(signal.SIGKILL)
                c.proc.wait()
                killed = True
        shutil.rmtree(tmp, ignore_errors=True)
        if killed:
            shm_clean(env)
            remove_orphan_ports(_shm_names() - shm_before)
    return 1 if failed else 0


def shm_clean(env: dict[str, str] | None = None) -> None:
    """`fastdds shm clean`: remove Fast DDS shared-memory segments of dead processes."""
    sibling = Path(sys.executable).with_name("fastdds")
    exe = str(sibling) if sibling.exists() else (shutil.which("fastdds") or "fastdds")
    try:
        subprocess.run([exe, "shm", "clean"], env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                       timeout=30, check=False)
    except (OSError, subprocess.TimeoutExpired):
        pass


SHM_DIR = Path("/dev/shm")
_PORT_RE = re.compile(r"^fastrtps_port\d+$")


def _shm_names() -> set[str]:
    try:
        return set(os.listdir(SHM_DIR))
    except OSError:
        return set()


def _mapped_shm_files() -> set[str]:
    """Names of the /dev/shm files that live processes (those whose maps this user can read) map."""
    out: set[str] = set()
    for pid in os.listdir("/proc"):
        if not pid.isdigit():
            continue
        try:
            with open(f"/proc/{pid}/maps") as f:
                for line in f:
                    i = line.find("/dev/shm/")
                    if i >= 0:
                        out.add(line[i + 9:].split(" ")[0].rstrip("\n"))
        except OSError:
            continue
    return out


def remove_orphan_ports(candidates: set[str]) -> list[str]:
    """Remove the Fast DDS port files among `candidates` (file names in /dev/shm) that nothing
    uses: this user's, no listener lock file (<port>_el / _sl) and mapped by no live process. Such
    a file is left when a process that had the port open was killed (its reference is never
    dropped, so the port's owner does not unlink it on exit). Returns the names removed."""
    ports = sorted(n for n in candidates if _PORT_RE.match(n))
    if not ports:
        return []
    mapped = _mapped_shm_files()
    removed = []
    for name in ports:
        path = SHM_DIR / name
        try:
            if path.stat().st_uid != os.getuid():
                continue
        except OSError:
            continue
        if name in mapped or (SHM_DIR / f"{name}_el").exists() or (SHM_DIR / f"{name}_sl").exists():
            continue
        for f in (path, SHM_DIR / f"sem.{name}_mutex"):
            try:
                f.unlink()
            except OSError:
                pass
        removed.append(name)
    return removed


if __name__ == "__main__":
    sys.exit(main())
