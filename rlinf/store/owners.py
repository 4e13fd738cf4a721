"""Which process owns a running run: ``host:pid:start-token`` recorded with the run, and whether
that process may still be training (Linux ``/proc``: a pid's state and start time, so a reused
pid is told from the original). The run store marks runs of dead owners interrupted."""

from __future__ import annotations

import os
import pathlib
import socket

_OWNER: tuple[int, str] | None = None


def process_owner() -> str:
    """This process as ``host:pid:start-token``; the token tells a reused pid from the original."""
    global _OWNER
    pid = os.getpid()
    if _OWNER is None or _OWNER[0] != pid:
        info = _proc_info(pid)
        _OWNER = pid, f"{socket.gethostname()}:{pid}:{info[1] if info else ''}"
    return _OWNER[1]


def owner_alive(owner: str | None) -> bool:
    """Whether the process recorded as ``owner`` may still be training (True when unsure)."""
    try:
        host, pid_text, token = (owner or "").split(":", 2)
        pid = int(pid_text)
    except ValueError:
        return False
    if host != socket.gethostname():
        return True  # another machine: nothing here can tell
    if pid == os.getpid():
        return owner == process_owner()
    if pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        pass  # exists, owned by another user
    info = _proc_info(pid)
    if info is None:
        return True  # no /proc: the pid is all we know
    state, current = info
    return state not in ("Z", "X") and (not token or current == token)


def _proc_info(pid: int) -> tuple[str, str] | None:
    """(state letter, start token) of a process from Linux ``/proc``; None elsewhere."""
    try:
        stat = pathlib.Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    fields = stat[stat.rindex(")") + 2 :].split()
    return fields[0], f"{fields[19]}@{_boot_id()}"


def _boot_id() -> str:
    try:
        return pathlib.Path("/proc/sys/kernel/random/boot_id").read_text().strip()[:8]
    except OSError:
        return ""
