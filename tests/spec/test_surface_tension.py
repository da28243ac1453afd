"""``material.surface_tension`` and ``material.capillary_reference``: strict values, run
identity unchanged at the defaults, the elastocapillary number γ_s/(μR) of a run."""

from __future__ import annotations

import pytest

from lmee_hpc.errors import SpecInvalid
from lmee_hpc.pipeline import elastocapillary_number
from lmee_hpc.spec.job import job_from_data


def J(**kw):
    doc = {"name": "t", "geometry": {"family": "linear", "n": 2}}
    doc.update(kw)
    return job_from_data(doc)[0]


def test_defaults_leave_the_canonical_scene_and_the_ids_as_before():
    plain = J().expand()[0]
    explicit = J(material={"surface_tension": 0.0, "capillary_reference": "preloaded"}).expand()[0]
    assert "surface_tension" not in plain.canonical
    assert "capillary_reference" not in plain.canonical
    assert explicit.run_id == plain.run_id
    assert J(material={"surface_tension": 0.0}).job_id() == J().job_id()


def test_tension_is_part_of_the_run():
    p = J(material={"surface_tension": 0.6}).expand()[0]
    assert '"surface_tension":0.6' in p.canonical
    assert p.run_id != J().expand()[0].run_id
    relaxed = J(material={"surface_tension": 0.6, "capillary_reference": "relaxed"}).expand()[0]
    assert relaxed.run_id != p.run_id


@pytest.mark.parametrize("value", [-0.1, float("nan"), float("inf"), "much"])
def test_bad_tension_is_refused_with_its_path(value):
    with pytest.raises(SpecInvalid, match=r"material\.surface_tension"):
        J(material={"surface_tension": value})


def test_relaxed_reference_needs_a_tension():
    with pytest.raises(SpecInvalid, match="capillary_reference"):
        J(material={"capillary_reference": "relaxed"}).expand()
    # a template may name it when the sweep supplies the tension
    plans = J(material={"capillary_reference": "relaxed"},
              sweep={"grid": {"material.surface_tension": [0.1, 1.0]}}).expand()
    assert [p.scene.material.capillary_reference for p in plans] == ["relaxed"] * 2
    with pytest.raises(SpecInvalid, match=r"material\.capillary_reference"):
        J(material={"surface_tension": 0.6, "capillary_reference": "cured"})


def test_elastocapillary_number_is_tension_over_modulus_and_radius():
    # EGaIn (0.6 N/m) in a 10 kPa silicone, droplets of R = 1 µm: γ_s/(μR) = 60
    p = J(geometry={"family": "linear", "n": 2, "radius": 1e-6},
          material={"surface_tension": 0.6, "mu": 1e4}).expand()[0]
    assert elastocapillary_number(p.scene) == pytest.approx(60.0, rel=1e-12)
    assert elastocapillary_number(J().expand()[0].scene) == 0.0


def test_tension_can_be_swept():
    plans = J(sweep={"grid": {"material.surface_tension": [0.0, 0.1, 1.0]}}).expand()
    assert [p.params["material.surface_tension"] for p in plans] == [0.0, 0.1, 1.0]
    assert plans[0].run_id == J().expand()[0].run_id


def test_network_model_refuses_a_tension():
    # the network model's link laws are calibrated without an interface energy
    with pytest.raises(SpecInvalid, match=r"material\.surface_tension"):
        J(material={"surface_tension": 0.6}, solver={"model": "network"}).expand()
    assert J(solver={"model": "network"}).expand()[0].scene.material.surface_tension == 0.0
