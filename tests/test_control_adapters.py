"""Adapter tier: the controller, allocator and unloader slaves driven directly, against their cores."""
import numpy as np
import pytest

from dipole_allocator.allocation import DipoleAllocator as CoreAllocator
from dipole_allocator.phase import cancel_drift
from dipole_allocator.settings import AllocatorSettings
from emff_fmus.dipole_allocator_fmu import DipoleAllocator
from emff_controller.conventional import PAPER_CONVENTIONAL_GAINS, ConventionalGains, conventional_control
from emff_fmus.conventional_controller_fmu import ConventionalController
from emff_fmus.emff_controller_fmu import EmffController
from emff_fmus.formation import EARTH_FIELD
from emff_controller.kinematics import PAPER_GAINS, ControllerParams, Gains, control
from emff_fmus.momentum_unloader_fmu import MomentumUnloader
from emff_controller.unloading import PAPER_K_DC, UnloadingParams, unloading_dipole
from modelbase.declared import declarations, default_for
from orbit_plant.formation import PAPER_INERTIA, paper_targets


def start(slave):
    slave.setup_experiment(0.0)
    slave.enter_initialization_mode()
    return slave


def random_state(rng):
    r = paper_targets() + rng.normal(scale=0.05, size=(5, 3))
    r -= r.mean(0)
    return {"r": r, "v": np.zeros((5, 3)), "sigma": rng.uniform(-0.1, 0.1, size=(5, 3)),
            "omega": rng.normal(scale=1e-3, size=(5, 3)), "h": rng.normal(scale=0.1, size=(5, 3))}


def core_params():
    return ControllerParams(mass=np.full(5, 200.0), inertia=np.tile(PAPER_INERTIA, (5, 1, 1)), rw_count=5,
                            r_d=paper_targets(), sigma_d=np.zeros((5, 3)))


def test_emff_controller_slave_equals_core(rng):
    slave = start(EmffController(instance_name="c", resources=None))
    slave.exit_initialization_mode()
    assert slave.guard.error is None
    x = random_state(rng)
    for name, value in x.items():
        slave.state[name][...] = value
    assert slave.do_step(0.0, 0.1) and slave.do_step(0.1, 0.1)
    out = control(0.1, *x.values(), core_params())  # second step samples at t = 0.1 s
    np.testing.assert_array_equal(slave.f_cmd, out.f_cmd)
    np.testing.assert_array_equal(slave.tau_cmd, out.tau_cmd)
    np.testing.assert_array_equal(slave.hdot_cmd, out.hdot_cmd)


def test_controller_rejects_uncentred_targets():
    slave = start(EmffController(instance_name="c", resources=None))
    slave.r_d[0, 0] += 1.0
    slave.exit_initialization_mode()
    assert "centre of mass" in slave.guard.error
    assert slave.do_step(0.0, 0.1) is False


def test_conventional_slave_equals_core(rng):
    slave = start(ConventionalController(instance_name="c", resources=None))
    slave.exit_initialization_mode()
    x = random_state(rng)
    for name, value in x.items():
        slave.state[name][...] = value
    slave.tau_em[...] = rng.normal(scale=1e-3, size=(5, 3))
    assert slave.do_step(0.0, 0.1)
    out = conventional_control(0.0, *x.values(), slave.tau_em, core_params(), ConventionalGains())
    np.testing.assert_array_equal(slave.f_cmd, out.f_cmd)
    np.testing.assert_array_equal(slave.hdot_cmd, out.hdot_cmd)


def test_unloader_slave_equals_core(rng):
    slave = start(MomentumUnloader(instance_name="u", resources=None))
    slave.exit_initialization_mode()
    slave.state["h"][...] = rng.normal(size=(5, 3))
    slave.state["sigma"][...] = rng.uniform(-0.3, 0.3, size=(5, 3))
    slave.B_earth[...] = [1e-5, 2e-5, -3e-5]
    assert slave.do_step(0.0, 0.1)
    np.testing.assert_array_equal(slave.mu_dc, unloading_dipole(slave.state["h"], slave.state["sigma"],
                                                                slave.B_earth, 4, PAPER_K_DC))


def allocator_inputs():
    p = core_params()
    z = np.zeros((5, 3))
    out = control(100.0, paper_targets(), z, z, z, z, p)
    return paper_targets(), out.f_cmd, out.tau_cmd


def test_allocator_slave_equals_core_and_reports_status():
    slave = start(DipoleAllocator(instance_name="a", resources=None))
    r, f, tau = allocator_inputs()
    slave.r[...], slave.f_cmd[...], slave.tau_cmd[...] = r, f, tau
    slave.exit_initialization_mode()  # inputs already set: consistent initial outputs
    assert slave.status == 0 and slave.residual <= 1e-9
    expected = CoreAllocator(5).solve(r, f, tau)
    np.testing.assert_array_equal(slave.mu_sin, expected.mu_sin)
    assert slave.do_step(0.0, 0.1) and slave.status == 0


