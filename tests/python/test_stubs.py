"""The committed type stubs (python/ddscara/_ddscara.pyi) cover every public name of the extension.

Regenerate them with tools/stubs after changing the bindings."""
from __future__ import annotations

import ast
import pathlib

import ddscara._ddscara as ext

STUB = pathlib.Path(__file__).resolve().parents[2] / "python" / "ddscara" / "_ddscara.pyi"


def stub_names() -> dict[str, set[str]]:
    tree = ast.parse(STUB.read_text())
    names: dict[str, set[str]] = {}
    for node in tree.body:
        if isinstance(node, ast.ClassDef):
            members: set[str] = set()
            for n in node.body:
                if isinstance(n, ast.FunctionDef):
                    members.add(n.name)
                elif isinstance(n, ast.AnnAssign) and isinstance(n.target, ast.Name):
                    members.add(n.target.id)
                elif isinstance(n, ast.Assign):
                    members.update(t.id for t in n.targets if isinstance(t, ast.Name))
            names[node.name] = members
        elif isinstance(node, ast.FunctionDef):
            names[node.name] = set()
        elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            names[node.target.id] = set()
        elif isinstance(node, ast.Assign):
            for t in node.targets:
                if isinstance(t, ast.Name):
                    names[t.id] = set()
    return names


def test_stubs_cover_module() -> None:
    stubs = stub_names()
    public = [n for n in dir(ext) if not n.startswith("_")]
    missing = [n for n in public if n not in stubs]
    assert not missing, f"_ddscara.pyi lacks {missing}: run tools/stubs"
    for name in public:
        obj = getattr(ext, name)
        if isinstance(obj, type) and not issubclass(obj, BaseException):
            members = [m for m in vars(obj) if not m.startswith("_")]
            lacking = [m for m in members if m not in stubs[name]]
            assert not lacking, f"_ddscara.pyi: class {name} lacks {lacking}: run tools/stubs"
