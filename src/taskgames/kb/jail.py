"""Operating-system limits of a query worker process (Linux): rlimits and a seccomp filter.

The allowlist (allowlist.pl) already keeps queries away from files, processes and the
network; this is the second wall, for the day a built-in turns out to reach further than its
name says (as print_message/2 did). After :func:`lock_down` the process cannot start
programs or child processes, open sockets, create, write, rename or delete files, or signal
other processes, and its address space and output file size are bounded. Reading files stays
possible (SWI-Prolog autoloads library code).

Standalone on purpose (no taskgames imports): the worker runs it before anything untrusted.
"""

from __future__ import annotations

import ctypes
import errno
import logging
import os
import platform
import resource
import struct

log = logging.getLogger(__name__)

# seccomp / BPF constants (linux/seccomp.h, linux/filter.h, linux/audit.h).
_PR_SET_NO_NEW_PRIVS = 38
_PR_SET_SECCOMP = 22
_SECCOMP_MODE_FILTER = 2
_RET_ALLOW = 0x7FFF0000
_RET_ERRNO = 0x00050000
_AUDIT_ARCH_X86_64 = 0xC000003E
_LD_W_ABS = 0x20
_JEQ_K = 0x15
_JSET_K = 0x45
_RET_K = 0x06

# x86_64 system call numbers.
_DENY_ALWAYS = {
    "execve": 59, "execveat": 322, "fork": 57, "vfork": 58, "socket": 41, "socketpair": 53,
    "creat": 85, "mkdir": 83, "mkdirat": 258, "rmdir": 84, "unlink": 87, "unlinkat": 263,
    "rename": 82, "renameat": 264, "renameat2": 316, "link": 86, "linkat": 265,
    "symlink": 88, "symlinkat": 266, "truncate": 76, "chmod": 90, "fchmodat": 268,
    "chown": 92, "lchown": 94, "fchownat": 260, "mknod": 133, "mknodat": 259,
    "ptrace": 101, "setrlimit": 160, "prlimit64": 302, "chdir": 80, "chroot": 161,
    "mount": 165, "process_vm_writev": 311, "utime": 132, "utimes": 235, "utimensat": 280,
}
_OPEN, _OPENAT, _CLONE, _CLONE3, _KILL = 2, 257, 56, 435, 62
_WRITE_FLAGS = os.O_WRONLY | os.O_RDWR | os.O_CREAT | os.O_TRUNC | os.O_APPEND
_CLONE_THREAD = 0x00010000


def _ins(code: int, k: int, jt: int = 0, jf: int = 0) -> bytes:
    return struct.pack("HBBI", code, jt, jf, k & 0xFFFFFFFF)


def _filter(own_pid: int) -> bytes:
    """The BPF program: deny by errno (EPERM), so a denied call fails instead of killing."""
    deny = _RET_ERRNO | errno.EPERM
    prog = [_ins(_LD_W_ABS, 4),                                   # arch
            _ins(_JEQ_K, _AUDIT_ARCH_X86_64, 1, 0), _ins(_RET_K, deny),
            _ins(_LD_W_ABS, 0)]                                    # syscall number
    for nr in sorted(_DENY_ALWAYS.values()):
        prog += [_ins(_JEQ_K, nr, 0, 1), _ins(_RET_K, deny)]
    # clone3 hides its flags behind a pointer: ENOSYS makes glibc fall back to clone.
    prog += [_ins(_JEQ_K, _CLONE3, 0, 1), _ins(_RET_K, _RET_ERRNO | errno.ENOSYS)]
    # clone: threads (CLONE_THREAD) only, no child processes. flags = args[0] (offset 16).
    prog += [_ins(_JEQ_K, _CLONE, 0, 4), _ins(_LD_W_ABS, 16),
             _ins(_JSET_K, _CLONE_THREAD, 1, 0), _ins(_RET_K, deny), _ins(_RET_K, _RET_ALLOW)]
    # open(path, flags): flags = args[1] (offset 24); openat(dir, path, flags): args[2] (32).
    for nr, off in ((_OPEN, 24), (_OPENAT, 32)):
        prog += [_ins(_JEQ_K, nr, 0, 4), _ins(_LD_W_ABS, off),
                 _ins(_JSET_K, _WRITE_FLAGS, 0, 1), _ins(_RET_K, deny),
                 _ins(_RET_K, _RET_ALLOW)]
    # kill(pid, sig): only this process itself. pid = args[0].
    prog += [_ins(_JEQ_K, _KILL, 0, 4), _ins(_LD_W_ABS, 16),
             _ins(_JEQ_K, own_pid, 1, 0), _ins(_RET_K, deny), _ins(_RET_K, _RET_ALLOW)]
    prog += [_ins(_RET_K, _RET_ALLOW)]
    return b"".join(prog)


