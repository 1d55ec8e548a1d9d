"""python/udqd/_core.pyi describes the whole Rust module: every function,
class and public method of udqd._core has a stub and every stub exists."""

import ast
from pathlib import Path

import udqd
from udqd import _core

STUB = Path(udqd.__file__).with_name("_core.pyi")


def stub_names():
    out = {}
    for node in ast.parse(STUB.read_text()).body:
        if isinstance(node, ast.ClassDef):
            bases = [b.id for b in node.bases if isinstance(b, ast.Name)]
            out[node.name] = ({m.name for m in node.body if isinstance(m, ast.FunctionDef)}, bases)
        elif isinstance(node, ast.FunctionDef):
            out[node.name] = None
    return out


def test_stub_matches_the_module():
    stub = stub_names()
    real = {k for k in dir(_core) if not k.startswith("_")}
    assert real == set(stub)
    for name, entry in stub.items():
        if entry is None:
            assert callable(getattr(_core, name))
            continue
        methods, bases = entry
        inherited = set().union(*(stub[b][0] for b in bases if b in stub))
        public = {m for m in dir(getattr(_core, name)) if not m.startswith("_")}
        assert public == {m for m in methods | inherited if not m.startswith("_")}, name


def test_package_is_marked_typed():
    assert STUB.with_name("py.typed").exists()
