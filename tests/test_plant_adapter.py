"""Adapter tier: the OrbitPlant slave class driven directly (no FMU binary), against the core."""
import numpy as np
import pytest

from orbit_plant.dynamics import PlantInputs, angular_momentum, propagate
from orbit_plant.parameters import IntegratorSettings, PlantParams
from orbit_plant.environment import Orbit
from orbit_plant.formation import PAPER_AC_FREQUENCY, PAPER_INERTIA, PAPER_MASS, default_positions
from emff_fmus.orbit_plant_fmu import OrbitPlant


def make_slave():
    slave = OrbitPlant(instance_name="plant", resources=None)
    slave.setup_experiment(0.0)
    slave.enter_initialization_mode()
    return slave


def test_slave_matches_core_propagation(rng):
    slave = make_slave()
    slave.em_model = 0
    slave.geomagnetic_field = True
    slave.exit_initialization_mode()
    assert slave.guard.error is None
    u = PlantInputs(*rng.normal(scale=2e3, size=(3, 5, 3)), rng.normal(scale=1e-3, size=(5, 3)))
    for name in ("mu_sin", "mu_cos", "mu_dc", "hdot_cmd"):
        getattr(slave.inputs, name)[...] = getattr(u, name)
    for k in range(5):
        assert slave.do_step(k * 0.5, 0.5)
    p = PlantParams(mass=np.full(5, 200.0), inertia=np.tile(PAPER_INERTIA, (5, 1, 1)), rw_count=5,
                    orbit=Orbit(), geomagnetic_field=True)
    X = np.zeros((5, 5, 3))
    X[0] = default_positions(5)
    for k in range(5):
        X = propagate(k * 0.5, X, u, p, 0.5)
    np.testing.assert_array_equal(slave.X, X)
    np.testing.assert_array_equal(slave.L, angular_momentum(X, p))
    assert slave.clock.time == 2.5


def test_bad_input_logs_error_and_holds_outputs():
    slave = make_slave()
    slave.exit_initialization_mode()
    assert slave.do_step(0.0, 1.0)
    r_before = slave.X[0].copy()
    slave.inputs.mu_cos[3, 1] = np.inf
    assert slave.do_step(1.0, 1.0) is False
    message = slave.log_queue[-1]
    assert message.status == 3 and "mu_cos[4,2]" in message.msg and "satellite 4" in message.msg
    np.testing.assert_array_equal(slave.X[0], r_before)
    assert slave.do_step(1.0, 1.0) is False  # stays failed, says why
    assert "failed earlier" in slave.log_queue[-1].msg


def test_non_contiguous_step_is_rejected():
    slave = make_slave()
    slave.exit_initialization_mode()
    assert slave.do_step(0.0, 1.0)
    assert slave.do_step(5.0, 1.0) is False
    assert "currentCommunicationPoint = 5.0" in slave.log_queue[-1].msg


def test_time_comes_from_step_count():
    slave = make_slave()
    slave.exit_initialization_mode()
    h = 0.1
    for k in range(1000):
        assert slave.do_step(k * h, h)  # the host's k·h, not an accumulated sum
    assert slave.clock.time == 1000 * h


def test_wheels_must_be_absent_beyond_rw_count():
    slave = make_slave()
    slave.rw_count = 3
    slave.h0[4, 2] = 1.0
    slave.exit_initialization_mode()
    assert "h0[5,*] must be 0: satellite 5 carries no wheels" in slave.guard.error


def test_slave_limits_blas_to_one_thread_unless_told_otherwise():
    """Tiny matrices: BLAS worker threads only spin (fmi_adapter.blas); EMFF_BLAS_THREADS=0 opts out."""
    import json
    import os
    import subprocess
    import sys
    from pathlib import Path

    src = Path(__file__).resolve().parents[1] / "src"
    code = (f"import sys, json; sys.path.insert(0, {str(src)!r}); import threadpoolctl; "
            "from emff_fmus.orbit_plant_fmu import OrbitPlant; OrbitPlant(instance_name='p', resources=None); "
            "print(json.dumps([i['num_threads'] for i in threadpoolctl.threadpool_info() if i['user_api'] == 'blas']))")
    threads = {}
    for setting in ("1", "0"):
        env = {**os.environ, "EMFF_BLAS_THREADS": setting, "OPENBLAS_NUM_THREADS": "2"}
        result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=120)
        assert result.returncode == 0, result.stderr
        threads[setting] = json.loads(result.stdout.strip().splitlines()[-1])
    assert threads["1"] and set(threads["1"]) == {1}
    assert set(threads["0"]) == {2}   # left as the environment set it


