"""Someone else's code (a planner or a collision checker), run in a child process under limits.

A spec is ``FILE.py:NAME`` or ``package.module:NAME``; ``run_child`` runs it (``runner``) under
a supervisor of ours that holds every process it starts to the time, memory and process limits
and ends them all with it (``supervisor``); what it wrote back is untrusted input (``answer``).
What a plug-in can and cannot do is in docs/INTERFACE.md ("What a plug-in can do").
"""
from planners.foreign.runner import IMPORT_ALLOWANCE_S, LOG_LIMIT_BYTES, ChildOutcome, run_child, wait_time
from planners.foreign.spec import (
                                   DEFAULT_MEMORY_LIMIT_BYTES,
                                   MIN_MEMORY_LIMIT_BYTES,
                                   SpecError,
                                   absolute_spec,
                                   check_memory_limit,
                                   check_spec,
                                   effective_memory_limit,
                                   gib,
                                   is_spec,
)

__all__ = ["ChildOutcome", "DEFAULT_MEMORY_LIMIT_BYTES", "IMPORT_ALLOWANCE_S", "LOG_LIMIT_BYTES",
           "MIN_MEMORY_LIMIT_BYTES", "SpecError", "absolute_spec", "check_memory_limit", "check_spec",
           "effective_memory_limit", "gib", "is_spec", "run_child", "wait_time"]
