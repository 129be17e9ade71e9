"""Recorded runs one after another in one process (a Dask worker's life): one Meshcat per
thread, cleared between runs, each recording the same as one made in a new Meshcat."""

from __future__ import annotations

import base64
import re
import threading

import pytest
from pydrake.geometry import Meshcat, MeshcatParams

from redres.diagrams.config import Config, load_config
from redres.diagrams.run import simulate
from redres.experiments.trace_job import recording_meshcat, run_trace
from redres.models import model_path

pytestmark = pytest.mark.slow

_UUID = rb"[0-9a-f]{8}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{12}"


def _commands(html: str) -> list[bytes]:
    """The Meshcat commands a recording's page replays, each object's UUID masked (a
    Meshcat numbers its objects; two Meshcats that drew the same scene differ there)."""
    return [
        re.sub(_UUID, b"UUID", base64.b64decode(c))
        for c in re.findall(r'base64,([A-Za-z0-9+/=]+)"', html)
    ]


def _short(config: Config) -> Config:
    config.simulation.duration = 0.3
    return config


def test_recorded_runs_share_one_meshcat_and_record_as_a_new_one_would(tmp_path):
    meshcat = recording_meshcat()
    assert recording_meshcat() is meshcat
    # The obstacle demo draws under every root of the scene: the visualizer's, the
    # task's (curve, tool path) and the witness segments'.
    (tmp_path / "demo").mkdir()
    run_trace(_short(load_config(model_path("obstacle_demo.yaml"))), tmp_path / "demo")
    demo = _commands((tmp_path / "demo" / "recording.html").read_text())
    assert any(b"/collision/witness" in c for c in demo)
    (tmp_path / "default").mkdir()
    run_trace(_short(Config()), tmp_path / "default")
    assert recording_meshcat() is meshcat
    after = _commands((tmp_path / "default" / "recording.html").read_text())
    new = simulate(_short(Config()), meshcat=Meshcat(MeshcatParams(host="localhost")))
    assert after == _commands(new.recording_html)
    assert not any(b"/collision/witness" in c for c in after)


def test_each_thread_records_in_its_own_meshcat():
    """A worker with several threads runs several recordings at once: never in one
    Meshcat. (A Meshcat is used, and freed, only in the thread that made it: Drake
    aborts otherwise.)"""
    here = recording_meshcat()
    there = []

    def other_thread():
        meshcat = recording_meshcat()
        there.append((meshcat is recording_meshcat(), meshcat.port()))

    thread = threading.Thread(target=other_thread)
    thread.start()
    thread.join()
    same_in_its_thread, port = there[0]
    assert same_in_its_thread
    assert port != here.port()
