"""Job specs: expansion, identity, strict validation with field paths, files and paths."""

from __future__ import annotations

import json

import pytest

from lmee_hpc.errors import SpecInvalid
from lmee_hpc.spec import job as jobmod
from lmee_hpc.spec.job import FAMILIES, job_from_data, load_job, parse_text


def J(**kw):
    doc = {"name": "t", "geometry": {"family": "linear", "n": 2}}
    doc.update(kw)
    return job_from_data(doc)[0]


def test_grid_and_zip_expand_as_product():
    job = J(geometry={"family": "horseshoe"},
            sweep={"grid": {"material.mu": [1e5, 2e5]},
                   "zip": {"k2": [1.7, 1.9, 1.9], "theta1": [90, 60, 50], "theta2": [80, 40, 25]}})
    plans = job.expand()
    assert len(plans) == 6
    p = plans[4]
    assert p.params["material.mu"] == 2e5 and p.params["theta1"] == 60 and p.params["k2"] == 1.9
    assert p.scene.geometry.theta2 == 40 and p.scene.material.mu == 2e5
    assert {"k1", "k2", "theta1", "theta2", "periods"} <= set(p.params)  # family parameters
    assert "radius" not in p.params  # shared geometry fields only when swept
    assert len({q.run_id for q in plans}) == 6


def test_bare_and_dotted_geometry_keys_are_the_same_parameter():
    a = J(sweep={"grid": {"k": [1.5, 1.7]}}).expand()
    b = J(sweep={"grid": {"geometry.k": [1.5, 1.7]}}).expand()
    assert [p.run_id for p in a] == [p.run_id for p in b]
    assert a[0].params == {"k": 1.5, "n": 2}


def test_run_id_is_canonical_defaults_do_not_matter():
    a = J(geometry={"family": "linear", "n": 2, "k": 1.7}).expand()[0]
    b = J(geometry={"family": "linear", "n": 2, "k": 1.7, "radius": 1e-3, "margin": 3.0},
          material={"mu": 1e5}, loading={"lambda_max": 2.0}, name="other").expand()[0]
    assert a.run_id == b.run_id
    assert json.loads(a.canonical)["geometry"]["k"] == 1.7


def test_run_id_includes_result_format_version(monkeypatch):
    a = J().expand()[0].run_id
    monkeypatch.setattr(jobmod, "RESULT_FORMAT_VERSION", 999)
    assert J().expand()[0].run_id != a


def test_job_id_changes_with_the_spec_not_with_formatting():
    assert J().job_id() == job_from_data(
        {"geometry": {"n": 2, "family": "linear"}, "name": "t"})[0].job_id()
    assert J().job_id() != J(name="u").job_id()


def test_convergence_levels_divide_h():
    plans = J(mesh={"h": 0.4}, convergence={"levels": 3, "ratio": 2}).expand()
    assert [p.scene.mesh.h for p in plans] == [0.4, 0.2, 0.1]
    assert [p.params["level"] for p in plans] == [0, 1, 2]


def test_nested_levels_refine_one_base_mesh_with_its_rim_cap():
    """Every nested level, level 0 (mesh.refine = 0) included, gets the rim cap of a refined
    mesh, so all levels refine the same base mesh; without a study the cap stays out of the
    canonical JSON (run ids unchanged) unless the mesh is refined."""
    from lmee_hpc.spec.scene import NESTED_RIM_SIZE, MeshOptions

    plans = J(mesh={"h": 0.6}, convergence={"levels": 3, "nested": True}).expand()
    assert [p.scene.mesh.refine for p in plans] == [0, 1, 2]
    assert [p.scene.mesh.rim_size for p in plans] == [NESTED_RIM_SIZE] * 3
    assert [p.params["level"] for p in plans] == [0, 1, 2] and "mesh.rim_size" not in plans[0].params
    assert "rim_size" not in MeshOptions().model_dump(mode="json")
    assert MeshOptions().rim_cap is None and MeshOptions(refine=1).rim_cap == NESTED_RIM_SIZE
    assert MeshOptions(refine=1, rim_size=2.0).rim_cap == 2.0
    kept = J(mesh={"h": 0.6, "rim_size": 0.5}, convergence={"levels": 2, "nested": True}).expand()
    assert [p.scene.mesh.rim_size for p in kept] == [0.5, 0.5]


