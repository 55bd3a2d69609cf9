"""Adapter tier: bad values against the slaves in-process — no non-finite output with status OK,
absurd work refused before it starts, parameters never changed behind the host's back, FMU states
checked before they are restored."""
import json
import math
import time

import numpy as np
import pytest

from dipole_allocator.allocation import MAX_COMMAND, DipoleAllocator as CoreAllocator
from dipole_allocator.settings import AllocatorSettings
from emff_controller.kinematics import ControllerParams, control
from emff_fmus.conventional_controller_fmu import ConventionalController
from emff_fmus.dipole_allocator_fmu import DipoleAllocator
from emff_fmus.emff_controller_fmu import EmffController
from emff_fmus.momentum_unloader_fmu import MomentumUnloader
from emff_fmus.orbit_plant_fmu import OrbitPlant
from fmi_adapter.build_config import FILE_NAME
from fmi_adapter.fmu_state import LIFECYCLE, STATE_VERSION, with_header
from fmi_adapter.slave import EmffSlave
from orbit_plant.formation import PAPER_INERTIA, paper_targets

ERROR, WARNING = 3, 1
SLAVES = (OrbitPlant, EmffController, ConventionalController, DipoleAllocator, MomentumUnloader)


def start(cls, resources=None, **values):
    slave = cls(instance_name="robust", resources=resources)
    slave.setup_experiment(0.0)
    slave.enter_initialization_mode()
    for name, value in values.items():
        setattr(slave, name, value)
    return slave


def started(cls, **values):
    slave = start(cls, **values)
    slave.exit_initialization_mode()
    return slave


@pytest.fixture(scope="module", autouse=True)
def compiled_kernels():
    """One good plant step first, so that the time bounds below (which catch hangs) never include
    numba compiling the kernels into a cold cache."""
    assert started(OrbitPlant).do_step(0.0, 0.1)


def outputs_finite(slave) -> bool:
    return all(math.isfinite(var.getter()) for var in slave.vars.values() if var.causality.name == "output")


def last_error(slave) -> str:
    errors = [m.msg for m in slave.log_queue if m.status == ERROR]
    return errors[-1] if errors else ""


def allocator_command():
    p = ControllerParams(mass=np.full(5, 200.0), inertia=np.tile(PAPER_INERTIA, (5, 1, 1)), rw_count=5,
                         r_d=paper_targets(), sigma_d=np.zeros((5, 3)))
    z = np.zeros((5, 3))
    out = control(100.0, paper_targets(), z, z, z, z, p)
    return paper_targets(), out.f_cmd, out.tau_cmd


# -- refused before any work, with a message naming the value ----------------------------------
def _r0(slave):
    slave.r0[0, 0] = 1e300


def _v0(slave):
    slave.v0[0, 0] = 1e300


PLANT_CASES = [   # (case, setup, step size, message part): values once accepted silently or refused with a raw traceback
    ("r0 = 1e300 (was L = inf with OK)", _r0, 0.1, "r0[1,1] = 1e+300 m of satellite 1 is beyond the orbit radius"),
    ("v0 = 1e300 (L overflows)", _v0, 0.1, "output L[3] = nan is not finite"),
    ("altitude = 1e300 (was OverflowError)", dict(altitude=1e300), 0.1, "altitude = 1e+300 m must be positive and "
     "at most 1e+09 m"),
    ("max_step = 1e-300 (was a huge allocation)", dict(max_step=1e-300), 0.1, "needs more than 1e+06 RK4 substeps"),
    ("step 1e300 (was ValueError)", {}, 1e300, "communicationStepSize = 1e+300 s needs more than 1e+06 RK4 substeps"),
    ("step inf (was OverflowError)", {}, math.inf, "communicationStepSize = inf s must be finite and positive"),
    ("step nan", {}, math.nan, "communicationStepSize = nan s must be finite and positive"),
    ("ac_frequency = 1e300, instantaneous", dict(ac_frequency=1e300, em_model=1), 0.1, "ac_frequency = 1e+300 rad/s"),
    ("steps_per_ac_period = 2**31-1 (was MemoryError)", dict(steps_per_ac_period=2 ** 31 - 1, em_model=1), 0.1,
     "steps_per_ac_period = 2147483647): take shorter communication steps"),
]


