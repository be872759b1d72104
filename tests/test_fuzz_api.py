"""A schema-driven fuzz of the REST API: schemathesis reads ``/openapi.json`` and sends every
operation generated requests, valid and invalid (seeded, a bounded number per operation).
No request may answer 5xx or raise inside the app. The app is the one ``gpdmgraph serve``
builds, over a tiny real data folder (a run, its bundle and model, the annotation database).
"""

from __future__ import annotations

import os

import pytest
import schemathesis
from app_fixtures import make_data, make_state
from fuzzcount import fixed_constants, record
from hypothesis import HealthCheck, given, settings
from hypothesis.errors import Unsatisfiable
from schemathesis import GenerationMode

from app.api import create_app

EXAMPLES = int(os.environ.get("GPDMGRAPH_FUZZ_EXAMPLES_API", 20))
"""Examples per operation (raise it for a deeper search; the suite keeps it small)."""
HEADERS = {"host": "127.0.0.1:8000"}
STREAMS = ("GET /api/events",)
"""Endless server-sent event streams: a valid request never ends, so they are not fuzzed here
(their refused inputs are tested in test_api_security.py)."""


@pytest.fixture(scope="module", autouse=True)
def same_examples_in_any_process():
    """The same requests whichever tests ran before (see fuzzcount.fixed_constants)."""
    with fixed_constants("app.routers.annotations",
                         "app.routers.jobs", "app.routers.runs", "app.routers.uploads"):
        yield


@pytest.fixture(scope="module")
def api(tmp_path_factory):
    state = make_state(make_data(tmp_path_factory.mktemp("fuzz")))
    app = create_app(state)
    yield app, state
    state.jobs.shutdown()


def _send(app, state, case) -> int:
    try:
        response = case.call(app=app, base_url="http://127.0.0.1:8000", headers=HEADERS)
    except Exception:
        record("api", "traceback")
        raise
    finally:
        for job in state.jobs.list():  # a generated job must not train for minutes
            state.jobs.cancel(job.id)
    status = response.status_code
    record("api", "5xx" if status >= 500 else f"{status // 100}xx")
    assert status < 500, f"{case.method} {case.formatted_path}: {status} {response.text[:300]}"
    return status


def test_no_request_answers_5xx(api):
    """Every operation, valid and invalid requests: never a 5xx, never an exception."""
    app, state = api
    schema = schemathesis.openapi.from_dict(app.openapi())
    failures, tried = [], 0
    for result in schema.get_all_operations():
        operation = result.ok()
        if operation.label in STREAMS:
            continue
        for mode in GenerationMode:

            @settings(max_examples=EXAMPLES, derandomize=True, deadline=None, database=None,
                      suppress_health_check=list(HealthCheck))
            @given(case=operation.as_strategy(generation_mode=mode))
            def fuzz(case) -> None:
                _send(app, state, case)

            try:
                fuzz()
            except Unsatisfiable:  # no invalid request exists (an operation without inputs)
                assert mode is GenerationMode.NEGATIVE, operation.label
            except Exception as exc:  # keep going: report every operation that fails
                failures.append(f"{operation.label} ({mode.value}): {exc}"[:600])
            tried += 1
    assert tried >= 20  # every route of the API was fuzzed
    assert not failures, "\n".join(failures)
