"""A real stack for the client tests: `ctree stack up` on free loopback ports (plaintext), the
heat-bread task with two simulated training episodes and a trained, active model.

Environment (CTest sets it, clients/python/CMakeLists.txt): CT_CTREE (the ctree binary),
CT_SIM_CONTROLLER, CT_SOURCE_DIR; CT_PY_BASE_PORT picks the base port (default: a free one
in 20000-31999, below the kernel's ephemeral range, so no side-by-side test holds it).
"""
import dataclasses
import glob
import os
import random
import shutil
import socket
import subprocess
import tempfile
import time
from pathlib import Path
from typing import List

import pytest

from concepttree import Client

TASK = "heat-bread"
SOURCE_DIR = Path(os.environ.get("CT_SOURCE_DIR", Path(__file__).resolve().parents[3]))
# Absolute: ctree runs in the stack's folder.
CTREE = str(Path(os.environ.get("CT_CTREE", SOURCE_DIR / "build/bin/ctree")).resolve())
SIM_CONTROLLER = str(Path(os.environ.get("CT_SIM_CONTROLLER", SOURCE_DIR / "build/bin/sim_controller")).resolve())
PORTS_USED = 20  # the stack at base+0..6, the TLS stack at base+10..16


def _port_free(port: int) -> bool:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        try:
            s.bind(("127.0.0.1", port))
        except OSError:
            return False
    return True


def pick_base_port() -> int:
    if os.environ.get("CT_PY_BASE_PORT"):
        return int(os.environ["CT_PY_BASE_PORT"])
    rng = random.Random()
    for _ in range(100):
        base = rng.randrange(20000, 32000 - PORTS_USED)
        if all(_port_free(base + i) for i in range(PORTS_USED)):
            return base
    raise RuntimeError("no free block of loopback ports in 20000-31999")


@dataclasses.dataclass
class Stack:
    """The running stack: its folder, ports, data dir (stack.json) and recorded frames."""

    root: Path
    base_port: int
    started: List[Path] = dataclasses.field(default_factory=list)  # data dirs to `stack down`

    @property
    def data(self) -> Path:
        return self.root / "var"

    def frame(self, index: int = 0) -> Path:
        """A recorded 256x256 PNG frame of the first training episode."""
        return self.root / "eps" / f"{TASK}-train-0000" / "frames" / f"{index:06d}.png"

    def logs(self) -> str:
        out = []
        for f in sorted(glob.glob(str(self.data / "logs" / "*.log"))):
            out.append(f"== {f}\n" + "".join(Path(f).read_text(errors="replace").splitlines(True)[-8:]))
        return "\n".join(out)

    def ctree(self, *args: str, timeout: float = 60, check: bool = True) -> subprocess.CompletedProcess:
        """Runs ``ctree ARGS`` in the stack's folder (the store's import root), bounded."""
        r = subprocess.run([CTREE, *args], cwd=self.root, capture_output=True, text=True, timeout=timeout)
        if check and r.returncode != 0:
            raise AssertionError(f"ctree {' '.join(args)} exited {r.returncode}:\n{r.stdout}\n{r.stderr}\n"
                                 f"{self.logs()}")
        return r

    def client(self, **kwargs) -> Client:
        return Client.from_stack_dir(self.data, deadline_s=kwargs.pop("deadline_s", 20.0), **kwargs)


@pytest.fixture(scope="session")
def stack():
    root = Path(tempfile.mkdtemp(prefix="ct-pyclient-"))
    s = Stack(root=root, base_port=pick_base_port())
    try:
        s.started.append(s.data)
        s.ctree("stack", "up", "--data", str(s.data), "--base-port", str(s.base_port), "--timeout", "30", timeout=120)
        s.ctree("store", "init-task", "--data", str(s.data), "--task", TASK)
        s.ctree("sim", "record", "--task", TASK, "--episodes", "2", "--split", "train", "--seed", "0",
                "--out", "eps", timeout=120)
        s.ctree("store", "import", "--data", str(s.data), *sorted(glob.glob(str(root / "eps" / "*"))), timeout=120)
        s.ctree("train", "--data", str(s.data), "--task", TASK, "--steps", "100", "--seed", "0", "--activate",
                timeout=180)
        yield s
    finally:
        for data in reversed(s.started):
            subprocess.run([CTREE, "stack", "down", "--data", str(data)], capture_output=True, timeout=90)
        shutil.rmtree(root, ignore_errors=True)


@dataclasses.dataclass
class SimRobot:
    robot_id: str
    process: subprocess.Popen


@pytest.fixture(scope="session")
def sim_robot(stack):
    """A simulated Panda on the gateway (the test variation), stopped at the end."""
    robot = "py-sim"
    gateway, ingest = f"127.0.0.1:{stack.base_port + 5}", f"127.0.0.1:{stack.base_port}"
    log = open(stack.root / "sim_controller.log", "w")
    proc = subprocess.Popen([SIM_CONTROLLER, "--gateway", gateway, "--ingest", ingest, "--robot", robot, "--task", TASK,
                             "--split", "test", "--seed", "0", "--fps", "100", "--idle_fps", "5"],
                            stdout=log, stderr=subprocess.STDOUT)
    try:
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:
            r = stack.ctree("robots", "--data", str(stack.data), check=False, timeout=10)
            if any(line.split()[:2] == [robot, "yes"] for line in r.stdout.splitlines()):
                break
            assert proc.poll() is None, f"sim_controller exited: {(stack.root / 'sim_controller.log').read_text()}"
            time.sleep(0.2)
        else:
            raise AssertionError("the simulated controller did not connect within 30 s")
        yield SimRobot(robot, proc)
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=10)
        log.close()
