"""The engine's version: its release and a digest of its code.

Settled beds and finished runs are cached under keys that include :data:`ENGINE_VERSION`, so
the digest must change whenever the engine may compute something else. It covers the syntax
trees of the engine's modules without their docstrings (edits to comments, docstrings or
layout keep it; any edit to code changes it) and the compiler's floating-point flags
(``jit.FASTMATH``, which SOILBIN_STRICT_MATH changes).
"""
import ast
import hashlib
from pathlib import Path

from .jit import FASTMATH

RELEASE = "0.2.0"

_HERE = Path(__file__).resolve().parent
_DOCUMENTED = (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)


def _without_docstrings(tree):
    """``tree`` (an ``ast.Module``) with the docstrings of the module, its classes and its
    functions removed, in place."""
    for node in ast.walk(tree):
        if isinstance(node, _DOCUMENTED) and node.body:
            first = node.body[0]
            if (isinstance(first, ast.Expr) and isinstance(first.value, ast.Constant)
                    and isinstance(first.value.value, str)):
                node.body = node.body[1:] or [ast.Pass()]
    return tree


def code_digest(folder=_HERE):
    """SHA-256 (hex) of the ``*.py`` modules in ``folder`` and its sub-packages without
    docstrings and comments, and of ``jit.FASTMATH``."""
    folder = Path(folder)
    h = hashlib.sha256(repr(sorted(FASTMATH)).encode())
    for path in sorted(folder.rglob("*.py"), key=lambda p: p.relative_to(folder).parts):
        h.update(path.relative_to(folder).as_posix().encode())
        h.update(ast.dump(_without_docstrings(ast.parse(path.read_bytes()))).encode())
    return h.hexdigest()


CODE_DIGEST = code_digest()  # once per process: the modules are parsed
ENGINE_VERSION = f"{RELEASE}+{CODE_DIGEST[:12]}"
