"""The child process that runs someone else's code (a planner or a collision checker).

Started by ``planners/foreign/supervisor.py`` as ``python child.py REQUEST.npz ANSWER PARTIAL``
with file descriptor 3 open for writing. It imports nothing of ours (only the standard library
and NumPy), so a user's module named ``maps`` or ``planners`` is theirs, and a crash here
cannot touch the parent's state. It writes one byte to descriptor 3 when the user's module is
imported ("R"), one when the timed call starts ("P") and one when its answer is written ("D");
then it leaves at once (``os._exit``), so threads the user's code left spinning or a
``__del__`` that hangs cannot hold the run.

The answer (``ANSWER``) is ``MAGIC``, one line of JSON ``{"fields": {...}, "arrays": [{"name",
"dtype", "shape"}, ...]}`` and the arrays' bytes in that order; the parent reads it as untrusted
input (``planners.foreign.answer``). Fields: ``status`` (solved, no_path, error, memory,
interface), ``message`` (one line), ``plan_time_s``, ``setup_time_s``; arrays: ``path`` (K, 3)
for a planner, ``answers`` (int8) for a checker, whose answers also stream into ``PARTIAL``
(one byte a case) as they come, so a checker stopped at its time limit still has its findings.
"""
import importlib
import importlib.util
import inspect
import json
import os
import sys
import time
import traceback


def _signal(fd, byte):
    try:
        os.write(fd, byte)
    except OSError:
        pass


def _load(spec, planner_dir):
    """(the named object, a description of it) or raises LookupError with a one-line reason."""
    target, _, name = spec.rpartition(":")
    if target.endswith(".py"):
        path = os.path.abspath(target)
        sys.path[0] = os.path.dirname(path)   # as `python FILE.py` would set it
        mod_name = os.path.splitext(os.path.basename(path))[0]
        module_spec = importlib.util.spec_from_file_location(mod_name, path)
        if module_spec is None:
            raise LookupError(f"{target}: cannot be imported as a Python file")
        module = importlib.util.module_from_spec(module_spec)
        sys.modules[mod_name] = module
        module_spec.loader.exec_module(module)
    else:
        sys.path[0] = os.getcwd()               # as `python -m` would set it
        try:
            module = importlib.import_module(target)
        except ModuleNotFoundError as exc:
            if exc.name and (target == exc.name or target.startswith(exc.name + ".")):
                raise LookupError(f"no module named {target!r}") from None
            raise
    if not hasattr(module, name):
        public = [n for n in dir(module) if not n.startswith("_")]
        raise LookupError(f"{target} has no {name!r} (it defines: {', '.join(public)[:200] or 'nothing'})")
    return getattr(module, name)


def _arity_ok(func, count):
    try:
        inspect.signature(func).bind(*range(count))
        return True
    except TypeError:
        return False
    except ValueError:   # no signature (a builtin): let the call decide
        return True


def _describe(obj):
    kind = type(obj).__name__
    return f"a {kind}" if not inspect.isclass(obj) else f"class {obj.__name__}"


def _as_array(value, np):
    if value is None:
        return None
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise TypeError(f"plan() returned {type(value).__name__}, not an array of numbers ({exc})") from None
    return arr


MAGIC = b"BOXPLAN-ANSWER 1\n"
STAGE_FD = 3


def write_answer(path, fields, arrays, np):
    """The answer file: MAGIC, a JSON header line, then the arrays' bytes."""
    arrays = {k: np.ascontiguousarray(v) for k, v in arrays.items()}
    header = {"fields": fields,
              "arrays": [{"name": k, "dtype": a.dtype.str, "shape": list(a.shape)} for k, a in arrays.items()]}
    with open(path, "wb") as fh:
        fh.write(MAGIC)
        fh.write(json.dumps(header, default=str).encode() + b"\n")
        for a in arrays.values():
            fh.write(a.tobytes())


def main():
    request, answer_path, partial_path = sys.argv[1], sys.argv[2], sys.argv[3]
    import numpy as np

    req = dict(np.load(request, allow_pickle=False))
    spec = str(req["spec"])
    mode = str(req["mode"])
    out = {"status": "error", "message": "", "plan_time_s": 0.0, "setup_time_s": 0.0}
    arrays = {}

    def finish():
        try:
            write_answer(answer_path, out, arrays, np)
        finally:
            _signal(STAGE_FD, b"D")
            os._exit(0)   # no interpreter shutdown: the user's threads and finalisers cannot hold us

    try:
        obj = _load(spec, None)
    except LookupError as exc:
        out.update(status="interface", message=str(exc))
        finish()
    except MemoryError:
        out.update(status="memory", message="ran out of memory while importing")
        traceback.print_exc()
        finish()
    except BaseException as exc:  # the user's module failed on import
        traceback.print_exc()
        out.update(status="error", message=_last_line(exc, "importing"))
        finish()
    _signal(STAGE_FD, b"R")
    seed = int(req["seed"])
    np.random.seed(seed % 2**32)
    import random

    random.seed(seed)
    try:
        if mode in ("planner", "probe"):
            _plan(obj, req, out, arrays, np)
        else:
            _check(obj, req, out, arrays, partial_path, np)
    except _Interface as exc:
        out.update(status="interface", message=str(exc))
    except MemoryError:
        traceback.print_exc()
        out.update(status="memory", message="MemoryError: the call ran out of memory")
    except BaseException as exc:
        traceback.print_exc()
        out.update(status="error", message=_last_line(exc, "planning" if mode == "planner" else "checking"))
    try:
        sys.stdout.flush()
        sys.stderr.flush()
    except BaseException:  # noqa: BLE001 - the user's code may have closed or replaced them
        pass
    finish()