def test_allocator_ac_phase_rotates_the_outputs_only():
    """ac_phase = 1: the outputs are the solution as solved rotated by cancel_drift at the step's
    own time (t0 + k·h) and the field input; residual, iterations, status and the warm start are
    those of ac_phase = 0; without a field, or with the plant's field switched off
    (geomagnetic_field false), the outputs are bitwise the same."""
    r, f, tau = allocator_inputs()
    b_earth = np.array([1.2e-5, -2.3e-5, 3.1e-5])
    phases = (0, 1, 1, 1)
    slaves = [start(DipoleAllocator(instance_name=f"a{i}", resources=None)) for i in range(len(phases))]
    for slave, phase in zip(slaves, phases):
        slave.ac_phase, slave.ac_frequency, slave.geomagnetic_field = phase, 16 * np.pi, True
    slaves[1].B_earth[...] = slaves[3].B_earth[...] = b_earth   # slaves[2] has no field connected
    slaves[3].geomagnetic_field = False
    for slave in slaves:
        slave.exit_initialization_mode()
    h = 0.1   # not a whole number of AC periods: the phase at the step start moves
    for k in range(4):
        for slave in slaves:
            slave.r[...], slave.f_cmd[...], slave.tau_cmd[...] = r, f * (1 + 0.01 * k), tau * (1 + 0.01 * k)
            assert slave.do_step(k * h, h)
        solved, rotated, fieldless, switched_off = slaves
        assert (solved.residual, solved.iterations, solved.status) == (rotated.residual, rotated.iterations,
                                                                      rotated.status)
        assert solved.allocator.state() == rotated.allocator.state()
        s, c = cancel_drift(solved.mu_sin.copy(), solved.mu_cos.copy(), b_earth, 16 * np.pi, k * h)
        np.testing.assert_array_equal(rotated.mu_sin, s)
        np.testing.assert_array_equal(rotated.mu_cos, c)
        assert np.abs(rotated.mu_sin - solved.mu_sin).max() > 1.0   # A·m²: it did rotate
        for same in (fieldless, switched_off):
            np.testing.assert_array_equal(same.mu_sin, solved.mu_sin)
            np.testing.assert_array_equal(same.mu_cos, solved.mu_cos)


def test_allocator_failure_is_held_and_logged_as_warning():
    slave = start(DipoleAllocator(instance_name="a", resources=None))
    slave.exit_initialization_mode()
    assert slave.status == 2  # no positions yet
    r, f, tau = allocator_inputs()
    slave.r[...], slave.f_cmd[...], slave.tau_cmd[...] = r, f, tau
    assert slave.do_step(0.0, 0.1) and slave.status == 0
    good = slave.mu_sin.copy()
    slave.f_cmd[1, 0] += 1e-3  # not momentum conserving
    assert slave.do_step(0.1, 0.1) is True
    assert slave.status == 1
    np.testing.assert_array_equal(slave.mu_sin, good)
    assert slave.log_queue[-1].status == 1 and "linear momentum" in slave.log_queue[-1].msg


def test_allocator_stop_on_failure_is_an_error():
    slave = start(DipoleAllocator(instance_name="a", resources=None))
    slave.stop_on_failure = True
    slave.mu_max = 10.0
    slave.restarts = 1
    slave.exit_initialization_mode()
    r, f, tau = allocator_inputs()
    slave.r[...], slave.f_cmd[...], slave.tau_cmd[...] = r, f, tau
    assert slave.do_step(0.0, 0.1) is False
    assert "mu_max = 10" in slave.guard.error


def test_allocator_rejects_bad_parameters():
    slave = start(DipoleAllocator(instance_name="a", resources=None))
    slave.objective = 3
    slave.exit_initialization_mode()
    assert "objective = 3" in slave.guard.error


BAD_PARAMETERS = [
    (EmffController, "k1_attitude", -1.0, "k1_attitude = -1.0 must be finite and non-negative"),
    (EmffController, "altitude", float("nan"), "altitude = nan is not finite"),
    (ConventionalController, "lambda_a2", float("inf"), "lambda_a2 = inf must be finite and non-negative"),
    (MomentumUnloader, "chief", 6, "chief = 6 must lie in 1..5"),
    (MomentumUnloader, "k_dc", -0.1, "k_dc = -0.1 1/s must be finite and non-negative"),
    (DipoleAllocator, "tolerance", 2.0, "tolerance = 2.0 must lie in (0, 1)"),
    (DipoleAllocator, "ac_phase", 2, "ac_phase = 2 must be 0 (as solved) or 1 (cancel the geomagnetic mean-rate drift)"),
    (DipoleAllocator, "ac_frequency", -1.0, "ac_frequency = -1.0 rad/s must be finite and positive"),
]


@pytest.mark.parametrize("cls, name, value, message", BAD_PARAMETERS)
def test_bad_declared_parameter_is_a_model_error_naming_it(cls, name, value, message):
    slave = start(cls(instance_name="s", resources=None))
    setattr(slave, name, value)
    slave.exit_initialization_mode()
    assert slave.guard.error == message      # the core's validate(), no traceback
    assert slave.do_step(0.0, 0.1) is False


