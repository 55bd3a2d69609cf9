"""Campaign specs, draws, rows and summaries, without running a simulation (core tier)."""
from __future__ import annotations

import math

import numpy as np
import pyarrow as pa
import pytest

from emff_system.campaign import report
from emff_system.campaign.spec import (CampaignError, Nominal, Spec, SpecError, check_against, draw, from_toml, make,
                                       reachable, seed_of)
from emff_system.campaign.store import Store
from orbit_plant.formation import PAPER_INERTIA, paper_targets

N = 5


def nominal(mass=(200.0,) * N) -> Nominal:
    return Nominal(r_d=paper_targets(), sigma_d=np.zeros((N, 3)), mass=np.array(mass),
                   inertia=np.repeat(PAPER_INERTIA[None], N, axis=0), r0=paper_targets() + 0.001,
                   v0=np.zeros((N, 3)))


def array(values: dict, name: str, shape) -> np.ndarray:
    out = np.full(shape, np.nan)
    for key, value in values.items():
        if key.startswith(name + "["):
            index = tuple(int(i) - 1 for i in key[len(name) + 1:-1].split(","))
            out[index] = value
    return out


def test_draws_are_uniform_about_the_targets_with_the_centre_of_mass_kept():
    nom = nominal()
    spec = Spec(position=0.01, velocity=1e-4, attitude=0.01, rate=1e-3)
    values = draw(spec, nom, 3)["plant"]
    r0, v0 = array(values, "r0", (N, 3)), array(values, "v0", (N, 3))
    assert np.abs(r0 - nom.r_d).max() <= 0.02 and np.abs(r0 - nom.r_d).max() > 0.005
    assert r0.sum(axis=0) == pytest.approx(np.zeros(3), abs=1e-12)
    with_mass = draw(Spec(position=0.01, velocity=1e-4, mass=0.1), nominal((200.0, 210, 190, 200, 205)), 3)["plant"]
    mass = array(with_mass, "mass", (N,))
    assert np.all(np.abs(mass / np.array([200.0, 210, 190, 200, 205]) - 1) <= 0.1)
    r0, v0 = array(with_mass, "r0", (N, 3)), array(with_mass, "v0", (N, 3))
    assert mass @ r0 == pytest.approx(np.zeros(3), abs=1e-10)    # centre of mass (true masses) at 0
    assert mass @ v0 == pytest.approx(np.zeros(3), abs=1e-12)    # no linear momentum
    sigma0, omega0 = array(values, "sigma0", (N, 3)), array(values, "omega0", (N, 3))
    assert np.abs(sigma0).max() <= 0.01 and np.abs(omega0).max() <= 1e-3
    assert draw(spec, nom, 3) == draw(spec, nom, 3)                # deterministic
    assert draw(spec, nom, 4) != draw(spec, nom, 3)


def test_a_mass_error_alone_recentres_the_scenarios_start_and_moves_satellite_1s_reachable_target():
    nom = nominal()
    values = draw(Spec(mass=0.05), nom, 0)["plant"]
    mass, r0 = array(values, "mass", (N,)), array(values, "r0", (N, 3))
    assert mass @ r0 == pytest.approx(np.zeros(3), abs=1e-10)
    target = reachable(nom.r_d, mass)
    assert mass @ target == pytest.approx(np.zeros(3), abs=1e-10)
    assert np.array_equal(target[1:], nom.r_d[1:]) and np.abs(target[0] - nom.r_d[0]).max() > 0.01
    # the scenario's start (every satellite 1 mm off r_d along each axis), satellite 1 moved with its
    # target, then re-centred: the reachable targets themselves
    assert np.abs(r0 - target).max() == pytest.approx(0.0, abs=1e-12)
    spread = array(draw(Spec(mass=0.05, position=0.01), nom, 0)["plant"], "r0", (N, 3))
    assert np.abs(spread - target).max() <= 0.02   # drawn about the reachable targets
    assert np.allclose(reachable(nom.r_d, nom.mass), nom.r_d, atol=1e-12)   # the model's masses: r_d itself