def _seccomp() -> bool:
    if platform.machine() != "x86_64":
        log.warning("query worker: no seccomp filter on %s (x86_64 only); relying on the "
                    "allowlist and rlimits", platform.machine())
        return False
    libc = ctypes.CDLL(None, use_errno=True)
    code = _filter(os.getpid())
    buf = ctypes.create_string_buffer(code, len(code))

    class SockFprog(ctypes.Structure):
        _fields_ = [("len", ctypes.c_ushort), ("filter", ctypes.c_void_p)]

    prog = SockFprog(len(code) // 8, ctypes.cast(buf, ctypes.c_void_p))
    if libc.prctl(_PR_SET_NO_NEW_PRIVS, 1, 0, 0, 0) != 0:
        raise OSError(ctypes.get_errno(), "prctl(PR_SET_NO_NEW_PRIVS) failed")
    if libc.prctl(_PR_SET_SECCOMP, _SECCOMP_MODE_FILTER, ctypes.byref(prog), 0, 0) != 0:
        raise OSError(ctypes.get_errno(), "prctl(PR_SET_SECCOMP) failed")
    return True


def _vm_bytes() -> int:
    try:
        with open("/proc/self/status", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("VmSize:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    return 0


def lock_down(memory_bytes: int) -> dict[str, bool]:
    """Apply the limits to this process for good; returns which walls are up.

    Parameters
    ----------
    memory_bytes : int
        Address space allowed on top of what the process maps now.
    """
    limits = {"RLIMIT_CORE": 0, "RLIMIT_FSIZE": 0, "RLIMIT_NPROC": 0}
    for name, value in limits.items():
        try:
            resource.setrlimit(getattr(resource, name), (value, value))
        except (ValueError, OSError) as exc:
            log.warning("query worker: cannot set %s: %s", name, exc)
    vm = _vm_bytes()
    if vm:
        cap = vm + int(memory_bytes)
        resource.setrlimit(resource.RLIMIT_AS, (cap, cap))
    walls = {"rlimits": True, "address_space": bool(vm)}
    try:
        walls["seccomp"] = _seccomp()
    except OSError as exc:
        log.warning("query worker: seccomp filter not installed (%s); relying on the "
                    "allowlist and rlimits", exc)
        walls["seccomp"] = False
    return walls


def cpu_seconds(pid: int) -> float | None:
    """User + system CPU seconds of live process ``pid`` (None without /proc)."""
    try:
        with open(f"/proc/{pid}/stat", encoding="ascii") as fh:
            fields = fh.read().rsplit(")", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
    except (OSError, ValueError, IndexError):  # fields 14 and 15 of stat(5)
        return None


def limit_cpu(pid: int, seconds: float) -> None:
    """Let process ``pid`` (a worker) use at most ``seconds`` more CPU time (then SIGXCPU ends
    it). Set from the parent, since the worker may not change its own limits; only the soft
    limit moves, so an unprivileged parent can raise it again for the next query.
    """
    used = cpu_seconds(pid)
    try:
        if used is None:
            raise OSError(f"no /proc/{pid}/stat")
        soft = int(used + seconds) + 1
        resource.prlimit(pid, resource.RLIMIT_CPU, (soft, resource.RLIM_INFINITY))
    except (OSError, ValueError) as exc:
        log.debug("no CPU limit for worker %d: %s", pid, exc)
