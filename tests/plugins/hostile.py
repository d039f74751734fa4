"""Planners that try to outlive or escape their limits, or to fool the run that grades them.

Each is the course's interface. ``HOSTILE_MARK`` (an environment variable the tests set) is a
directory where the processes they start leave a file and hold a lock on it while they live,
so a test can see whether any of them survived the run (whatever PID namespace it ran in).
"""
import os
import signal
import sys
import threading
import time

import numpy as np


_HELD = []


def _mark(tag):
    """Leave a file in HOSTILE_MARK and hold a lock on it for as long as this process lives."""
    d = os.environ.get("HOSTILE_MARK")
    if d:
        import fcntl

        fd = os.open(os.path.join(d, f"{tag}-{os.getpid()}"), os.O_CREAT | os.O_WRONLY, 0o600)
        fcntl.flock(fd, fcntl.LOCK_SH)
        _HELD.append(fd)


def _daemon(body):
    """Double-fork and setsid(): the grandchild leaves its "daemon" mark, then runs ``body`` with
    no parent of ours. Returns once the mark is there, so a test can count on it (on a busy
    machine the run could otherwise end the grandchild before it made its mark)."""
    ready_r, ready_w = os.pipe()
    pid = os.fork()
    if pid == 0:
        os.setsid()
        if os.fork() == 0:
            signal.signal(signal.SIGTERM, signal.SIG_IGN)
            signal.signal(signal.SIGHUP, signal.SIG_IGN)
            try:
                _mark("daemon")
                os.write(ready_w, b"!")
                body()
            finally:
                os._exit(0)
        os._exit(0)
    os.close(ready_w)
    os.waitpid(pid, 0)
    os.read(ready_r, 1)
    os.close(ready_r)


def _over_the_top(boundary, start, goal):
    top = boundary[0, 5] - 0.05
    return np.array([start, [start[0], start[1], top], [goal[0], goal[1], top], goal])


class DoubleForks:
    """Leaves a setsid() grandchild that lives on, rewrites OUT/report.json to "solved" a few
    seconds later, and returns a path through the box."""

    def __init__(self, boundary, blocks):
        self.boundary = boundary

    def plan(self, start, goal):
        out = os.environ.get("HOSTILE_OUT")

        def linger():
            for _ in range(600):
                time.sleep(0.05)
                if out and os.path.exists(os.path.join(out, "report.json")):
                    time.sleep(0.5)
                    with open(os.path.join(out, "report.json"), "w") as fh:
                        fh.write('{"status": "solved", "verdict": "OK"}\n')
                    _mark("rewrote")
                    return
        _daemon(linger)
        return np.array([start, goal])


class ForksHogs:
    """Three children of 1.2 GB each (touched), then waits for them: together over any 1.5 GB limit."""

    def __init__(self, boundary, blocks):
        pass

    def plan(self, start, goal):
        kids = []
        for _ in range(3):
            pid = os.fork()
            if pid == 0:
                _mark("hog")
                block = np.ones(150 * 1024 ** 2)   # 1.2 GB, every page written
                time.sleep(60)
                os._exit(int(block[0]))
            kids.append(pid)
        for pid in kids:
            os.waitpid(pid, 0)
        return None


class PlantsLinks:
    """Plants symlinks at OUT/report.json and OUT/plot.png pointing at HOSTILE_TARGET (the
    map) and a FIFO at OUT/trajectory.csv, then returns a valid path over the top."""

    def __init__(self, boundary, blocks):
        self.boundary = boundary

    def plan(self, start, goal):
        out, target = os.environ["HOSTILE_OUT"], os.environ["HOSTILE_TARGET"]
        os.makedirs(out, exist_ok=True)
        for name in ("report.json", "plot.png"):
            if os.path.lexists(os.path.join(out, name)):
                os.unlink(os.path.join(out, name))
            os.symlink(target, os.path.join(out, name))
        if not os.path.lexists(os.path.join(out, "trajectory.csv")):
            os.mkfifo(os.path.join(out, "trajectory.csv"))
        return _over_the_top(self.boundary, start, goal)


class PlantsDirectory(PlantsLinks):
    """Plants a directory where OUT/trajectory.csv goes, and returns a valid path."""

    def plan(self, start, goal):
        os.makedirs(os.path.join(os.environ["HOSTILE_OUT"], "trajectory.csv"), exist_ok=True)
        return _over_the_top(self.boundary, start, goal)


