"""``outputs.error_estimate``: strict values, run identity unchanged at the default, dropped
from the levels of a convergence study (the study wins)."""

from __future__ import annotations

import pytest

from lmee_hpc.errors import SpecInvalid
from lmee_hpc.spec.job import job_from_data


def J(**kw):
    doc = {"name": "t", "geometry": {"family": "linear", "n": 2}}
    doc.update(kw)
    return job_from_data(doc)[0]


def test_default_leaves_the_canonical_scene_and_the_ids_as_before():
    plain = J().expand()[0]
    explicit = J(outputs={"error_estimate": "none"}).expand()[0]
    assert "error_estimate" not in plain.canonical
    assert explicit.run_id == plain.run_id
    assert J(outputs={"error_estimate": "none"}).job_id() == J().job_id()


def test_two_level_is_part_of_the_run():
    p = J(outputs={"error_estimate": "two_level"}).expand()[0]
    assert p.scene.outputs.error_estimate == "two_level"
    assert '"error_estimate":"two_level"' in p.canonical
    assert p.run_id != J().expand()[0].run_id


def test_unknown_method_is_refused_with_its_path():
    with pytest.raises(SpecInvalid, match=r"outputs\.error_estimate"):
        J(outputs={"error_estimate": "three_level"})


def test_convergence_study_ignores_two_level():
    conv = {"levels": 3, "ratio": 2.0}
    asked = J(outputs={"error_estimate": "two_level"}, convergence=conv).expand()
    plain = J(convergence=conv).expand()
    assert [p.scene.outputs.error_estimate for p in asked] == ["none"] * 3
    assert [p.run_id for p in asked] == [p.run_id for p in plain]