@pytest.mark.parametrize("case, setup, h, message", PLANT_CASES, ids=[c[0] for c in PLANT_CASES])
def test_plant_refuses_absurd_values_with_a_message(case, setup, h, message):
    slave = start(OrbitPlant)
    if callable(setup):
        setup(slave)
    else:
        for name, value in setup.items():
            setattr(slave, name, value)
    slave.exit_initialization_mode()
    t0 = time.perf_counter()
    assert slave.do_step(0.0, h) is False
    assert time.perf_counter() - t0 < 5.0          # refused before the work, not after it
    assert message in last_error(slave)
    assert "internal error" not in last_error(slave) and "Traceback" not in last_error(slave)
    assert outputs_finite(slave)


def test_plant_state_that_diverges_is_an_error_keeping_the_last_good_outputs():
    slave = started(OrbitPlant)
    assert slave.do_step(0.0, 0.1)
    good = slave.state_out.copy()
    slave.X[3, 0, 0] = 1e300   # an angular velocity the attitude kinematics cannot integrate
    assert slave.do_step(0.1, 0.1) is False
    assert "the state diverged in the step from t = 0.1 s" in last_error(slave)
    np.testing.assert_array_equal(slave.state_out, good)
    assert outputs_finite(slave)
    assert slave.do_step(0.1, 0.1) is False and "failed earlier" in last_error(slave)


def test_doStep_at_a_nan_time_is_refused():
    slave = started(OrbitPlant)
    assert slave.do_step(math.nan, 0.1) is False
    assert "currentCommunicationPoint = nan s" in last_error(slave)


@pytest.mark.parametrize("cls, name, message", [
    (EmffController, "r", "output f_cmd[1,1] = nan is not finite (commanded EM force on satellite 1, x, frame I)"),
    (EmffController, "omega", "output f_cmd[1,1] = nan is not finite"),
    (ConventionalController, "omega", "output hdot_cmd[1,3] = nan is not finite (commanded wheel torque dh/dt of "
                                      "satellite 1, z, body frame B_1"),
])
def test_controller_overflow_is_an_error_keeping_the_last_good_commands(cls, name, message, rng):
    """Formerly: controller inputs of 1e300 gave 45 NaN outputs with status OK."""
    slave = started(cls)
    slave.state["r"][...] = paper_targets() + rng.normal(scale=0.01, size=(5, 3))
    assert slave.do_step(0.0, 0.1)
    good = slave.f_cmd.copy(), slave.tau_cmd.copy(), slave.hdot_cmd.copy()
    slave.state[name][0, :2] = 1e300
    assert slave.do_step(0.1, 0.1) is False
    assert message in last_error(slave), last_error(slave)
    for kept, array in zip(good, (slave.f_cmd, slave.tau_cmd, slave.hdot_cmd)):
        np.testing.assert_array_equal(array, kept)
    assert slave.do_step(0.1, 0.1) is False and "refused, the instance failed earlier" in last_error(slave)


def test_unloader_overflow_is_an_error():
    slave = started(MomentumUnloader)
    slave.state["h"][:, 0] = 1.0
    slave.B_earth[...] = [0.0, 1e-160, 0.0]   # k_dc/|B|² overflows
    assert slave.do_step(0.0, 0.1) is False
    assert "output mu_dc[" in last_error(slave) and "is not finite" in last_error(slave) and outputs_finite(slave)


