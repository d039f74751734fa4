"""A planner parameter that is also a command-line option, declared once in its dataclass.

``cli(default, "weight", "help ...")`` is a dataclass field whose metadata says so: the flag
(``--weight``), its help text and what kind of value it takes (number, count, bytes). The
registry reads it (``Entry.options``), and ``sim.cli`` makes the flags of every registered
planner from it; the dataclass's own ``__post_init__`` checks the value.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field


@dataclass(frozen=True)
class CliParam:
    """``flag`` without the dashes; ``help``; ``kind``: number, count or bytes."""

    flag: str
    help: str
    kind: str = "number"


def cli(default, flag: str, help: str, kind: str = "number") -> dataclasses.Field:
    """A parameter field given on the command line as ``--flag``."""
    return field(default=default, metadata={"cli": CliParam(flag, help, kind)})


def cli_params(params_cls) -> dict[str, tuple[str, CliParam, object]]:
    """flag -> (field name, its CliParam, its default) of a parameter dataclass."""
    return {f.metadata["cli"].flag: (f.name, f.metadata["cli"], f.default)
            for f in dataclasses.fields(params_cls) if "cli" in f.metadata}
