"""The supervisor of someone else's code: starts it, holds it to its limits, ends all of it.

Run by ``planners.foreign.runner`` as ``python -I supervisor.py CONFIG_FD OUTCOME_FD``; it
imports only the standard library and runs none of the user's code. CONFIG_FD carries one JSON
object (the child's argv and environment, the limits), OUTCOME_FD receives one JSON object when
everything is over.

How every process the user's code starts is found and ended:

- the supervisor is a child subreaper (``PR_SET_CHILD_SUBREAPER``): a process below it whose
  parent dies (a double fork, ``setsid()`` and all) is re-parented to it, never to init, so
  walking ``/proc/PID/task/TID/children`` down from the supervisor finds every descendant;
- where the kernel allows it (root, or a user namespace), the child runs in a fresh PID
  namespace whose init is a small reaper of ours: when it ends, the kernel ends every process
  in the namespace, and nothing inside can see or signal the processes outside;
- when the child exits, says it is done, or breaks a limit, every descendant is killed
  (``SIGKILL``, found again until none is left) and reaped before the outcome is written.

Limits: the time limit (from the child's "P" byte; imports get their own allowance until then),
memory (each process's address space by ``RLIMIT_AS``, and the proportional resident memory of
all of them together, sampled every ``poll_s``), the number of live processes, output size
(``RLIMIT_FSIZE``). If the run that started the supervisor dies, the supervisor hears of it
(``PR_SET_PDEATHSIG``) and ends everything too.
"""
import ctypes
import errno
import json
import os
import resource
import select
import signal
import sys
import time

PR_SET_PDEATHSIG = 1
PR_SET_CHILD_SUBREAPER = 36
CLONE_NEWPID = 0x20000000
PAGE = os.sysconf("SC_PAGE_SIZE")
_libc = ctypes.CDLL(None, use_errno=True)
_stop = []


def _prctl(option, value):
    return _libc.prctl(option, ctypes.c_ulong(value), 0, 0, 0) == 0


def _children(pid):
    """The pids whose parent is ``pid`` (any of its threads)."""
    out = []
    try:
        tids = os.listdir(f"/proc/{pid}/task")
    except OSError:
        return out
    for tid in tids:
        try:
            with open(f"/proc/{pid}/task/{tid}/children") as fh:
                out.extend(int(x) for x in fh.read().split())
        except (OSError, ValueError):
            pass
    return out


def _children_by_scan():
    """pid -> children pids, from every process's stat (kernels without the children files)."""
    kids = {}
    for name in os.listdir("/proc"):
        if not name.isdigit():
            continue
        try:
            with open(f"/proc/{name}/stat") as fh:
                ppid = int(fh.read().rsplit(")", 1)[1].split()[1])
        except (OSError, ValueError, IndexError):
            continue
        kids.setdefault(ppid, []).append(int(name))
    return kids


HAVE_CHILDREN_FILES = os.path.exists(f"/proc/{os.getpid()}/task/{os.getpid()}/children")


def descendants(root):
    """Every process below ``root`` (zombies included)."""
    table = None if HAVE_CHILDREN_FILES else _children_by_scan()
    seen, stack = set(), [root]
    while stack:
        pid = stack.pop()
        for kid in (_children(pid) if table is None else table.get(pid, ())):
            if kid not in seen:
                seen.add(kid)
                stack.append(kid)
    return seen


def _alive(pid):
    """Running (not a zombie, not gone)."""
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().rsplit(")", 1)[1].split()[0] != "Z"
    except (OSError, IndexError):
        return False


def _proc_field(pid, name, key, column):
    """Column ``column`` of the line starting with ``key`` in /proc/PID/NAME, as an int, or None."""
    try:
        with open(f"/proc/{pid}/{name}") as fh:
            for line in fh:
                if line.startswith(key):
                    return int(line.split()[column])
    except (OSError, ValueError, IndexError):
        pass
    return None


def _namespace_pid(pid):
    """The process's id in its own (innermost) PID namespace, or None."""
    return _proc_field(pid, "status", "NSpid:", -1)


def _resident(pid):
    """Bytes of memory the process holds, its shared pages split among their sharers (PSS)."""
    pss_kib = _proc_field(pid, "smaps_rollup", "Pss:", 1)
    if pss_kib is not None:
        return pss_kib * 1024
    try:
        with open(f"/proc/{pid}/statm") as fh:
            return int(fh.read().split()[1]) * PAGE
    except (OSError, ValueError, IndexError):
        return 0


class Reaper:
    """Collects our exited children; remembers the wait status of one of them."""

    def __init__(self):
        self.watched = None
        self.status = None
        self.maxrss = 0

    def reap(self):
        while True:
            try:
                pid, status, usage = os.wait4(-1, os.WNOHANG)
            except ChildProcessError:
                return
            if pid == 0:
                return
            if pid == self.watched:
                self.status = status
                self.maxrss = usage.ru_maxrss * 1024


def kill_all(reaper, rounds=1000):
    """SIGKILL every descendant until none is left, reaping them."""
    me = os.getpid()
    for _ in range(rounds):
        reaper.reap()
        procs = descendants(me)
        if not procs:
            break
        for pid in procs:
            try:
                os.kill(pid, signal.SIGKILL)
            except OSError:
                pass
        time.sleep(0.002)
    reaper.reap()