def test_dispersions_and_explicit_values_of_one_parameter_are_refused():
    for values in ({"mass": 0.1, "set": {"plant.mass[1]": 210.0}}, {"position": 0.01, "grid": {"plant.r0[1,1]": [1, 2]}},
                   {"mass": 0.1, "vary": {"plant.v0[2,1]": [0, 1e-3]}},
                   {"ac_frequency": [10, 20], "set": {"plant.ac_frequency": 25.0}}):
        with pytest.raises(SpecError, match="dispersion sets it"):
            make(values)
    make({"attitude": 0.01, "set": {"plant.mass[1]": 210.0}})   # no dispersion sets it: left to the SSP check
    make({"position": 0.01, "set": {"plant.v0[1,1]": 0.0}})


def test_inertia_errors_that_could_make_no_rigid_body_are_refused():
    nom = nominal()
    assert nom.inertia_limit() == pytest.approx(80 / 348)   # 134 (1 + e) <= 107 (1 - e) * 2
    check_against(Spec(inertia=0.2), nom)
    with pytest.raises(SpecError, match="at most 0.23"):
        check_against(Spec(inertia=0.3), nom)
    nom.inertia[2, 0, 1] = nom.inertia[2, 1, 0] = 3.0
    with pytest.raises(SpecError, match="need diagonal model inertias"):
        check_against(Spec(inertia=0.1), nom)


def test_inertia_error_scales_the_principal_moments_and_stays_symmetric():
    spec = Spec(inertia=0.2)
    values = draw(spec, nominal(), 0)["plant"]
    assert len(values) == 3 * N   # the diagonal model's non-zero elements only
    for j in range(N):
        ratio = np.array([values[f"inertia[{j + 1},{k},{k}]"] / PAPER_INERTIA[k - 1, k - 1] for k in (1, 2, 3)])
        assert np.all(np.abs(ratio - 1) <= 0.2)
    full = nominal()
    full.inertia[:, 0, 1] = full.inertia[:, 1, 0] = 5.0
    J = array(draw(spec, full, 0)["plant"], "inertia", (N, 3, 3))
    assert np.array_equal(np.isnan(J), full.inertia == 0)   # set where the model's element is not 0
    J = np.nan_to_num(J)
    assert np.array_equal(J, J.transpose(0, 2, 1)) and np.all(np.linalg.eigvalsh(J) > 0)


def test_undispersed_quantities_are_not_set_and_turning_one_on_keeps_the_others():
    assert draw(Spec(), nominal(), 0) == {}
    a = draw(Spec(position=0.01), nominal(), 7)["plant"]
    b = draw(Spec(position=0.01, attitude=0.01), nominal(), 7)["plant"]
    assert {k: v for k, v in b.items() if k.startswith("r0")} == a


def test_the_grid_order_is_the_names_sorted_whatever_the_order_given():
    a = Spec(grid={"controller.k2_velocity": (1.0, 2.0), "controller.k1_position": (3.0, 4.0)})
    b = Spec(grid={"controller.k1_position": (3.0, 4.0), "controller.k2_velocity": (1.0, 2.0)})
    assert a.points == b.points and a.key(b"") == b.key(b"")
    assert a.points[1] == {"controller.k1_position": 3.0, "controller.k2_velocity": 2.0}


def test_grid_points_share_each_replicates_draws():
    spec = Spec(samples=3, position=0.01, grid={"controller.k1_position": (100.0, 150.0),
                                                "controller.k2_velocity": (80.0, 130.0, 180.0)},
                vary={"allocator.mu_max": (1e4, 1e6)}, set={"allocator.restarts": 4.0})
    assert spec.total == 18 and len(spec.points) == 6
    nom = nominal()
    first, other = draw(spec, nom, 6), draw(spec, nom, 11)   # replicate 1 at points 0 and 5
    assert first["plant"] == other["plant"] and first["allocator"] == other["allocator"]
    assert first["controller"] == {"k1_position": 100.0, "k2_velocity": 80.0}
    assert other["controller"] == {"k1_position": 150.0, "k2_velocity": 180.0}
    assert 1e4 <= first["allocator"]["mu_max"] <= 1e6 and first["allocator"]["restarts"] == 4.0
    assert seed_of(0, 1) != seed_of(0, 2) and seed_of(0, 1) != seed_of(1, 1)


