"""``robofarm bench learn-reference``'s pipe to bayes_opt, without bayes_opt.

The server runs in the reference venv, started by its file path; these tests start it with
this interpreter instead, which is enough to check that the path is right, the protocol's
stop and error answers, and that the server imports nothing of robofarm (the reference
venv has no robofarm to import).
"""

from __future__ import annotations

import ast
import sys

import pytest

from robofarm.bench import learnref


def test_the_server_file_sits_beside_its_client() -> None:
    assert learnref.SERVER.is_file()
    assert learnref.SERVER.parent.name == "bench"


def test_the_server_imports_nothing_of_robofarm() -> None:
    tree = ast.parse(learnref.SERVER.read_text(encoding="utf-8"))
    names = [
        alias.name
        for node in ast.walk(tree)
        if isinstance(node, ast.Import)
        for alias in node.names
    ] + [node.module or "" for node in ast.walk(tree) if isinstance(node, ast.ImportFrom)]
    assert names and not [name for name in names if name.split(".")[0] == "robofarm"]


def test_the_server_starts_stops_and_refuses_a_message_out_of_order() -> None:
    with learnref.ReferenceServer(python=sys.executable):
        pass  # close() sends stop and waits for the exit
    server = learnref.ReferenceServer(python=sys.executable)
    with pytest.raises(learnref.ReferenceFailed, match="unexpected message"):
        server.tell([0.5], 1.0)  # tell before start
    server.close()


def test_a_python_that_is_not_executable_is_refused() -> None:
    with pytest.raises(ValueError, match="reference_python"):
        learnref.ReferenceServer(python="/nonexistent/python")
