"""The house, read from the sources with ast (function-level and relative imports included, with
or without the leading ``beltlab.``): imports point one way (experiments → integrators and derive;
derive → rheology; integrators and rheology import none of the others), no module imports one
that imports it back, and no module uses another module's private name."""

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).parents[1]
PACKAGES = ("rheology", "derive", "integrators", "experiments")
ALLOWED = {"rheology": set(), "derive": {"rheology"}, "integrators": set(),
           "experiments": {"derive", "integrators"}}


def modules() -> dict[str, Path]:
    out = {}
    for pkg in PACKAGES:
        for path in (ROOT / pkg).rglob("*.py"):
            if "generated" not in path.parts:
                out[".".join(path.relative_to(ROOT).with_suffix("").parts).removesuffix(".__init__")] = path
    return out


MODULES = modules()


def imported(name: str, path: Path):
    """(module, imported name or None) for every import in the file, names without ``beltlab.``."""
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            for a in node.names:
                yield a.name.removeprefix("beltlab."), None
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                parts = name.split(".")
                keep = len(parts) - node.level + (path.name == "__init__.py")
                mod = ".".join(parts[:keep] + ([node.module] if node.module else []))
            else:
                mod = (node.module or "").removeprefix("beltlab.")
                if mod == "beltlab":
                    mod = ""
            for a in node.names:
                yield (f"{mod}.{a.name}".lstrip("."), None) if f"{mod}.{a.name}".lstrip(".") in MODULES \
                    else (mod, a.name)


GRAPH = {name: {m for m, _ in imported(name, path) if m in MODULES and m != name}
         for name, path in MODULES.items()}


def test_the_reader_sees_the_imports():
    """A reader that misses the ``beltlab.`` prefix would pass every rule below."""
    assert "integrators" in GRAPH["experiments.runs.run"]
    settings, run = GRAPH["experiments.scenario.settings"], GRAPH["experiments.runs.run"]
    assert "derive.kernels" in settings or any(m.startswith("derive") for m in settings | run)


def test_imports_point_one_way():
    upward = [(a, b) for a, deps in GRAPH.items() for b in deps
              if b.split(".")[0] != a.split(".")[0] and b.split(".")[0] not in ALLOWED[a.split(".")[0]]]
    assert not upward, upward


# experiments' subpackages, in the order their imports point (each imports only those before it)
ROLES = ("scenario", "model", "runs", "plots", "studies", "interface")


def test_experiments_subpackages_import_in_their_order():
    """scenario ← model ← runs ← plots ← studies ← interface: no module imports one of a later
    role (the scenario is data; what it gives the ring is built in the model)."""
    def role(module):
        parts = module.split(".")
        return ROLES.index(parts[1]) if len(parts) > 2 and parts[0] == "experiments" and parts[1] in ROLES \
            else None

    seen = set()
    for name, deps in GRAPH.items():
        for dep in deps:
            if role(name) is not None and role(dep) is not None and role(dep) > role(name):
                seen.add((name, dep))
    assert seen == set()
    assert all(role(m) is not None for m in MODULES if m.startswith("experiments.") and m.count(".") > 1
               and m.split(".")[1] not in ("configs", "cases"))


def test_no_import_cycles():
    # a module importing its own package's __init__ (a re-export) is not a cycle of the modules
    graph = {a: {b for b in deps if not a.startswith(b + ".")} for a, deps in GRAPH.items()}
    state, cycles = {}, []

    def visit(node, stack):
        state[node] = "open"
        for nxt in graph.get(node, ()):
            if state.get(nxt) == "open":
                cycles.append(stack[stack.index(nxt):] + [nxt])
            elif nxt not in state:
                visit(nxt, stack + [nxt])
        state[node] = "done"

    for node in sorted(graph):
        if node not in state:
            visit(node, [node])
    assert not cycles, cycles


@pytest.mark.parametrize("name", sorted(MODULES))
def test_private_names_stay_private(name):
    used = sorted(f"{m}.{n}" for m, n in imported(name, MODULES[name])
                  if n and n.startswith("_") and not n.startswith("__") and m in MODULES and m != name)
    assert not used, used


# the words, also inside identifiers (``_resistance``, ``drive_terms``); not ``driver`` or ``beltlab``
BELT_WORDS = r"(?<![a-z])(drive(?!r)|driven|take-?up|takeup|pulley|belt(?!lab)|strand|tension|resistance)"


def test_integrators_know_no_belts():
    """No file of ``integrators/`` names a drive, take-up, pulley, belt, strand, tension or
    resistance, in code or prose: the steppers know only the parts a system supplies (and the
    reader sees a word that is there)."""
    import re

    pattern = re.compile(BELT_WORDS, re.IGNORECASE)
    assert all(pattern.search(w) for w in ("the drive's force", "_resistance", "drive_terms", "Tension"))
    assert not pattern.search("beltlab.integrators.driver derived")
    found = [f"{path.relative_to(ROOT)}:{i}: {line.strip()}"
             for path in sorted((ROOT / "integrators").rglob("*.py"))
             for i, line in enumerate(path.read_text().splitlines(), 1) if pattern.search(line)]
    assert not found, "\n".join(found)


def test_no_function_of_the_integrators_takes_more_than_twelve_parameters():
    """The steppers take their arguments in groups (tuples of the state, the rows, the friction,
    the stage's coefficients, ...), not as dozens of arrays."""
    long = [f"{path.name}:{node.lineno} {node.name}"
            for path in sorted((ROOT / "integrators").rglob("*.py"))
            for node in ast.walk(ast.parse(path.read_text()))
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef)
            and len(node.args.posonlyargs) + len(node.args.args) + len(node.args.kwonlyargs) > 12]
    assert not long, long