@pytest.mark.parametrize("values, message", [
    ({"samples": 0}, "samples = 0"),
    ({"mass": 0.6}, "mass = 0.6"),
    ({"position": -1.0}, "position = -1.0"),
    ({"vary": {"controller.k1_position": [2, 1]}}, "low <= high"),
    ({"grid": {"controller.k1_position": []}}, "one or more"),
    ({"vary": {"k1_position": [1, 2]}}, "is not component.parameter"),
    ({"vary": {"a.b": [1, 2]}, "set": {"a.b": 1}}, "more than one"),
    ({"ac_frequency": [0, 1]}, "omega_f must be positive"),
    ({"samples": 2.5}, "need an integer"),
    ({"em_model": 3}, "em_model = 3"),
    ({"seed": -1}, "seed = -1"),
    ({"step_size": 0}, "step_size = 0"),
    ({"diverged_position": 0}, "diverged_position = 0"),
    ({"bogus": 1}, "unknown spec field bogus"),
])
def test_bad_specs_are_refused_naming_the_key(values, message):
    with pytest.raises(SpecError, match=message):
        make(values)


def test_toml_spec(tmp_path):
    path = tmp_path / "c.toml"
    path.write_text('scenario = "reconfiguration"\nsamples = 8\nseed = 3\norbits = 0.5\n'
                    '[dispersion]\nposition = 0.01\nattitude = 0.01\nac_frequency = [12.0, 50.0]\n'
                    '[grid]\n"controller.k1_position" = [100, 200]\n[set]\n"allocator.stop_on_failure" = true\n'
                    '[converged]\nposition = 2e-3\n')
    spec = make(from_toml(path))
    assert (spec.scenario, spec.samples, spec.seed, spec.orbits, spec.position, spec.ac_frequency) == \
        ("reconfiguration", 8, 3, 0.5, 0.01, (12.0, 50.0))
    assert spec.grid == {"controller.k1_position": (100.0, 200.0)} and spec.converged_position == 2e-3
    assert spec.set == {"allocator.stop_on_failure": True} and spec.total == 16
    path.write_text("[dispersion]\nspread = 1\n")
    with pytest.raises(SpecError, match=r"\[dispersion\] has no key 'spread'"):
        from_toml(path)
    path.write_text("sample = 3\n")
    with pytest.raises(SpecError, match="unknown key 'sample'"):
        from_toml(path)


def test_the_key_leaves_out_what_a_resume_may_change():
    a, b = Spec(samples=4, position=0.01, ssp="/a/S.ssp"), Spec(samples=64, position=0.01, record=True, ssp="/b/S.ssp")
    assert a.key(b"x") == b.key(b"x") and a.key(b"x") != Spec(samples=4, position=0.02).key(b"x")
    assert a.key(b"x") != a.key(b"y")      # another SSP's bytes
    assert a.key(b"x")["ssp"] == "S.ssp"   # its name, not where it is


def row(sample: int, status="ok", final=5e-4, sigma=1e-5, point=0) -> dict:
    converged = status == "ok" and final <= 1e-3 and sigma <= 1e-4
    return {"sample": sample, "replicate": sample, "point": point, "seed": sample, "plant.r0[1,1]": 0.1 * sample,
            "satellite1_offset": 0.0, "position_error_final": final, "position_error_max": 2 * final, "sigma_final": sigma,
            "sigma_max": 2 * sigma, "wheel_spread_final": 1e-4, "wheel_spread_max": 2e-4, "mu_peak": 1e4,
            "max_L": 1.0, "allocator_failures": 0.0, "simulated_time": 10.0, "wall_time": 1.0, "setup_time": 0.01,
            "step_time": 0.99, "converged": converged, "status": status,
            "error": "" if status == "ok" else "component plant failed", "worker": "host:1", "started": 0.0}


def test_store_writes_whole_rows_resumes_and_refuses_another_campaign(tmp_path):
    store = Store(tmp_path / "c")
    store.open({"seed": 0, "ssp": "S.ssp"}, ssp=b"archive")
    assert (tmp_path / "c" / "S.ssp").read_bytes() == b"archive"
    for i in (0, 2, 5):
        store.write(row(i))
    assert store.finished() == {0, 2, 5}
    assert list(tmp_path.joinpath("c", "rows").glob(".*")) == []   # no temporary file left
    assert store.table(below=3).column("sample").to_pylist() == [0, 2]
    Store(tmp_path / "c").open({"seed": 0, "ssp": "S.ssp"})   # the same campaign: resumed
    assert Store(tmp_path / "c").finished() == {0, 2, 5}
    with pytest.raises(CampaignError, match=r"other settings \(seed\)"):
        Store(tmp_path / "c").open({"seed": 1, "ssp": "S.ssp"})
    (tmp_path / "c" / "summary.json").write_text("{}")
    Store(tmp_path / "c").open({"seed": 1, "ssp": "S.ssp"}, force=True)
    assert Store(tmp_path / "c").finished() == set() and not (tmp_path / "c" / "summary.json").exists()
    (tmp_path / "c" / "campaign.json").write_text("{not json")
    with pytest.raises(CampaignError, match="not a campaign's settings"):
        Store(tmp_path / "c").open({"seed": 1, "ssp": "S.ssp"})