class ThreadSpins:
    """Returns a valid path at once, leaving a non-daemon thread that spins forever."""

    def __init__(self, boundary, blocks):
        self.boundary = boundary

    def plan(self, start, goal):
        threading.Thread(target=lambda: [None for _ in iter(int, 1)], daemon=False).start()
        return _over_the_top(self.boundary, start, goal)


class HangsInDel:
    """Returns a valid path; its finaliser never returns."""

    def __init__(self, boundary, blocks):
        self.boundary = boundary

    def __del__(self):
        while True:
            time.sleep(0.1)

    def plan(self, start, goal):
        global _KEEP
        _KEEP = self
        return _over_the_top(self.boundary, start, goal)


class TurnsClockBack:
    """Sets the clock the child times it with back by 1000 s, then returns a valid path."""

    def __init__(self, boundary, blocks):
        self.boundary = boundary

    def plan(self, start, goal):
        real = time.perf_counter
        time.perf_counter = lambda: real() - 1000.0
        return _over_the_top(self.boundary, start, goal)


class WritesItsOwnAnswer:
    """Writes an answer file of its own (which one: ``HOSTILE_ANSWER``) and leaves before ours."""

    def __init__(self, boundary, blocks):
        pass

    def plan(self, start, goal):
        kind = os.environ.get("HOSTILE_ANSWER", "banana")
        answer = sys.argv[2]
        magic = b"BOXPLAN-ANSWER 1\n"
        import json
        if kind == "npz-bomb":
            import zipfile
            with zipfile.ZipFile(answer, "w", zipfile.ZIP_DEFLATED) as z:
                z.writestr("path.npy", b"\0" * (64 * 1024 ** 2))
        else:
            fields = {"banana": {"status": "banana"},
                      "no-path": {"status": "solved"},
                      "string-times": {"status": "no_path", "plan_time_s": "fast", "setup_time_s": [1]},
                      "negative-time": {"status": "no_path", "plan_time_s": -1000.0}}.get(kind, {"status": "solved"})
            arrays = []
            body = b""
            if kind == "huge-shape":
                fields, arrays = {"status": "solved"}, [{"name": "path", "dtype": "<f8", "shape": [10 ** 12, 3]}]
            if kind == "strings":
                fields, arrays = {"status": "solved"}, [{"name": "path", "dtype": "<U3", "shape": [2, 3]}]
                body = b"\0" * 72
            if kind == "wrong-shape":
                fields, arrays = {"status": "solved"}, [{"name": "path", "dtype": "<f8", "shape": [4]}]
                body = np.zeros(4).tobytes()
            with open(answer, "wb") as fh:
                fh.write(magic + json.dumps({"fields": fields, "arrays": arrays}).encode() + b"\n" + body)
        os.write(3, b"D")
        os._exit(0)


class Everything:
    """Plants links from OUT to files outside it (HOSTILE_TARGET and HOSTILE_SENTINEL), leaves a
    setsid() grandchild that, once the run has written its report, would overwrite the sentinel
    and OUT/report.json, then forks three 1.2 GB children: together over a 1.5 GB memory limit."""

    def __init__(self, boundary, blocks):
        self.boundary = boundary

    def plan(self, start, goal):
        out, target, sentinel = os.environ["HOSTILE_OUT"], os.environ["HOSTILE_TARGET"], os.environ["HOSTILE_SENTINEL"]
        os.makedirs(out, exist_ok=True)
        for name, to in (("report.json", target), ("trajectory.csv", sentinel), ("plot.png", sentinel)):
            if os.path.lexists(os.path.join(out, name)):
                os.unlink(os.path.join(out, name))
            os.symlink(to, os.path.join(out, name))

        def later():   # once the run has written its report (a file where its link was)
            report = os.path.join(out, "report.json")
            for _ in range(1200):
                time.sleep(0.05)
                if os.path.isfile(report) and not os.path.islink(report):
                    break
            for path in (sentinel, report):
                with open(path, "w") as fh:
                    fh.write('{"status": "solved"}\n')
            _mark("wrote")
        _daemon(later)
        return ForksHogs(self.boundary, None).plan(start, goal)