def test_non_finite_initial_output_is_a_warning_at_a_get_and_the_error_at_exit():
    slave = start(OrbitPlant)
    slave.v0[0, :] = 1e307   # m r x v overflows
    L = slave.vars[next(vr for vr, v in slave.vars.items() if v.name == "L[3]")]
    assert slave.get_real([L.value_reference]) == [0.0]   # the last values
    assert slave.log_queue[-1].status == WARNING and "output L[1] = inf is not finite" in slave.log_queue[-1].msg
    slave.exit_initialization_mode()
    assert "output L[1] = inf is not finite" in slave.guard.error and outputs_finite(slave)


# -- the allocator: bounded work, commands as documented -------------------------------------
@pytest.mark.parametrize("restarts", [-1, 101, 2 ** 31 - 1])
def test_allocator_restarts_outside_0_to_100_are_refused(restarts):
    slave = started(DipoleAllocator, restarts=restarts)
    assert f"restarts = {restarts} must lie in 0..100" in slave.guard.error


def test_an_infeasible_command_with_the_most_restarts_takes_bounded_time():
    """Formerly: restarts = 2**31-1 blocked one doStep for more than 150 s; 100 is the bound."""
    slave = started(DipoleAllocator, restarts=100, mu_max=10.0)
    slave.r[...], slave.f_cmd[...], slave.tau_cmd[...] = allocator_command()
    started_at = time.perf_counter()
    assert slave.do_step(0.0, 0.1) and slave.status == 2
    assert time.perf_counter() - started_at < 60.0   # 7-12 s measured
    assert "after 100 start(s)" in slave.log_queue[-1].msg   # no warm start yet: the restarts only


def test_allocator_nan_command_is_an_error_naming_it():
    """docs/DipoleAllocator.md: a non-finite input is an fmi2Error, like in every FMU."""
    slave = started(DipoleAllocator)
    slave.r[...], slave.f_cmd[...], slave.tau_cmd[...] = allocator_command()
    assert slave.do_step(0.0, 0.1)
    slave.f_cmd[2, 1] = math.nan
    assert slave.do_step(0.1, 0.1) is False
    assert "f_cmd[3,2] = nan is not finite (satellite 3)" in last_error(slave) and outputs_finite(slave)


@pytest.mark.parametrize("objective", [0, 1])
@pytest.mark.parametrize("r_scale, f_scale, held", [
    (1.0, 1e300, "beyond 1e+100 N in magnitude"),       # was a LinAlgError traceback
    (1e80, 1.0, "m is beyond 1e+09 m in magnitude"),   # was an OverflowError traceback
    (1.0, 1e-300, None),                               # was a LinAlgError with objective 1
    (1e8, 1e-300, None),
])
def test_allocator_commands_at_the_edge_of_floating_point_hold_with_a_finite_residual(objective, r_scale,
                                                                                     f_scale, held):
    slave = started(DipoleAllocator, objective=objective, restarts=2)
    r, f, tau = allocator_command()
    slave.r[...], slave.f_cmd[...], slave.tau_cmd[...] = r, f, tau
    assert slave.do_step(0.0, 0.1) and slave.status == 0
    slave.r[...], slave.f_cmd[...], slave.tau_cmd[...] = r * r_scale, f * f_scale, tau * f_scale * r_scale
    assert slave.do_step(0.1, 0.1), last_error(slave)
    assert outputs_finite(slave) and 0.0 <= slave.residual <= 1e300
    if held:
        assert slave.status == 1 and held in slave.log_queue[-1].msg


def test_core_allocator_holds_a_nan_command():
    allocator = CoreAllocator(5, AllocatorSettings())
    r, f, tau = allocator_command()
    assert allocator.solve(r, f, tau).status == 0
    f[1, 1] = math.nan
    held = allocator.solve(r, f, tau)
    assert held.status == 1 and held.residual == 1e300 and "f_cmd[2,2] = nan N is not finite" in held.message
    f[1, 1] = 2 * MAX_COMMAND
    assert allocator.solve(r, f, tau).residual == 1e300


