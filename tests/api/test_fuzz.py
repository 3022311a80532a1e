"""Schemathesis over every operation of the API, on a database holding a small finished
run: no input may give a server error, and every answer must match the OpenAPI schema.

Bounded and seeded (``derandomize``: the same examples every time, a few per operation, so
it runs in about a minute), in-process over ASGI. Positive and negative examples both:
negative ones are what a careless or hostile client sends (wrong types, out-of-range
values, junk bodies).
"""

from __future__ import annotations

import itertools
from collections.abc import Iterator
from pathlib import Path

import pytest
import schemathesis
from fastapi import FastAPI
from fastapi.testclient import TestClient
from hypothesis import HealthCheck, given, settings
from hypothesis.errors import Unsatisfiable
from schemathesis.checks import not_a_server_error
from schemathesis.specs.openapi.checks import content_type_conformance, response_schema_conformance

from robofarm import db
from robofarm.api import create_app
from robofarm.api.media import MediaStore
from robofarm.worker.render import View
from tests.api.conftest import drive_all, launch

pytestmark = pytest.mark.slow

EXAMPLES = 12
"""Examples per operation: about a minute in all here, most of it the pictures."""


@pytest.fixture(scope="module")
def app(tmp_path_factory: pytest.TempPathFactory) -> Iterator[FastAPI]:
    """The API over a SQLite file with one finished TINY run (robots 0-11)."""
    folder: Path = tmp_path_factory.mktemp("fuzz")
    url = f"sqlite:///{folder / 'fuzz.sqlite'}"
    store = MediaStore(
        directory=folder / "media",
        still=View(width=64, height=48),
        video=View(width=64, height=48, fps=5.0),
    )
    application = create_app(database_url=url, media=store)
    with TestClient(application) as client:
        launch(client)
        engine = db.make_engine(url)
        assert drive_all(db.session_factory(engine)) == 1
        engine.dispose()
        yield application


def test_no_input_gives_a_server_error_or_breaks_the_schema(app: FastAPI) -> None:
    schema = schemathesis.openapi.from_asgi("/openapi.json", app)
    operations = [result.ok() for result in schema.get_all_operations()]
    assert len(operations) >= 12
    failures: list[str] = []
    for operation, mode in itertools.product(operations, list(schemathesis.GenerationMode)):

        @given(case=operation.as_strategy(generation_mode=mode))
        @settings(
            max_examples=EXAMPLES,
            derandomize=True,
            deadline=None,
            database=None,
            suppress_health_check=list(HealthCheck),
        )
        def check(case: schemathesis.Case) -> None:
            case.call_and_validate(
                checks=[not_a_server_error, response_schema_conformance, content_type_conformance]
            )

        try:
            check()
        except Unsatisfiable:  # nothing to negate: an operation without parameters
            assert mode is schemathesis.GenerationMode.NEGATIVE, operation.label
        except AssertionError as error:  # schemathesis reports a failed check this way
            failures.append(f"{operation.label} ({mode.value}): {str(error).strip()[:2000]}")
    assert not failures, "\n\n".join(failures)