@pytest.mark.parametrize("cls, records", [
    (EmffController, (ControllerParams,)), (ConventionalController, (ControllerParams, ConventionalGains)),
    (MomentumUnloader, (UnloadingParams,)), (DipoleAllocator, (AllocatorSettings,)),
])
def test_fmu_parameters_are_the_core_declarations(cls, records):
    """Every declared field (flattened groups) is an FMU parameter with the declared unit and description,
    starting at the declared default; no description formats in a default as "the paper's"."""
    slave = cls(instance_name="s", resources=None)
    variables = {v.name: v for v in slave.vars.values()}
    declared = [f for record in records for f in flat_declarations(record)]
    assert declared
    skip = set(EARTH_FIELD) | ({"L_d", *vars(Gains())} if cls is ConventionalController else set())
    for f in declared:
        if f.name in skip:
            continue
        default = default_for(f, 5)
        if f.metadata["shape"]:
            element = f"{f.name}[{','.join('1' * len(f.metadata['shape']))}]"
            assert variables[element].getter() == np.asarray(default).flat[0]
            assert slave.table.units[element] == f.metadata["unit"]
        else:
            assert variables[f.name].getter() == default, f.name
            assert variables[f.name].description == f.metadata["description"]
            assert slave.table.units.get(f.name) == f.metadata["unit"]
    assert not any("paper:" in v.description for v in variables.values())


def test_paper_constants_are_the_defaults():
    assert vars(Gains()) == PAPER_GAINS and vars(ConventionalGains()) == PAPER_CONVENTIONAL_GAINS
    assert UnloadingParams(chief=5).k_dc == PAPER_K_DC == 0.02
    assert PAPER_GAINS["k1_position"] == 150.0 and PAPER_CONVENTIONAL_GAINS["lambda_a2"] == 15.0


def flat_declarations(cls):
    for f in declarations(cls):
        yield from flat_declarations(f.metadata["group"]) if "group" in f.metadata else (f,)


def refs(slave, *names):
    by_name = {v.name: vr for vr, v in slave.vars.items()}
    return [by_name[name] for name in names]


def test_allocator_outputs_in_initialization_mode_are_the_allocation_of_the_inputs_set():
    """Without positions: no solution yet (status 2, zero dipoles); with the inputs set: the
    allocation exitInitializationMode gives, computed at the first get."""
    slave = start(DipoleAllocator(instance_name="a", resources=None))
    assert slave.get_integer(refs(slave, "status")) == [2]
    r, f, tau = allocator_inputs()
    names = [f"{base}[{j},{k}]" for base in ("r", "f_cmd", "tau_cmd") for j in range(1, 6) for k in range(1, 4)]
    slave.set_real(refs(slave, *names), list(np.concatenate([r.ravel(), f.ravel(), tau.ravel()])))
    assert slave.get_integer(refs(slave, "status", "failures")) == [0, 0]
    expected = CoreAllocator(5).solve(r, f, tau)
    np.testing.assert_array_equal(slave.mu_sin, expected.mu_sin)
    slave.exit_initialization_mode()
    np.testing.assert_array_equal(slave.mu_sin, expected.mu_sin)
    assert slave.status == 0 and slave.do_step(0.0, 0.1)


@pytest.mark.parametrize("cls", [EmffController, ConventionalController, MomentumUnloader])
def test_commands_are_zero_in_initialization_mode(cls):
    """Controllers and the unloader compute their commands in doStep from the inputs at its start:
    before the first step they are zero."""
    slave = start(cls(instance_name="s", resources=None))
    outputs = [vr for vr, v in slave.vars.items() if v.causality.name == "output"]
    assert outputs and slave.get_real(outputs) == [0.0] * len(outputs)
    slave.exit_initialization_mode()
    assert slave.get_real(outputs) == [0.0] * len(outputs) and slave.guard.error is None


@pytest.mark.parametrize("cls, name, value, message", BAD_PARAMETERS)
def test_bad_parameter_seen_in_initialization_mode_is_a_warning_then_the_error(cls, name, value, message):
    """A get of an output in Initialization Mode validates the parameters set: a bad one is a
    warning there (the call succeeds), and the error at exitInitializationMode."""
    slave = start(cls(instance_name="s", resources=None))
    kind = type(slave.vars[refs(slave, name)[0]]).__name__.lower()
    getattr(slave, f"set_{kind}")(refs(slave, name), [value])
    output, variable = next((vr, v) for vr, v in slave.vars.items() if v.causality.name == "output")
    kind = type(variable).__name__
    getattr(slave, f"get_{kind.lower()}")([output])
    assert slave.log_queue[-1].status == 1
    assert slave.log_queue[-1].msg.startswith(f"get{kind} in Initialization Mode: {message}; ")
    assert slave.guard.error is None
    slave.exit_initialization_mode()
    assert slave.guard.error == message
