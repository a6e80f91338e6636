"""Layer boundaries: packages meet through public names only (docs/architecture.md).

- No module imports another subpackage's private module (``shared_control.<pkg>._name``).
- The composing packages (``control``, ``experiments``) touch no other object's underscore
  attributes (``obj._field``; ``self._field`` and ``cls._field`` are their own).
- Each layer imports only from the layers above it in the data flow (and ``hdc``, ``data``,
  ``state``, ``errors``); nothing imports ``cli`` or ``experiments`` except the CLI.
- ``state``, which every layer may import, imports nothing of the project but ``errors``.
"""

from __future__ import annotations

import ast
from pathlib import Path

SRC = Path(__file__).resolve().parents[1] / "src" / "shared_control"

#: What each subpackage may import from the project (besides itself, top-level modules, SHARED).
ALLOWED = {
    "hdc": set(),
    "data": {"hdc"},
    "recognition": {"hdc", "data"},
    "intent": {"hdc", "data"},
    "recall": {"hdc", "data"},
    "control": {"hdc", "data", "recognition", "intent", "recall"},
    "sim": {"hdc", "data", "control"},
    "hardware": {"hdc", "data"},
    "live": {"hdc", "data", "control", "sim", "hardware"},
    "device": {"hdc", "data", "recognition", "intent", "recall", "control"},
    "experiments": {"hdc", "data", "recognition", "intent", "recall", "control", "sim",
                    "hardware"},
}

#: Packages every layer may import (like the top-level modules), with all they may import.
SHARED = {"state": {"errors"}}


def _modules():
    for f in sorted(SRC.rglob("*.py")):
        rel = f.relative_to(SRC)
        own = rel.parts[0] if len(rel.parts) > 1 else None
        yield rel, own, ast.parse(f.read_text(encoding="utf-8"))


def _imports(tree):
    for n in ast.walk(tree):
        if isinstance(n, ast.ImportFrom) and n.module == "shared_control":
            for a in n.names:  # from shared_control import hdc
                yield n.lineno, f"shared_control.{a.name}"
        elif isinstance(n, ast.ImportFrom) and n.module:
            yield n.lineno, n.module
        elif isinstance(n, ast.Import):
            for a in n.names:
                yield n.lineno, a.name


def test_no_private_module_of_another_subpackage_is_imported():
    bad = []
    for rel, own, tree in _modules():
        for line, mod in _imports(tree):
            p = mod.split(".")
            if p[0] == "shared_control" and len(p) > 2 and p[1] != own and p[2].startswith("_"):
                bad.append(f"{rel}:{line} imports {mod}")
    assert not bad, "\n".join(bad)


def test_composing_packages_touch_no_other_objects_private_attributes():
    bad = []
    for rel, own, tree in _modules():
        if own not in ("control", "experiments"):
            continue
        for n in ast.walk(tree):
            if (isinstance(n, ast.Attribute) and n.attr.startswith("_")
                    and not n.attr.startswith("__")
                    and not (isinstance(n.value, ast.Name) and n.value.id in ("self", "cls"))):
                bad.append(f"{rel}:{n.lineno} touches .{n.attr}")
    assert not bad, "\n".join(bad)


def test_layers_import_only_the_layers_above_them():
    bad = []
    for rel, own, tree in _modules():
        if own in (None, "cli"):  # top-level modules and the CLI compose every layer
            continue
        for line, mod in _imports(tree):
            p = mod.split(".")
            if p[0] != "shared_control" or len(p) < 2 or p[1] == own:
                continue
            target = p[1]
            if target in ("cli", "experiments") and own != "experiments":
                bad.append(f"{rel}:{line} imports {mod}")
            elif target in ALLOWED and target not in ALLOWED.get(own, set()):
                bad.append(f"{rel}:{line} imports {mod} ({own} may use {sorted(ALLOWED[own])})")
    assert not bad, "\n".join(bad)


def test_shared_packages_import_nothing_but_what_they_may():
    bad = []
    for rel, own, tree in _modules():
        if own not in SHARED:
            continue
        for n in ast.walk(tree):
            if isinstance(n, ast.ImportFrom) and n.level:
                bad.append(f"{rel}:{n.lineno} relative import (write it absolute, as checked here)")
        for line, mod in _imports(tree):
            p = mod.split(".")
            if p[0] == "shared_control" and (len(p) < 2 or p[1] not in SHARED[own] | {own}):
                bad.append(f"{rel}:{line} imports {mod} ({own} may use {sorted(SHARED[own])})")
    assert not bad, "\n".join(bad)