def _exec_child(cfg, stage_w, log_fd):
    """In the forked child: limits, descriptors, then the child program (never returns)."""
    try:
        _prctl(PR_SET_PDEATHSIG, signal.SIGKILL)
        os.setsid()
        mem = int(cfg["memory_bytes"])
        resource.setrlimit(resource.RLIMIT_AS, (mem, mem))
        resource.setrlimit(resource.RLIMIT_FSIZE, (int(cfg["log_limit_bytes"]),) * 2)
        resource.setrlimit(resource.RLIMIT_CORE, (0, 0))
        null = os.open(os.devnull, os.O_RDONLY)
        os.dup2(null, 0)
        os.dup2(log_fd, 1)
        os.dup2(log_fd, 2)
        os.dup2(stage_w, 3)
        os.closerange(4, 65536)
        argv = [str(a) for a in cfg["argv"]]
        os.execve(argv[0], argv, {str(k): str(v) for k, v in cfg["env"].items()})
    except BaseException as exc:  # noqa: BLE001 - nothing of ours may run on in the child
        os.write(2, f"supervisor: cannot start the child: {exc}\n".encode())
    os._exit(127)


def _namespace_init(cfg, stage_w, log_fd, status_w):
    """PID 1 of the child's namespace: start the child, reap everything, and when the child
    ends report its wait status and leave (the kernel then ends the rest of the namespace)."""
    _prctl(PR_SET_PDEATHSIG, signal.SIGKILL)
    for sig in (signal.SIGTERM, signal.SIGINT, signal.SIGHUP):
        signal.signal(sig, signal.SIG_DFL)
    pid = os.fork()
    if pid == 0:
        os.close(status_w)
        _exec_child(cfg, stage_w, log_fd)
    os.close(stage_w)
    while True:
        try:
            got, status, usage = os.wait4(-1, 0)
        except ChildProcessError:
            os._exit(0)
        except InterruptedError:
            continue
        if got == pid:
            # what else still runs in the namespace, counted now: our leaving ends it at once,
            # before the supervisor could count it from outside
            me = int(os.readlink("/proc/self"))   # our id in the host's numbering, as /proc has it
            left = sum(1 for p in descendants(me) if _alive(p))
            os.write(status_w, json.dumps([status, usage.ru_maxrss * 1024, left]).encode())
            os._exit(0)


def _start(cfg, stage_w, log_fd, reaper):
    """Fork the child (inside a new PID namespace when allowed): (pid to watch, status pipe or
    None, whether a namespace was made)."""
    namespace = bool(cfg.get("namespace", True)) and _libc.unshare(CLONE_NEWPID) == 0
    status_r = status_w = None
    if namespace:
        status_r, status_w = os.pipe()
    pid = os.fork()
    if pid == 0:
        if namespace:
            os.close(status_r)
            _namespace_init(cfg, stage_w, log_fd, status_w)
        _exec_child(cfg, stage_w, log_fd)
    reaper.watched = pid
    if namespace:
        os.close(status_w)
    return pid, status_r, namespace


def _await_exit(reaper, status_r, status, maxrss, within_s):
    """Wait up to ``within_s`` for the child itself to exit: its (wait status, peak RSS,
    processes its namespace's init saw left running)."""
    end = time.monotonic() + within_s
    while status is None and time.monotonic() < end:
        if status_r is not None:
            if select.select([status_r], [], [], 0.01)[0]:
                return _status(os.read(status_r, 256))
        else:
            reaper.reap()
            if reaper.status is not None:
                return reaper.status, reaper.maxrss, 0
            time.sleep(0.005)
    return status, maxrss, 0


