"""Every example in jobs/ validates and expands; the committed JSON Schema is current."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from lmee_hpc.spec.job import FAMILIES, job_schema, load_job

REPO = Path(__file__).resolve().parents[2]
EXAMPLES = sorted((REPO / "jobs").glob("*.yaml")) + sorted((REPO / "jobs").glob("*.json"))


@pytest.mark.parametrize("path", EXAMPLES, ids=[p.name for p in EXAMPLES])
def test_example_spec_is_valid(path):
    job, _ = load_job(path)
    plans = job.expand()
    assert plans, path


def test_one_example_per_family():
    have = {load_job(p)[0].geometry.family for p in EXAMPLES}
    wanted = {"cylinder", "linear", "sawtooth", "horseshoe", "rectangular", "diamond",
              "tetrahedral", "pentahedral", "custom"}
    assert wanted <= have
    assert set(FAMILIES) >= wanted


def test_demo_is_small():
    job, _ = load_job(REPO / "jobs" / "demo.yaml")
    plans = job.expand()
    assert len(plans) <= 4
    assert all(p.scene.loading.steps <= 5 and p.scene.mesh.h >= 0.5 for p in plans)


def test_committed_schema_is_current():
    committed = REPO / "schemas" / "jobspec.schema.json"
    assert committed.exists(), "run `lmee schema` and commit schemas/jobspec.schema.json"
    current = json.dumps(job_schema(), indent=2, sort_keys=True, ensure_ascii=False) + "\n"
    assert committed.read_text(encoding="utf-8") == current, \
        "schemas/jobspec.schema.json is stale: run `lmee schema` and commit it"