# -- parameters: the ones in effect, whatever was set since -----------------------------------
def test_a_parameter_set_after_initialisation_never_takes_effect_through_a_state_round_trip():
    """Formerly: after a getFMUstate/setFMUstate round trip the illegal mass took effect."""
    reference, slave = started(OrbitPlant), started(OrbitPlant)
    for s in (reference, slave):
        s.inputs.mu_sin[0, 0] = s.inputs.mu_sin[1, 0] = 3e3
        assert s.do_step(0.0, 1.0)
    slave.mass[1] = 1.0   # illegal after initialisation (refused at the FMI level by the shim)
    state = slave._get_fmu_state()
    assert state["mass[2]"] == 200.0
    slave._set_fmu_state(state)
    assert slave.guard.error is None and slave.mass[1] == 200.0 and slave.params.mass[1] == 200.0
    for s in (reference, slave):
        assert s.do_step(1.0, 1.0)
    np.testing.assert_array_equal(slave.X, reference.X)


def test_a_state_with_unusable_parameters_is_refused():
    slave = started(OrbitPlant)
    state = slave._get_fmu_state()
    state["mass[2]"] = -1.0
    slave._set_fmu_state(state)
    assert "mass[2] = -1.0 kg of satellite 2 must be finite and positive" in slave.guard.error
    assert slave.do_step(0.0, 0.1) is False


# -- FMU states: keys, types, shapes, identity, version ---------------------------------------
def _set(state, key, value):
    state[key] = value


def _internal(key, value):
    return lambda state: state[LIFECYCLE]["internal"].__setitem__(key, value)


def _identity(key, value):
    return lambda state: state[LIFECYCLE]["identity"].__setitem__(key, value)