@pytest.mark.parametrize("geometry", [{"family": "pair"}, {"family": "contact"}])
def test_resistance_bounds_refused_where_the_electrodes_are_not_end_faces(geometry):
    with pytest.raises(SpecInvalid, match="outputs.resistance_bounds"):
        J(geometry=geometry, outputs={"resistance_bounds": True}).expand()


def test_seeds_need_a_stochastic_family():
    with pytest.raises(SpecInvalid, match="seeds: family 'linear' is deterministic"):
        J(seeds=[1, 2])


@pytest.mark.skipif(not any("seed" in c.model_fields for c in FAMILIES.values()),
                    reason="no family with a seed field yet (lmee_hpc/spec/random.py)")
def test_seeds_expand_per_seed():
    fam = next(f for f, c in FAMILIES.items() if "seed" in c.model_fields)
    job = job_from_data({"name": "r", "geometry": {"family": fam}, "seeds": {"count": 3}})[0]
    plans = job.expand()
    assert [p.params["seed"] for p in plans] == [0, 1, 2]


BAD = [
    # (document change, text that must appear in the message)
    ({"geometry": {"family": "linear", "k": 2.1}}, "geometry.k"),
    ({"geometry": {"family": "linear", "k": 0}}, "geometry.k"),
    ({"geometry": {"family": "linear", "n": 0}}, "geometry.n"),
    ({"geometry": {"family": "linear", "n": 2.5}}, "geometry.n"),
    ({"geometry": {"family": "linear", "kk": 1.7}}, "geometry.kk"),
    ({"geometry": {"family": "linear", "k": "1.7"}}, "geometry.k"),
    ({"geometry": {"family": "spiral"}}, "geometry"),
    ({"geometry": {"k": 1.7}}, "geometry"),
    ({"geometry": {"family": "sawtooth", "theta": 95}}, "geometry.theta"),
    ({"geometry": {"family": "horseshoe", "k2": 2.0}}, "geometry.k2"),
    ({"geometry": {"family": "custom", "centres": []}}, "geometry.centres"),
    ({"geometry": {"family": "custom", "centres": [[0, 0]]}}, "geometry.centres[0]"),
    ({"geometry": {"family": "custom", "centres": [[0, 0, 0]], "radii": [1, 2]}}, "radii"),
    ({"geometry": {"family": "pair", "k": 0.1}}, "geometry.k"),
    ({"geometry": {"family": "pair", "k": 0.9, "ratio": 0.5}}, "k > 1.155"),
    ({"loading": {"lambda_max": 0}}, "loading.lambda_max"),
    ({"loading": {"lambda_max": -1.5}}, "loading.lambda_max"),
    ({"loading": {"steps": 0}}, "loading.steps"),
    ({"material": {"mu": -1e5}}, "material.mu"),
    ({"material": {"sigma": float("inf")}}, "material.sigma"),
    ({"material": {"lm_ratio": 0.5}}, "material.lm_ratio"),
    ({"mesh": {"h": 0}}, "mesh.h"),
    ({"solver": {"mechanics": "magic"}}, "solver.mechanics"),
    ({"outputs": {"fields": "yes"}}, "outputs.fields"),
    ({"colour": "red"}, "colour"),
    ({"name": "bad name!"}, "name"),
    ({"sweep": {}}, "empty sweep"),
    ({"sweep": {"grid": {}}}, "empty sweep"),
    ({"sweep": {"grid": {"k": []}}}, "sweep.grid.k: empty list"),
    ({"sweep": {"grid": {"k": [1.5, 1.5]}}}, "duplicate value"),
    ({"sweep": {"grid": {"k": [1.5], "geometry.k": [1.6]}}}, "duplicate sweep key"),
    ({"sweep": {"grid": {"mu": [1e5]}}}, "sweep.grid.mu"),
    ({"sweep": {"grid": {"material.nu": [0.3]}}}, "sweep.grid.material.nu"),
    ({"sweep": {"grid": {"family": ["linear"]}}}, "family cannot be swept"),
    ({"sweep": {"zip": {"k": [1.5, 1.6], "n": [2]}}}, "same length"),
    ({"sweep": {"grid": {"k": [1.5, 2.5]}}}, "run 2 of 2 (k=2.5): geometry.k"),
    ({"sweep": {"grid": {"loading.lambda_max": [1.5, -1]}}}, "loading.lambda_max"),
    ({"sweep": {"grid": {"k": [1.5, "x"]}}}, "geometry.k"),
    ({"seeds": []}, "seeds"),
    ({"max_attempts": 0}, "max_attempts"),
    ({"convergence": {"levels": 1}}, "convergence.levels"),
]


