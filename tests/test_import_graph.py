"""The package's import graph has no cycles and no library module reaches into a command module.

A cycle makes import order matter and hides which module owns a concept; a library module importing a
command module drags argparse front doors (and their ``sys.argv`` handling) into library code. Both are
read straight off the source with ``ast``, every import counted, those inside functions included (only
``if TYPE_CHECKING:`` blocks are left out: they never run). Library modules also keep the folders in one
order (envs -> experts -> data -> policies -> gail -> evaluation -> ...): no two sub-packages import
each other, however indirectly.
"""

import ast
from pathlib import Path

import cogail_lerobot

PACKAGE = "cogail_lerobot"
ROOT = Path(cogail_lerobot.__file__).parent

# Argparse front doors, each with a `main(argv)`: they parse a command line and call library code, and
# nothing but another front door imports them.
COMMAND_MODULES = {
    "cogail_lerobot.cli": "the `cogail` entry point, dispatching to every sub-command",
    "cogail_lerobot.demo": "`cogail demo`, the train-evaluate-watch walkthrough",
    "cogail_lerobot.hub": "`cogail push` / `cogail pull` front door around the hub helpers",
    "cogail_lerobot.data.commands": "`cogail data ...` sub-commands",
    "cogail_lerobot.evaluation.commands": "`cogail eval` sub-commands",
    "cogail_lerobot.evaluation.protocols": "`cogail eval <protocol>` dispatcher over the protocol table",
    "cogail_lerobot.evaluation.partner": "`cogail eval partner`",
    "cogail_lerobot.evaluation.strategy_switch": "`cogail eval strategy-switch`",
    "cogail_lerobot.role_detection.protocol": "`cogail eval role-switch`",
    "cogail_lerobot.gail.commands": "`cogail train` front door",
    "cogail_lerobot.humans.commands": "`cogail record` / `cogail play`",
    "cogail_lerobot.reproduce.commands": "`cogail reproduce`",
    "cogail_lerobot.role_detection.commands": "`cogail role-detector ...`, `cogail eval role-switch`",
    "cogail_lerobot.viz.commands": "`cogail viz ...` sub-commands",
}


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


# The package root is left out of the folder graph: importing it only registers the env and policy types,
# which any module may need.
KNOWN_PACKAGE_CYCLES: dict[frozenset[str], str] = {
    frozenset({"cogail_lerobot.data", "cogail_lerobot.experts"}): (
        "the demonstrators build data.episode.Episode records, while data.recipes runs the demonstrators"
    ),
}
"""Folder cycles not yet broken, each with what creates it."""


def _modules() -> dict[str, Path]:
    return {_module_name(path): path for path in sorted(ROOT.rglob("*.py"))}


def _runtime_nodes(tree: ast.AST) -> list[ast.AST]:
    """Every node but those under ``if TYPE_CHECKING:``: an annotation-only import never runs."""
    nodes = []
    pending = [tree]
    while pending:
        node = pending.pop()
        nodes.append(node)
        if isinstance(node, ast.If) and ast.unparse(node.test) in ("TYPE_CHECKING", "typing.TYPE_CHECKING"):
            pending.extend(node.orelse)
        else:
            pending.extend(ast.iter_child_nodes(node))
    return nodes


def _imports(name: str, path: Path, modules: dict[str, Path]) -> set[str]:
    """Every package module ``name`` imports, ``from x import y`` counted as ``x.y`` when y is a module."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found = set()
    for node in _runtime_nodes(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.Import):
            targets = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join(anchor + ([base] if base else []))
            targets = [
                f"{base}.{alias.name}" if f"{base}.{alias.name}" in modules else base for alias in node.names
            ]
        else:
            continue
        for target in targets:
            # `import a.b.c` depends on a.b.c; a name that is not a module falls back to its nearest module.
            while target and target not in modules:
                target = target.rpartition(".")[0]
            if target == PACKAGE or target.startswith(PACKAGE + "."):
                found.add(target)
    return found


def _graph() -> dict[str, set[str]]:
    modules = _modules()
    return {name: _imports(name, path, modules) for name, path in modules.items()}


def _components(graph: dict[str, set[str]]) -> list[list[str]]:
    """Tarjan's strongly connected components, iterative so deep chains cannot hit the recursion limit."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    components = []
    for root in graph:
        if root in index:
            continue
        work = [(root, iter(sorted(graph[root])))]
        index[root] = low[root] = len(index)
        stack.append(root)
        on_stack.add(root)
        while work:
            node, edges = work[-1]
            for target in edges:
                if target not in index:
                    index[target] = low[target] = len(index)
                    stack.append(target)
                    on_stack.add(target)
                    work.append((target, iter(sorted(graph[target]))))
                    break
                if target in on_stack:
                    low[node] = min(low[node], index[target])
            else:
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[node])
                if low[node] == index[node]:
                    component = []
                    while True:
                        member = stack.pop()
                        on_stack.discard(member)
                        component.append(member)
                        if member == node:
                            break
                    components.append(sorted(component))
    return components


def test_command_modules_exist():
    assert set(COMMAND_MODULES) <= set(_modules())


def test_no_import_cycles():
    graph = _graph()
    cycles = [component for component in _components(graph) if len(component) > 1]
    self_imports = [name for name, targets in graph.items() if name in targets]
    report = [
        " <-> ".join(component)
        + "\n    "
        + "\n    ".join(
            f"{name} -> {target}" for name in component for target in sorted(graph[name] & set(component))
        )
        for component in cycles
    ]
    assert not cycles, "import cycles:\n" + "\n".join(report)
    assert not self_imports, f"modules importing themselves: {self_imports}"


def test_library_modules_do_not_import_command_modules():
    offenders = [
        f"{name} -> {target}"
        for name, targets in sorted(_graph().items())
        if name not in COMMAND_MODULES
        for target in sorted(targets & set(COMMAND_MODULES))
    ]
    assert not offenders, "library modules importing command modules:\n" + "\n".join(offenders)


def test_sub_packages_do_not_import_each_other_in_a_cycle():
    edges: dict[tuple[str, str], list[str]] = {}
    folders: dict[str, set[str]] = {}
    for name, targets in _graph().items():
        if name in COMMAND_MODULES or name == PACKAGE:
            continue
        folder = ".".join(name.split(".")[:2])
        folders.setdefault(folder, set())
        for target in targets - {PACKAGE}:
            other = ".".join(target.split(".")[:2])
            if other != folder:
                folders[folder].add(other)
                edges.setdefault((folder, other), []).append(f"{name} -> {target}")
    for targets in list(folders.values()):
        for target in targets:
            folders.setdefault(target, set())
    cycles = {frozenset(component): component for component in _components(folders) if len(component) > 1}
    report = [
        " <-> ".join(component)
        + "\n    "
        + "\n    ".join(
            line
            for (source, target), lines in sorted(edges.items())
            if source in component and target in component
            for line in lines
        )
        for key, component in cycles.items()
        if key not in KNOWN_PACKAGE_CYCLES
    ]
    assert not report, "sub-packages importing each other:\n" + "\n".join(report)
    assert set(KNOWN_PACKAGE_CYCLES) <= set(cycles), "a known folder cycle is gone: drop it from the list"