BAD_STATES = [   # (case, slave class, change of a good state after one step, message part)
    ("wrong-shape X", OrbitPlant, _internal("X", np.zeros((5, 3)).tolist()), "X has shape (5, 3), expected"),
    ("X of strings", OrbitPlant, _internal("X", [["1.0"] * 3] * 5), "X has not numbers"),
    ("ragged X", OrbitPlant, _internal("X", [[1.0], [1.0, 2.0]]), "X has not numbers"),
    ("non-finite X", OrbitPlant, _internal("X", np.full((5, 5, 3), np.inf).tolist()), "X is not finite"),
    ("extra internal key", OrbitPlant, _internal("extra", 1),
     "internal part has the fields ['X', 'extra', 'state_out'], expected ['X', 'state_out']"),
    ("extra attribute (was setattr on the slave)", OrbitPlant, lambda s: _set(s, "n", 7), "unknown n"),
    ("missing variable", OrbitPlant, lambda s: s.pop("mass[1]"), "missing mass[1]"),
    ("Real of wrong type", OrbitPlant, lambda s: _set(s, "mass[1]", "200"), "mass[1] = '200' is not of type Real"),
    ("Integer of wrong type", OrbitPlant, lambda s: _set(s, "rw_count", 2.5), "rw_count = 2.5 is not of type Integer"),
    ("Integer beyond 32 bits", OrbitPlant, lambda s: _set(s, "rw_count", 2 ** 40), "is not of type Integer"),
    ("Boolean of wrong type", OrbitPlant, lambda s: _set(s, "gravity_gradient", 1), "is not of type Boolean"),
    ("other model", OrbitPlant, _identity("model", "EmffController"), "saved by 'EmffController'"),
    ("other n", OrbitPlant, _identity("n", 3), "n = 3 satellites"),
    ("other build", OrbitPlant, _identity("guid", "{other}"), None),   # in-process: no GUID to compare
    ("other version", OrbitPlant, _identity("version", STATE_VERSION - 1), "layout version 1"),
    ("no identity", OrbitPlant, lambda s: s[LIFECYCLE].pop("identity"), "lifecycle part has the fields"),
    ("no lifecycle", OrbitPlant, lambda s: s.pop(LIFECYCLE), "no lifecycle part"),
    ("bad clock", OrbitPlant, lambda s: s[LIFECYCLE].__setitem__("clock", [0.0, -1, 0.1]), "clock [0.0, -1, 0.1]"),
    ("nan clock", OrbitPlant, lambda s: s[LIFECYCLE].__setitem__("clock", [math.nan, 1, 0.1]), "clock"),
    ("initialised not bool", OrbitPlant, lambda s: s[LIFECYCLE].__setitem__("initialised", "yes"), "wrong type"),
    ("controller commands short", EmffController, _internal("commands", [[0.0] * 3] * 2), "commands is not a list"),
    ("controller command shape", EmffController, _internal("commands", [[[0.0] * 3] * 5] * 2 + [[0.0]]),
     "hdot_cmd has shape (1,)"),
    ("unloader mu_dc shape", MomentumUnloader, _internal("mu_dc", [0.0] * 3), "mu_dc has shape (3,)"),
    ("allocator outputs", DipoleAllocator, _internal("outputs", [1, 2]), "outputs is not a list of 6"),
    ("allocator retry point", DipoleAllocator,
     lambda s: s[LIFECYCLE]["internal"]["allocator"].__setitem__("retry", [0.0] * 7), "retry point has shape (7,)"),
    ("allocator status", DipoleAllocator,
     lambda s: s[LIFECYCLE]["internal"]["outputs"].__setitem__(3, 7), "status = 7 is not an integer in [0, 3]"),
    ("allocator residual nan", DipoleAllocator,
     lambda s: s[LIFECYCLE]["internal"]["outputs"].__setitem__(2, math.nan), "residual = nan"),
    ("allocator memory missing", DipoleAllocator, _internal("allocator", None), "has no allocator memory"),
    ("allocator memory keys", DipoleAllocator, _internal("allocator", {"last": None}), "allocator memory has"),
    ("allocator last dipoles", DipoleAllocator,
     lambda s: s[LIFECYCLE]["internal"]["allocator"]["last"].__setitem__(0, [1.0]), "last mu_sin has shape (1,)"),
    ("allocator multipliers", DipoleAllocator,
     lambda s: s[LIFECYCLE]["internal"]["allocator"]["last"].__setitem__(6, 3.0), "last multipliers"),
]


@pytest.mark.parametrize("case, cls, change, message", BAD_STATES, ids=[c[0] for c in BAD_STATES])
def test_a_bad_fmu_state_is_refused_with_a_message(case, cls, change, message):
    slave = started(cls)
    if cls is DipoleAllocator:
        slave.r[...], slave.f_cmd[...], slave.tau_cmd[...] = allocator_command()
    assert slave.do_step(0.0, 0.1)
    state = json.loads(json.dumps(slave._get_fmu_state()))   # as serialized
    assert slave.do_step(0.1, 0.1)
    change(state)
    slave._set_fmu_state(state)
    if message is None:
        assert slave.guard.error is None
        return
    assert message in (slave.guard.error or ""), slave.guard.error
    assert "internal error" not in slave.guard.error
    assert outputs_finite(slave)
    assert slave.do_step(0.1, 0.1) is False   # failed until a good state is set


def test_a_good_state_recovers_after_a_refused_one():
    slave = started(OrbitPlant)
    good = slave._get_fmu_state()
    slave._set_fmu_state({"junk": 1})
    assert "not saved by this FMU" in slave.guard.error
    slave._set_fmu_state(good)
    assert slave.guard.error is None and slave.do_step(0.0, 0.1)


