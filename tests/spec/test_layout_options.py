"""``geometry.electrodes`` and the horseshoe's ``link_order`` / ``halves``: part of a run when
set, invisible (ids unchanged) at their defaults, refused where they mean nothing."""

from __future__ import annotations

import pytest

from lmee_hpc.errors import SpecInvalid
from lmee_hpc.spec.job import job_from_data


def J(geometry=None, **kw):
    doc = {"name": "t", "geometry": {"family": "horseshoe", **(geometry or {})}}
    doc.update(kw)
    return job_from_data(doc)[0]


def test_defaults_leave_the_canonical_scene_and_the_ids_as_before():
    plain = J().expand()[0]
    explicit = J({"electrodes": "faces", "link_order": "ABCD", "halves": "mirrored"}).expand()[0]
    for key in ("electrodes", "link_order", "halves"):
        assert key not in plain.canonical
        assert key not in plain.params
    assert explicit.run_id == plain.run_id


@pytest.mark.parametrize("option", [{"electrodes": "end_droplets"}, {"link_order": "BACD"},
                                    {"halves": "repeated"}])
def test_each_option_is_part_of_the_run(option):
    run = J(option).expand()[0]
    (key, value), = option.items()
    assert f'"{key}":"{value}"' in run.canonical
    assert run.params[key] == value
    assert run.run_id != J().expand()[0].run_id


def test_electrodes_on_every_path_family():
    for family in ("linear", "sawtooth", "rectangular", "diamond", "tetrahedral", "pentahedral"):
        doc = {"name": "t", "geometry": {"family": family, "electrodes": "end_droplets"}}
        assert job_from_data(doc)[0].expand()[0].scene.geometry.electrodes == "end_droplets"


@pytest.mark.parametrize("family", ["cylinder", "custom", "random", "pair"])
def test_families_without_a_path_refuse_electrodes(family):
    geometry = {"family": family, "electrodes": "end_droplets"}
    if family == "custom":
        geometry["centres"] = [[0, 0, 0], [1.7, 0, 0]]
    with pytest.raises(SpecInvalid, match=r"geometry\.electrodes"):
        job_from_data({"name": "t", "geometry": geometry})


@pytest.mark.parametrize("order", ["ABC", "ABCC", "ABCDE", "abcd"])
def test_link_order_must_be_a_permutation(order):
    with pytest.raises(SpecInvalid, match=r"geometry\.link_order.*permutation"):
        J({"link_order": order})


def test_the_network_model_refuses_end_droplet_terminals():
    with pytest.raises(SpecInvalid, match=r"geometry\.electrodes.*network"):
        J({"electrodes": "end_droplets"}, solver={"model": "network"}).expand()


def test_end_droplet_terminals_have_no_dual_bound():
    with pytest.raises(SpecInvalid, match=r"outputs\.resistance_bounds.*end_droplets"):
        J({"electrodes": "end_droplets"}, outputs={"resistance_bounds": True}).expand()