def test_series_are_written_beside_the_rows(tmp_path):
    store = Store(tmp_path)
    store.open({"ssp": "S.ssp"})
    store.write({**row(1), "series": {"names": ["time", "plant.r[1,1]"], "data": np.array([[0, 1.0], [10, 2.0]])}})
    import pyarrow.parquet as pq

    table = pq.read_table(tmp_path / "series" / "sample-000001.parquet")
    assert table.column_names == ["time", "plant.r[1,1]"] and table.column("plant.r[1,1]").to_pylist() == [1.0, 2.0]
    assert "series" not in Store(tmp_path).table().column_names


def test_wilson_interval():
    low, high = report.wilson(64, 64)
    assert high == 1.0 and low == pytest.approx(0.9434, abs=1e-4)    # 64 of 64: [94.3 %, 100 %]
    low, high = report.wilson(5, 10)
    assert (low, high) == (pytest.approx(0.2366, abs=1e-4), pytest.approx(0.7634, abs=1e-4))
    assert all(math.isnan(v) for v in report.wilson(0, 0))


def test_summary_counts_percentiles_and_grid(tmp_path):
    spec = Spec(samples=2, grid={"controller.k1_position": (100.0, 200.0)})
    rows = pa.Table.from_pylist([row(0, final=5e-4, point=0), row(1, final=2e-3, point=1),
                                 row(2, status="failed", final=math.nan, point=0),
                                 row(3, status="diverged", final=2.0, point=1)])
    summary = report.summarise(rows, spec)
    assert (summary["finished"], summary["ok"], summary["failed"], summary["diverged"], summary["converged"]) == \
        (4, 2, 1, 1, 1)
    assert summary["convergence_rate"] == 0.25
    assert summary["percentiles"]["position_error_final"]["p50"] == pytest.approx(1.25e-3)   # ok samples only
    assert summary["percentiles"]["position_error_final"]["p100"] == 2e-3
    assert summary["failures"] == ["component plant failed"]
    assert [p["convergence_rate"] for p in summary["grid"]] == [0.5, 0.0]
    assert summary["grid"][1]["position_error_final_median"] == 2e-3   # ok samples only
    text = report.table(summary)
    assert "1 of 4 = 25.0 %" in text and "final position error" in text and "k1_position" in text
    assert report.plot_cdfs(rows, spec, "test", tmp_path / "c.png").stat().st_size > 10_000
    assert report.plot_sweep(summary, spec, "test", tmp_path / "s.png").stat().st_size > 10_000
    spec2 = Spec(samples=1, grid={"controller.k1_position": (100.0, 200.0), "controller.k2_velocity": (1.0, 2.0)})
    rows2 = pa.Table.from_pylist([row(i, point=i) for i in range(4)])
    assert report.plot_sweep(report.summarise(rows2, spec2), spec2, "t", tmp_path / "h.png").stat().st_size > 10_000
    empty = report.summarise(pa.table({}), spec)   # a sweep stopped before its first row
    assert empty["finished"] == 0 and [p["samples"] for p in empty["grid"]] == [0, 0]


def test_a_sample_whose_system_cannot_load_is_a_failed_row():
    from emff_system.campaign.worker import Job, run_sample

    job = Job(ssp_name="Broken.ssp", digest="broken", scenario="maintenance", stop_time=1.0, step_size=0.1,
              ac_frequency=25.0, em_model=0, output_interval=10.0, targets=paper_targets(), mass=np.full(N, 200.0),
              rw_count=N, relaxed=(), converged_position=1e-3, converged_attitude=1e-4, diverged_position=1.0,
              sample_timeout=None, record=False)
    row = run_sample(b"not a zip archive", job, 3, {"sample": 3}, {})
    assert row["status"] == "failed" and "not a readable SSP archive" in row["error"]
    assert row["sample"] == 3 and math.isnan(row["position_error_final"]) and row["wall_time"] > 0