class _Interface(Exception):
    """The named object does not have the interface asked for."""


def _last_line(exc, when):
    text = "".join(traceback.format_exception_only(type(exc), exc)).strip().splitlines()
    return f"{text[-1] if text else type(exc).__name__} (while {when})"


def _planner_kind(obj):
    """"class" or "function" for an object with the course's interface; raises _Interface."""
    if inspect.isclass(obj):
        if not _arity_ok(obj, 2):
            raise _Interface(f"{obj.__name__} is a class, but {obj.__name__}(boundary, blocks) does not fit its "
                             f"constructor {inspect.signature(obj)}")
        if not callable(getattr(obj, "plan", None)):
            raise _Interface(f"class {obj.__name__} has no plan(start, goal) method")
        return "class"
    if callable(obj):
        if not _arity_ok(obj, 4):
            raise _Interface(f"{getattr(obj, '__name__', obj)!s} is a function, but it does not take "
                             f"(boundary, blocks, start, goal): {inspect.signature(obj)}")
        return "function"
    raise _Interface(f"found {_describe(obj)}, not a planner class (NAME(boundary, blocks).plan(start, goal)) "
                     f"or function (NAME(boundary, blocks, start, goal))")


def _plan(obj, req, out, arrays, np):
    boundary, blocks, start, goal = req["boundary"], req["blocks"], req["start"], req["goal"]
    kind = _planner_kind(obj)
    if str(req["mode"]) == "probe":
        out.update(status="solved", message=kind)
        return
    if kind == "class":
        t0 = time.perf_counter()
        _signal(STAGE_FD, b"P")
        instance = obj(boundary, blocks)
        t1 = time.perf_counter()
        path = instance.plan(start, goal)
        t2 = time.perf_counter()
        out["setup_time_s"], out["plan_time_s"] = t1 - t0, t2 - t1
    else:
        _signal(STAGE_FD, b"P")
        t1 = time.perf_counter()
        path = obj(boundary, blocks, start, goal)
        out["plan_time_s"] = time.perf_counter() - t1
    arr = _as_array(path, np)
    if arr is None or arr.size == 0:
        out.update(status="no_path", message="plan() returned " + ("None" if arr is None else "an empty path"))
        return
    if arr.ndim != 2 or arr.shape[1] != 3:
        out.update(status="error", message=f"plan() returned an array of shape {arr.shape}, not (K, 3)")
        return
    limit = int(req["max_points"])
    if len(arr) > limit:
        out.update(status="error", message=f"plan() returned {len(arr)} points: {len(arr)} points is more than the "
                                           f"{limit} a path may have (its vertices need not be its samples: a "
                                           "straight stretch needs only its two ends)")
        return
    out["status"] = "solved"
    arrays["path"] = arr


def _truth(value, np):
    """1 (true), 0 (false), or -2: not a truth value (None, an array of several, a __bool__ that raises)."""
    if value is None:
        return -2
    try:
        if np.ndim(value) == 0:
            value = np.asarray(value).item()
        if value is None or not isinstance(value, (bool, int, float, np.bool_, np.integer, np.floating)):
            return -2
        return 1 if bool(value) else 0
    except Exception:  # noqa: BLE001 - whatever the object does, it is not an answer
        return -2


def _check(obj, req, out, arrays, partial_path, np):
    """Call a segment-vs-box checker on every case; record what it returned (1 true, 0 false,
    -1 raised, -2 returned something that is not a truth value), streaming each answer into
    ``partial_path`` as it comes."""
    if not callable(obj) or inspect.isclass(obj):
        raise _Interface(f"found {_describe(obj)}, not a function FUNC(p0, p1, box_or_boxes)")
    if not _arity_ok(obj, 3):
        raise _Interface(f"{getattr(obj, '__name__', obj)!s} does not take (p0, p1, box_or_boxes): "
                         f"{inspect.signature(obj)}")
    try:
        out["parameters"] = list(inspect.signature(obj).parameters)[:3]
    except (TypeError, ValueError):
        out["parameters"] = []
    p0, p1, boxes, first = req["p0"], req["p1"], req["boxes"], req["first"]
    n = len(p0)
    answers = np.full(n, -1, dtype=np.int8)
    errors = []
    many = str(req["signature"]) == "segment-boxes"
    partial = open(partial_path, "wb", buffering=0)
    flushed, last_flush = 0, time.perf_counter()
    _signal(STAGE_FD, b"P")
    t0 = time.perf_counter()
    for i in range(n):
        arg = boxes[first[i]:first[i + 1]] if many else boxes[first[i]]
        try:
            value = obj(p0[i].copy(), p1[i].copy(), arg.copy())
        except MemoryError:
            raise
        except Exception as exc:  # noqa: BLE001 - a checker raising on a case is a finding
            if len(errors) < 3:
                errors.append(f"case {i}: {_last_line(exc, 'checking')}")
                traceback.print_exc()
            value = _RAISED
        answers[i] = -1 if value is _RAISED else _truth(value, np)
        now = time.perf_counter()
        if now - last_flush > 0.2:
            partial.write(answers[flushed:i + 1].tobytes())
            flushed, last_flush = i + 1, now
    partial.write(answers[flushed:].tobytes())
    partial.close()
    out["plan_time_s"] = time.perf_counter() - t0
    out.update(status="solved", message="; ".join(errors))
    arrays["answers"] = answers


_RAISED = object()


if __name__ == "__main__":
    main()
