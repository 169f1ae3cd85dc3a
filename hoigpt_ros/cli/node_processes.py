"""Node processes on a private ROS domain, for the stress runs, the demos and the tests.

:class:`DomainClaim` holds a ROS domain id (a lock file) so parallel runs never share
one; :func:`start_process` starts ``python -m ...`` on it with loopback discovery only
(:func:`ros_env`), :func:`stop_process` ends it (SIGINT, then SIGKILL) and
:func:`rss_of` reads its resident memory.
"""

from __future__ import annotations

import fcntl
import os
import random
import resource
import subprocess
import sys
import tempfile
import time
from typing import List, Optional

DOMAIN_IDS = range(1, 102)  # ROS domain ids usable on Linux without port clashes
LOCK_DIR = os.path.join(tempfile.gettempdir(), "hoigpt_ros_domains")
REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


class DomainClaim:
    """A ROS domain id held for this process (a lock file), so parallel runs never share one."""

    def __init__(self, seed: Optional[int] = None) -> None:
        self.domain, self._fh = -1, None
        os.makedirs(LOCK_DIR, exist_ok=True)
        ids = list(DOMAIN_IDS)
        random.Random(seed if seed is not None else os.getpid() ^ time.time_ns()).shuffle(ids)
        for domain in ids:
            fh = open(os.path.join(LOCK_DIR, f"{domain}.lock"), "w")
            try:
                fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                fh.close()
                continue
            self.domain, self._fh = domain, fh
            return
        raise RuntimeError("every ROS domain id is claimed by another process")

    def release(self) -> None:
        """Give the id back."""
        if self._fh is not None:
            self._fh.close()
            self._fh = None


def ros_env(domain_id: int, source: str = REPO) -> dict:
    """Return the environment of a node process on ``domain_id`` (loopback discovery only)."""
    env = dict(os.environ)
    env["ROS_DOMAIN_ID"] = str(domain_id)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env["PYTHONPATH"] = source + os.pathsep + env.get("PYTHONPATH", "")
    env["PYTHONUNBUFFERED"] = "1"
    return env


def start_process(args: List[str], domain_id: int, log_path: str, source: str = REPO,
                  memory_limit_mb: float = 0.0) -> subprocess.Popen:
    """Start ``python args...`` on ``domain_id``; output to ``log_path``.

    ``memory_limit_mb`` > 0 caps the process's address space (a runaway goal then fails
    instead of taking the machine).
    """
    def limit() -> None:
        if memory_limit_mb > 0:
            size = int(memory_limit_mb * 1e6)
            resource.setrlimit(resource.RLIMIT_AS, (size, size))

    log = open(log_path, "a")
    return subprocess.Popen([sys.executable] + args, env=ros_env(domain_id, source),
                            stdout=log, stderr=subprocess.STDOUT, cwd=source,
                            preexec_fn=limit)


def stop_process(proc: subprocess.Popen, timeout: float = 10.0) -> int:
    """SIGINT, then SIGKILL after ``timeout``; returns the exit code."""
    if proc.poll() is None:
        proc.send_signal(2)
        try:
            proc.wait(timeout)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(5)
    return proc.returncode


def rss_of(pid: int) -> float:
    """Resident memory of process ``pid`` (MB), 0 when unknown."""
    try:
        with open(f"/proc/{pid}/status") as fh:
            for line in fh:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1]) / 1e3
    except OSError:
        pass
    return 0.0


__all__ = ["DomainClaim", "ros_env", "start_process", "stop_process", "rss_of", "REPO"]
