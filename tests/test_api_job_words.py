"""A job started from the jobs page is refused, or fails, in the page's words: the form field the
user filled, not the command line's flags. Before, a track job of a one-GPDM model with method
graph started and failed saying ``--method graph needs a model trained with --method graph``,
a bundle without truth.npz failed asking for ``--init-pose``, an AMC without its ASF asked for
``--skeleton ASF``, and a frame range past a take's end failed after the job started."""

from __future__ import annotations

import shutil
import time
from pathlib import Path

import pytest
from app_fixtures import BUNDLE_ID, HOST, MODEL, PORT, make_data, make_state
from fastapi.testclient import TestClient

from app.api import create_app
from app.job_kinds import job_kinds, web_words
from app.jobs import JobKind, JobManager
from gpdmgraph import datasets
from gpdmgraph.errors import InputError
from gpdmgraph.graph import dynamics_for
from gpdmgraph.graph.io import load_model


@pytest.fixture(scope="module")
def made(tmp_path_factory) -> Path:
    data = make_data(tmp_path_factory.mktemp("made"))
    shutil.copytree(data / BUNDLE_ID, data / "bundles/own")
    (data / "bundles/own/truth.npz").unlink()  # your own video: no truth
    shutil.copy(datasets.path("07_05"), data / "lonely_07.amc")  # no 07.asf beside it
    return data


@pytest.fixture()
def client(made: Path):
    state = make_state(made)
    with TestClient(create_app(state), base_url=f"http://{HOST}:{PORT}") as test_client:
        yield test_client
    state.jobs.shutdown()


def _refused(client: TestClient, kind: str, params: dict) -> dict:
    answer = client.post("/api/jobs", json={"kind": kind, "params": params})
    assert answer.status_code == 422, answer.text
    assert client.get("/api/jobs").json() == []  # nothing started
    (error,) = answer.json()["detail"]
    assert "--" not in error["msg"].replace("--init-pose", ""), error
    return error


@pytest.mark.parametrize("method", ["graph", "switching"])
def test_a_graph_method_on_a_one_gpdm_model_is_refused_under_method(client, method) -> None:
    error = _refused(client, "track", {"bundle": BUNDLE_ID, "model": MODEL, "method": method})
    assert error["loc"] == ["body", "params", "method"]
    assert error["msg"] == (f"method '{method}' needs a model learned with method 'graph'; "
                            f"{MODEL} is one GPDM: choose method 'gpdm', or a graph model")


def test_a_bundle_without_truth_says_the_form_cannot_give_the_first_pose(client) -> None:
    error = _refused(client, "track", {"bundle": "bundles/own", "model": MODEL,
                                       "method": "gpdm"})
    assert error["loc"] == ["body", "params", "bundle"]
    assert error["msg"].startswith("bundles/own has no truth.npz (your own video): the filter "
                                   "needs the first frame's pose, which this form cannot give")
    error = _refused(client, "track", {"bundle": "bundles/own", "method": "truth"})
    assert error["loc"] == ["body", "params", "method"]
    assert error["msg"] == ("method 'truth' replays the capture's true poses, and bundles/own "
                            "has no truth.npz")


@pytest.mark.parametrize("kind, mocap", [("render", "07_05"), ("train", ["07_05"])])
def test_frames_past_the_take_are_refused_under_frames(client, kind, mocap) -> None:
    error = _refused(client, kind, {"mocap": mocap, "frames": "200:900"})
    assert error["loc"] == ["body", "params", "frames"]
    assert error["msg"] == "frames 200:900 are outside 07_05's 1:259 (at 60 fps)"
    error = _refused(client, kind, {"mocap": mocap, "frames": "200:300", "fps": 30})
    assert error["msg"] == "frames 200:300 are outside 07_05's 1:130 (at 30 fps)"


def test_an_amc_without_its_asf_says_where_to_put_it(client) -> None:
    error = _refused(client, "render", {"mocap": "lonely_07.amc"})
    assert error["loc"] == ["body", "params", "mocap"]
    assert error["msg"] == ("lonely_07.amc: no skeleton found beside it (looked for lonely.asf, "
                            "lonely_07.asf); put its .asf beside it in the data folder")


def test_the_right_method_and_range_still_start(client) -> None:
    answer = client.post("/api/jobs", json={"kind": "track", "params": {
        "bundle": BUNDLE_ID, "model": MODEL, "method": "gpdm", "particles": 10,
        "out": "runs/words.run.npz"}})
    assert answer.status_code == 202, answer.text
    answer = client.post("/api/jobs", json={"kind": "render", "params": {
        "mocap": "07_05", "frames": "250:259", "out": "bundles/end"}})
    assert answer.status_code == 202, answer.text


def test_a_failed_jobs_error_names_fields_not_flags(made: Path) -> None:
    """What a job still fails with after the checks is worded for the page: the library's own
    message for a wrong model, and a flag that is a field of the form."""
    with pytest.raises(InputError) as caught:
        dynamics_for(load_model(made / MODEL), "graph")
    words = web_words(str(caught.value), made, {"method", "model", "frames"})
    assert words == ("method graph needs a model trained with method graph; this model is a "
                     "single GPDM (use method gpdm)")
    assert web_words(f"{made}/lonely_07.amc: --frames must look like A:B", made,
                     {"frames"}) == "lonely_07.amc: frames must look like A:B"
    assert web_words("--particles 5", made, {"frames"}) == "--particles 5"  # not a field

    def fail(_params, _report):
        raise InputError(f"{made / 'x.bvh'}:3: --frames must look like A:B")
    kinds = job_kinds(made)
    manager = JobManager({"render": JobKind("r", kinds["render"].params, fail,
                                            words=kinds["render"].words)})
    job = manager.start("render", {"mocap": "07_05", "out": "bundles/never"})
    for _ in range(200):
        if manager.snapshot(job.id)["state"] == "failed":
            break
        time.sleep(0.02)
    manager.shutdown()
    assert manager.snapshot(job.id)["error"] == "x.bvh:3: frames must look like A:B"
