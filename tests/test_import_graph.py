"""The packages' import graph has no cycle, counting every import statement at any depth: an
import moved into a function still closes a cycle, it only hides it until that function runs.
Reference: the graph read from the sources with ast (not by importing them), and Tarjan's
strongly connected components; a cycle is a component of more than one module."""
import ast
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
PACKAGES = {"scout_model": "codegen/scout_model", "scout_codegen": "codegen/scout_codegen",
            "scout_hil": "hil_sim/scout_hil", "scout_host": "host/scout_host",
            "scout_bench": "hil_sim/scout_bench"}


def modules() -> dict[str, Path]:
    out = {}
    for top, rel in PACKAGES.items():
        root = REPO / rel
        for p in sorted(root.rglob("*.py")):
            parts = p.relative_to(root).with_suffix("").parts
            out[".".join((top,) + parts).removesuffix(".__init__")] = p
    return out


def imports_of(name: str, path: Path, mods) -> set[str]:
    """The project modules `name` imports: `from pkg import sub` counts as sub when sub is a
    module, else as pkg (whose __init__ must then be loaded first)."""
    pkg = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
    deps = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = pkg.split(".")[: len(pkg.split(".")) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            for a in node.names:
                if f"{target}.{a.name}" in mods:
                    deps.add(f"{target}.{a.name}")
                elif target in mods:
                    deps.add(target)
        elif isinstance(node, ast.Import):
            deps.update(a.name for a in node.names if a.name in mods)
    deps.discard(name)
    return deps


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    index, low, stack, on, out = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_the_checker_finds_a_cycle():
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert cycles({"a": {"b"}, "b": set()}) == []


def test_no_import_cycles():
    mods = modules()
    assert len(mods) > 50
    graph = {m: imports_of(m, p, mods) for m, p in mods.items()}
    assert cycles(graph) == []


# The data's path, as packages: each imports only those before it. The model knows no emitter,
# simulator or host; the simulator knows no host; only the measurements (scout_bench) see all.
LAYERS = ["scout_model", "scout_codegen", "scout_hil", "scout_host", "scout_bench"]


def upward_imports(graph: dict[str, set[str]]) -> list[str]:
    rank = {p: i for i, p in enumerate(LAYERS)}
    top = lambda m: m.split(".")[0]
    return sorted(f"{m} -> {d}" for m, deps in graph.items() for d in deps
                  if rank[top(d)] > rank[top(m)])


def test_the_layer_checker_finds_an_upward_import():
    assert upward_imports({"scout_hil.sim": {"scout_host.link"}, "scout_host.cli": {"scout_hil"}}) \
        == ["scout_hil.sim -> scout_host.link"]


def test_packages_depend_one_way():
    mods = modules()
    assert set(PACKAGES) == set(LAYERS)
    assert upward_imports({m: imports_of(m, p, mods) for m, p in mods.items()}) == []