@pytest.mark.parametrize("blob, reason", [
    (with_header(b"\xff\xfe", True), "UnicodeDecodeError"), (with_header(b"{not json", True), "JSONDecodeError"),
    (with_header(b"[" * 100000 + b"]" * 100000, True), "RecursionError"), (with_header(b"[1, 2]", True), "list"),
    (b"[1, 2]", "no EMFF-FMU-STATE header"), (with_header(b"[1, 2]", True)[:-1], "truncated: its header announces 6"),
    (with_header(b"[1, 2]", True) + b" ", "too long: its header announces 6 bytes after it, 7 follow"),
    (b"EMFF-FMU-STATE 02 S 0000000000000002\n{}", "header version 2: this FMU reads version 1"),
    (b"EMFF-FMU-STATE 01 X 0000000000000002\n{}", "its EMFF-FMU-STATE header is malformed"),
    (with_header(b'{"_lifecycle": {"initialised": true}}', False), "its header's mode I disagrees"),
])
def test_unreadable_serialized_bytes_are_refused_not_fatal(blob, reason):
    state = EmffSlave._fmu_state_from_bytes(blob)   # pythonfmu calls it outside any instance: must not raise
    slave = started(OrbitPlant)
    slave._set_fmu_state(state)
    assert "these bytes are not an FMU state serialized by this FMU" in slave.guard.error
    assert reason in slave.guard.error


def test_a_state_of_another_satellite_count_is_refused(tmp_path):
    (tmp_path / FILE_NAME).write_text(json.dumps({"satellites": 3}))
    three = start(OrbitPlant, resources=str(tmp_path))
    three.exit_initialization_mode()
    state = json.loads(json.dumps(three._get_fmu_state()))
    slave = started(OrbitPlant)
    slave._set_fmu_state(state)
    assert "n = 3 satellites, not by this FMU ('OrbitPlant', n = 5)" in slave.guard.error


def test_a_state_saved_after_a_failure_keeps_the_failure():
    slave = started(EmffController)
    slave.state["r"][0, 0] = 1e300
    assert slave.do_step(0.0, 0.1) is False
    state = json.loads(json.dumps(slave._get_fmu_state()))
    fresh = started(EmffController)
    fresh._set_fmu_state(state)
    assert "output f_cmd[1,1] = nan" in fresh.guard.error and outputs_finite(fresh)


@pytest.mark.parametrize("cls", SLAVES)
def test_every_slave_round_trips_its_state(cls):
    slave = started(cls)
    if cls is DipoleAllocator:
        slave.r[...], slave.f_cmd[...], slave.tau_cmd[...] = allocator_command()
    assert slave.do_step(0.0, 0.1)
    state = json.loads(json.dumps(slave._get_fmu_state()))
    assert state[LIFECYCLE]["identity"] == {"model": cls.__name__, "guid": None, "n": 5, "version": STATE_VERSION}
    slave._set_fmu_state(state)
    assert slave.guard.error is None and slave.do_step(0.1, 0.1)


@pytest.mark.parametrize("cls", SLAVES)
def test_a_state_saved_in_initialization_mode_after_a_get_round_trips(cls):
    slave = start(cls)
    if cls is DipoleAllocator:
        slave.r[...], slave.f_cmd[...], slave.tau_cmd[...] = allocator_command()
    output = next(vr for vr, var in slave.vars.items() if var.causality.name == "output")
    before = slave.get_real([output])
    state = json.loads(json.dumps(slave._get_fmu_state()))
    fresh = start(cls)
    fresh._set_fmu_state(state)
    assert fresh.guard.error is None and fresh.get_real([output]) == before
    fresh.exit_initialization_mode()
    assert fresh.guard.error is None and fresh.do_step(0.0, 0.1)


def test_a_non_finite_input_set_in_initialization_mode_is_an_error_at_exit():
    """f_em and tau_em are outputs of the dipole inputs from the start: never NaN with status OK."""
    slave = start(OrbitPlant)
    slave.inputs.mu_sin[1, 2] = math.nan
    slave.exit_initialization_mode()
    assert slave.guard.error == "mu_sin[2,3] = nan is not finite (satellite 2)" and outputs_finite(slave)