def test_step_mean_outputs_publish_the_core_step_mean_and_keep_end_momentum(rng):
    slave = make_slave()
    slave.em_model, slave.ac_frequency, slave.geomagnetic_field = 1, 16 * np.pi, True
    slave.step_mean_outputs = True
    slave.exit_initialization_mode()
    u = PlantInputs(*rng.normal(scale=2e3, size=(3, 5, 3)), rng.normal(scale=1e-3, size=(5, 3)))
    for name in ("mu_sin", "mu_cos", "mu_dc", "hdot_cmd"):
        getattr(slave.inputs, name)[...] = getattr(u, name)
    assert slave.do_step(0.0, 0.125) and slave.do_step(0.125, 0.125)
    p = PlantParams(mass=np.full(5, 200.0), inertia=np.tile(PAPER_INERTIA, (5, 1, 1)), rw_count=5, orbit=Orbit(),
                    em_model=1, ac_frequency=16 * np.pi, geomagnetic_field=True)
    X, mean = np.zeros((5, 5, 3)), np.empty((5, 5, 3))
    X[0] = default_positions(5)
    for k in range(2):
        X = propagate(k * 0.125, X, u, p, 0.125, mean=mean)
    np.testing.assert_array_equal(slave.state_out, mean)
    np.testing.assert_array_equal(slave.X, X)
    assert np.abs(mean[3] - X[3]).max() > 1e-6     # the AC oscillation's offset, not the end value
    np.testing.assert_array_equal(slave.L, angular_momentum(X, p))
    state = slave._get_fmu_state()
    assert slave.do_step(0.25, 0.125)
    slave._set_fmu_state(state)
    np.testing.assert_array_equal(slave.state_out, mean)   # rollback restores the published means


@pytest.mark.parametrize("name, value, message", [
    ("max_step", 0.0, "max_step = 0.0 s must be finite and positive"),
    ("steps_per_ac_period", 2, "steps_per_ac_period = 2 must be at least 4"),
    ("ac_frequency", -1.0, "ac_frequency = -1.0 rad/s must be finite and positive"),
    ("em_model", 3, "em_model = 3 must be 0 (averaged), 1 (instantaneous) or 2 (near-field)"),
    ("phase0", float("inf"), "phase0 = inf is not finite"),
    ("earth_field_model", 3, "earth_field_model = 3 must be 0 (tilted dipole) or 1 (IGRF)"),
    ("earth_dipole_moment", -1.0, "earth_dipole_moment = -1.0 A.m2 must be non-negative (0: no geomagnetic field)"),
    ("igrf_epoch", 2031.0, "igrf_epoch = 2031.0 must lie in 1900..2030 (the IGRF-14 coefficients)"),
])
def test_bad_declared_parameter_is_a_model_error_naming_it(name, value, message):
    slave = make_slave()
    setattr(slave, name, value)
    slave.exit_initialization_mode()
    assert slave.guard.error == message
    assert slave.do_step(0.0, 0.1) is False


