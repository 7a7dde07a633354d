"""The stubs of the compiled core (``visrhc/_core.pyi``) name everything the binding exports,
and ship beside it with the PEP 561 marker."""

import ast
import inspect
from pathlib import Path

import visrhc
from visrhc import _core

PACKAGE = Path(visrhc.__file__).parent


def stub_names() -> tuple[set[str], dict[str, set[str]]]:
    tree = ast.parse((PACKAGE / "_core.pyi").read_text())
    top: set[str] = set()
    members: dict[str, set[str]] = {}
    for node in tree.body:
        if isinstance(node, ast.ClassDef):
            top.add(node.name)
            members[node.name] = {n.name for n in node.body if isinstance(n, ast.FunctionDef)} | {
                n.target.id for n in node.body if isinstance(n, ast.AnnAssign) and isinstance(n.target, ast.Name)}
        elif isinstance(node, ast.FunctionDef):
            top.add(node.name)
        elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            top.add(node.target.id)
        elif isinstance(node, ast.ImportFrom):
            top.update(a.asname or a.name for a in node.names if a.asname)
    return top, members


def test_the_stubs_name_every_export_of_the_binding() -> None:
    top, members = stub_names()
    exported = {n for n in dir(_core) if not n.startswith("_")}
    assert exported <= top, f"missing from _core.pyi: {sorted(exported - top)}"
    assert top <= exported, f"in _core.pyi but not exported: {sorted(top - exported)}"
    for name in exported:
        obj = getattr(_core, name)
        if inspect.isclass(obj) and obj.__module__ == "visrhc._core":
            public = {a for a in vars(obj) if not a.startswith("_")}
            assert public <= members[name], f"{name}: missing {sorted(public - members[name])}"


def test_the_type_marker_ships_beside_the_stubs() -> None:
    assert (PACKAGE / "py.typed").is_file()