class Watch:
    """What the supervisor knows of the child as it runs: its phase (start, ready, plan, done)
    from its stage bytes, how it ended (None while it runs), its wait status, the deadline, the
    peaks of its processes' memory and count."""

    def __init__(self, cfg, t0):
        self.cfg, self.t0 = cfg, t0
        self.deadline = t0 + float(cfg["import_s"])
        self.phase, self.ended, self.t_plan, self.t_end = "start", None, None, None
        self.status = self.maxrss = None
        self.peak_bytes = self.peak_procs = 0
        self.left = 0   # processes the namespace's init saw still running when the child ended

    def stage(self, chunk: bytes, now: float) -> None:
        """The child's stage bytes: R imported, P the timed call starts, D its answer is written."""
        for byte in chunk:
            if byte == ord("R") and self.phase == "start":
                self.phase = "ready"
            elif byte == ord("P") and self.phase in ("start", "ready"):
                self.phase, self.t_plan = "plan", now
                self.deadline = now + float(self.cfg["time_s"])
            elif byte == ord("D") and self.phase != "done":
                self.phase, self.t_end, self.ended = "done", now, "done"

    def exited(self, status, maxrss, left: int = 0) -> None:
        self.status, self.maxrss = status, maxrss
        self.left = max(self.left, left)
        self.ended = self.ended or "exited"

    def scan(self, pid: int, namespace: bool) -> None:
        """Every process below us, their memory summed: ends the run when over a limit."""
        procs = [p for p in descendants(os.getpid()) if _alive(p)]
        if namespace:
            procs = [p for p in procs if p != pid]   # our namespace's init, not the user's
        total = sum(_resident(p) for p in procs)
        self.peak_bytes, self.peak_procs = max(self.peak_bytes, total), max(self.peak_procs, len(procs))
        if total > int(self.cfg["group_memory_bytes"]):
            self.ended = "memory"
        elif len(procs) > int(self.cfg["max_processes"]):
            self.ended = "processes"

    def outcome(self, namespace: bool, left_running: int) -> dict:
        exit_code = sig = None
        if self.status is not None and self.ended in ("exited", "done"):
            if os.WIFEXITED(self.status):
                exit_code = os.WEXITSTATUS(self.status)
            elif os.WIFSIGNALED(self.status):
                sig = os.WTERMSIG(self.status)
        return {"ended": self.ended, "phase": self.phase, "exit_code": exit_code, "signal": sig,
                "namespace": namespace, "wall_s": self.t_end - self.t0,
                "plan_wall_s": None if self.t_plan is None else self.t_end - self.t_plan,
                "peak_bytes": max(self.peak_bytes, int(self.maxrss or 0)), "peak_processes": self.peak_procs,
                "left_running": left_running}


def supervise(cfg, log_fd):
    """Run the child under the limits in ``cfg``; the outcome (a dict)."""
    reaper = Reaper()
    stage_r, stage_w = os.pipe()
    t0 = time.monotonic()
    pid, status_r, namespace = _start(cfg, stage_w, log_fd, reaper)
    os.close(stage_w)
    os.close(log_fd)
    w = Watch(cfg, t0)
    poll = float(cfg.get("poll_s", 0.05))
    fds = [stage_r] + ([status_r] if status_r is not None else [])
    next_scan = t0
    while w.ended is None:
        try:
            ready = select.select(fds, [], [], max(0.0, min(poll, w.deadline - time.monotonic())))[0]
        except InterruptedError:
            ready = []
        now = time.monotonic()
        if stage_r in ready:
            chunk = os.read(stage_r, 64)
            if not chunk:
                fds.remove(stage_r)
            w.stage(chunk, now)
        if status_r is not None and status_r in ready:
            fds.remove(status_r)
            w.exited(*_status(os.read(status_r, 256)))
        reaper.reap()
        if status_r is None and reaper.status is not None:
            w.exited(reaper.status, reaper.maxrss)
        if w.ended is None and _stop:
            w.ended = "stopped"
        elif w.ended is None and now >= w.deadline:
            w.ended = "timeout"
        elif w.ended is None and now >= next_scan:   # a child flooding its stage pipe must not make us scan without pause
            next_scan = now + poll
            w.scan(pid, namespace)
    w.t_end = w.t_end or time.monotonic()
    others = {p for p in descendants(os.getpid()) if _alive(p)} - {pid}
    if namespace:   # the child itself is process 2 of its namespace
        others = {p for p in others if _namespace_pid(p) != 2}
    if w.ended == "done":   # it leaves at once after its answer: give it that moment
        if w.status is None:
            w.exited(*_await_exit(reaper, status_r, w.status, w.maxrss, 1.0))
    kill_all(reaper)
    if w.status is None and status_r is None and reaper.status is not None:
        w.status, w.maxrss = reaper.status, reaper.maxrss
    return w.outcome(namespace, max(len(others), w.left))


def _status(raw: bytes):
    """(wait status, peak RSS, processes still running in the namespace) as our namespace's
    init reports them, or (None, None, 0)."""
    try:
        status, maxrss, left = json.loads(raw.decode())
        return status, maxrss, int(left)
    except (ValueError, TypeError):
        return None, None, 0


def main():
    cfg_fd, out_fd = int(sys.argv[1]), int(sys.argv[2])
    with os.fdopen(cfg_fd, "rb") as fh:
        cfg = json.loads(fh.read().decode())
    # if the run that started us dies, end everything as if stopped
    for sig in (signal.SIGTERM, signal.SIGINT, signal.SIGHUP):
        signal.signal(sig, lambda *_: _stop.append(True))
    _prctl(PR_SET_PDEATHSIG, signal.SIGTERM)
    if os.getppid() != int(cfg["parent_pid"]):
        sys.exit(1)   # the run ended before we could hear of it
    _prctl(PR_SET_CHILD_SUBREAPER, 1)
    log_fd = os.open(cfg["log_path"], os.O_WRONLY | os.O_APPEND | os.O_CREAT | os.O_NOFOLLOW | os.O_CLOEXEC, 0o600)
    try:
        outcome = supervise(cfg, log_fd)
    except OSError as exc:   # e.g. no more processes could be made
        outcome = {"ended": "failed", "message": f"{exc.__class__.__name__}: {exc}"}
    data = json.dumps(outcome).encode()
    while data:
        try:
            data = data[os.write(out_fd, data):]
        except OSError as exc:
            if exc.errno != errno.EINTR:
                break


if __name__ == "__main__":
    main()