def test_igrf_plant_publishes_the_field_along_the_orbit_and_integrates_its_torque(rng):
    """earth_field_model = 1: B_earth is the core's IGRF at the epoch, at every communication point,
    and the state is the core's propagation in it (bitwise)."""
    slave = make_slave()
    variables = {v.name: v for v in slave.vars.values()}
    assert type(variables["earth_field_model"]).__name__ == "Integer"
    assert slave.table.units["earth_dipole_moment"] == "A.m2" and slave.table.units["earth_dipole_tilt"] == "rad"
    slave.earth_field_model, slave.igrf_epoch, slave.geomagnetic_field = 1, 2020.5, True
    orbit = Orbit(earth_field_model=1, igrf_epoch=2020.5)
    np.testing.assert_array_equal(slave.get_real(refs(slave, "B_earth[1]", "B_earth[2]", "B_earth[3]")),
                                  orbit.earth_field(0.0))
    slave.exit_initialization_mode()
    assert slave.guard.error is None
    u = PlantInputs(np.zeros((5, 3)), np.zeros((5, 3)), rng.normal(scale=10.0, size=(5, 3)), np.zeros((5, 3)))
    slave.inputs.mu_dc[...] = u.mu_dc
    p = PlantParams(mass=np.full(5, 200.0), inertia=np.tile(PAPER_INERTIA, (5, 1, 1)), rw_count=5, orbit=orbit,
                    geomagnetic_field=True)
    X = np.zeros((5, 5, 3))
    X[0] = default_positions(5)
    for k in range(3):
        assert slave.do_step(k * 10.0, 10.0)
        X = propagate(k * 10.0, X, u, p, 10.0)
        np.testing.assert_array_equal(slave.B_earth, orbit.earth_field((k + 1) * 10.0))
    np.testing.assert_array_equal(slave.X, X)
    assert np.abs(slave.X[3]).max() > 0.0   # the DC dipoles turned the satellites
    assert not np.array_equal(slave.B_earth, Orbit().earth_field(30.0))


def test_plant_parameters_build_the_core_records_at_their_declared_defaults():
    slave = make_slave()
    slave.exit_initialization_mode()
    expected = PlantParams(mass=np.full(5, PAPER_MASS), inertia=np.tile(PAPER_INERTIA, (5, 1, 1)), rw_count=5)
    for name in ("rw_count", "orbit", "ac_frequency", "em_model", "gravity_gradient", "geomagnetic_field",
                 "min_distance"):
        assert getattr(slave.params, name) == getattr(expected, name), name
    np.testing.assert_array_equal(slave.params.coil_radius, expected.coil_radius)
    assert slave.params.ac_frequency == PAPER_AC_FREQUENCY["maintenance"]
    assert slave.integrator == IntegratorSettings()
    np.testing.assert_array_equal(slave.X[0], default_positions(5))
    assert slave.vars[0].description == "mass of satellite 1" and slave.table.units["inertia[5,3,3]"] == "kg.m2"


def test_declared_shapes_and_wheel_default_follow_the_build_configuration(tmp_path):
    (tmp_path / "emff_build.json").write_text('{"satellites": 3, "rw_count": 1}')
    slave = OrbitPlant(instance_name="p", resources=str(tmp_path))
    assert slave.mass.shape == (3,) and slave.inertia.shape == (3, 3, 3) and slave.r0.shape == (3, 3)
    assert slave.rw_count == 1
    np.testing.assert_array_equal(slave.r0, default_positions(3))
    names = {v.name for v in slave.vars.values()}
    assert "inertia[3,3,3]" in names and "mass[4]" not in names


def test_model_errors_are_user_messages_and_defects_internal_errors_with_traceback(monkeypatch):
    """Only the project's model errors give the plain message; any other exception is reported as
    an internal error with its traceback (and both leave the instance refusing further steps)."""
    logged = []
    slave = make_slave()
    monkeypatch.setattr(slave, "log", lambda message, status=None: logged.append(message))
    slave.mass[1] = -1.0
    slave.exit_initialization_mode()
    assert logged[-1] == "exitInitializationMode: mass[2] = -1.0 kg of satellite 2 must be finite and positive"
    assert "Traceback" not in logged[-1]

    slave = make_slave()
    monkeypatch.setattr(slave, "log", lambda message, status=None: logged.append(message))
    slave.exit_initialization_mode()

    def defect(*args, **kwargs):
        raise ValueError("shapes (5,3) and (4,3) not aligned")   # a numpy-style bug, not bad input
    monkeypatch.setattr("emff_fmus.orbit_plant_fmu.propagate", defect)
    assert not slave.do_step(0.0, 0.1)
    assert logged[-1].startswith("doStep: internal error ValueError: shapes (5,3) and (4,3) not aligned")
    assert "Traceback (most recent call last)" in logged[-1]
    assert not slave.do_step(0.0, 0.1) and "refused" in logged[-1]