@pytest.mark.parametrize("change,needle", BAD, ids=[f"bad{i}" for i in range(len(BAD))])
def test_bad_spec_names_the_field(change, needle):
    doc = {"name": "t", "geometry": {"family": "linear", "n": 2}}
    doc.update(change)
    with pytest.raises(SpecInvalid) as err:
        job_from_data(doc)[0].expand()
    assert needle in err.value.message, err.value.message


def test_yaml_syntax_error_has_line_number():
    with pytest.raises(SpecInvalid, match="line 3"):
        parse_text("name: t\ngeometry:\n  family: linear: x\n", "x.yaml")


def test_yaml_duplicate_key_is_an_error():
    with pytest.raises(SpecInvalid, match="duplicate key 'k'.*line 3|line 4.*duplicate key 'k'"):
        parse_text("name: t\ngeometry:\n  k: 1.5\n  k: 1.7\n", "x.yaml")


def test_json_spec_and_syntax_error(tmp_path):
    p = tmp_path / "j.json"
    p.write_text(json.dumps({"name": "j", "geometry": {"family": "cylinder"}}))
    assert load_job(p)[0].geometry.family == "cylinder"
    p.write_text('{"name": "j",\n "geometry": }')
    with pytest.raises(SpecInvalid, match="line 2"):
        load_job(p)


def test_top_level_must_be_a_mapping(tmp_path):
    p = tmp_path / "l.yaml"
    p.write_text("- a\n- b\n")
    with pytest.raises(SpecInvalid, match="mapping"):
        load_job(p)


def test_centres_file_relative_to_the_spec(tmp_path):
    (tmp_path / "data").mkdir()
    (tmp_path / "data" / "c.csv").write_text("x,y,z\n0,0,0\n1.7,0,0\n3.4,0,0\n")
    p = tmp_path / "c.yaml"
    p.write_text("name: c\ngeometry:\n  family: custom\n  centres_file: data/c.csv\n")
    job, _ = load_job(p)
    assert job.geometry.centres[2] == (3.4, 0.0, 0.0)


@pytest.mark.parametrize("rel", ["../c.csv", "/etc/passwd", "data/../../c.csv", "~/c.csv"])
def test_escaping_paths_are_rejected(tmp_path, rel):
    d = tmp_path / "spec"
    d.mkdir()
    p = d / "c.yaml"
    p.write_text(f"name: c\ngeometry:\n  family: custom\n  centres_file: '{rel}'\n")
    with pytest.raises(SpecInvalid, match="geometry.centres_file"):
        load_job(p)
    p.write_text(f"name: c\ngeometry:\n  family: linear\noutput_dir: '{rel}'\n")
    with pytest.raises(SpecInvalid, match="output_dir"):
        load_job(p)


def test_output_dir_resolved_against_the_spec_folder(tmp_path):
    p = tmp_path / "o.yaml"
    p.write_text("name: o\ngeometry: {family: linear}\noutput_dir: out/arrays\n")
    _, out = load_job(p)
    assert out == (tmp_path / "out" / "arrays").resolve()


def test_rounded_necks_are_the_default_and_sharp_ones_are_asked_for():
    """Every neck is rounded by default (mesh.neck_fillet = 0.15 R), in every family, steep
    ones included (no refusal at submit: the mesher lowers a rim that cannot exist, neck by
    neck); neck_fillet: 0 asks for the sharp union of spheres and is another run; a_min
    defaults to 0.3 R."""
    job = J(geometry={"family": "sawtooth", "n": 2, "theta": 85.0},
            sweep={"grid": {"mesh.neck_fillet": [0.0, 0.15]}})
    sharp, rounded = job.expand()
    assert sharp.scene.mesh.neck_fillet == 0.0 and rounded.scene.mesh.neck_fillet == 0.15
    assert '"neck_fillet":0.15' in rounded.canonical and '"a_min":0.3' in rounded.canonical
    assert sharp.run_id != rounded.run_id
    default = J(geometry={"family": "sawtooth", "n": 2, "theta": 85.0}).expand()[0]
    assert default.run_id == rounded.run_id