def refs(slave, *names):
    by_name = {v.name: vr for vr, v in slave.vars.items()}
    return [by_name[name] for name in names]


def test_outputs_hold_the_initial_state_in_initialization_mode(monkeypatch):
    """A get of an output in Initialization Mode computes the initial outputs from the current
    parameters (once per change of a value); exitInitializationMode reuses them."""
    slave = make_slave()
    calls = []
    initialise = slave._initialise
    monkeypatch.setattr(slave, "_initialise", lambda: calls.append(1) or initialise())
    slave.set_real(refs(slave, "r0[1,1]", "v0[2,3]", "h0[3,2]"), [-7.5, 1e-3, 0.25])
    assert slave.get_real(refs(slave, "mass[1]")) == [200.0] and not calls     # parameters only: no work
    assert slave.get_real(refs(slave, "r[1,1]", "v[2,3]", "h[3,2]")) == [-7.5, 1e-3, 0.25]
    expected = default_positions(5)
    expected[0, 0] = -7.5
    np.testing.assert_array_equal(slave.state_out[0], expected)
    p = PlantParams(mass=np.full(5, 200.0), inertia=np.tile(PAPER_INERTIA, (5, 1, 1)), rw_count=5)
    np.testing.assert_array_equal(slave.L, angular_momentum(slave.X, p))
    np.testing.assert_array_equal(slave.B_earth, Orbit().earth_field(0.0))
    assert slave.get_real(refs(slave, "L[3]")) == [slave.L[2]] and len(calls) == 1   # not recomputed
    slave.exit_initialization_mode()
    assert len(calls) == 1 and slave.guard.error is None and slave.initialised
    assert slave.do_step(0.0, 0.1)


def test_a_bad_parameter_in_initialization_mode_is_a_warning_then_the_error_at_exit():
    slave = make_slave()
    slave.set_real(refs(slave, "r0[1,1]"), [-7.5])
    assert slave.get_real(refs(slave, "r[1,1]")) == [-7.5]
    slave.set_real(refs(slave, "mass[2]"), [-1.0])
    assert slave.get_real(refs(slave, "r[1,1]")) == [-7.5]      # the last values, no exception
    message = slave.log_queue[-1]
    assert message.status == 1 and message.msg == (
        "getReal in Initialization Mode: mass[2] = -1.0 kg of satellite 2 must be finite and positive; the "
        "outputs keep their last values and exitInitializationMode fails with this error unless it is corrected")
    assert slave.guard.error is None
    slave.get_real(refs(slave, "r[1,1]"))
    assert slave.log_queue[-1] is message                            # said once per change
    slave.exit_initialization_mode()
    assert slave.guard.error == "mass[2] = -1.0 kg of satellite 2 must be finite and positive"


def test_a_defect_in_initialization_mode_is_logged_with_its_traceback_not_raised(monkeypatch):
    slave = make_slave()

    def defect(*args):
        raise ValueError("shapes (5,3) and (4,3) not aligned")
    monkeypatch.setattr("emff_fmus.orbit_plant_fmu.published_outputs", defect)
    assert slave.get_real(refs(slave, "L[1]")) == [0.0]
    message = slave.log_queue[-1]
    assert message.status == 1 and "internal error ValueError" in message.msg and "Traceback" in message.msg


def test_a_change_of_step_size_rebases_at_the_host_time():
    """A host that keeps exact time (0.3 after three steps of 0.1, not 0.1 + 0.1 + 0.1) keeps the
    FMU's time exact across a shorter step and back."""
    slave = make_slave()
    slave.exit_initialization_mode()
    for k in range(3):
        assert slave.do_step(k * 0.1, 0.1)
    assert slave.clock.time == 3 * 0.1 != 0.3
    assert slave.do_step(0.3, 0.05) and slave.clock.base == 0.3
    assert slave.do_step(0.35, 0.1) and slave.clock.base == 0.35 and slave.clock.time == 0.35 + 0.1
