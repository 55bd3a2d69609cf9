"""PdController: a PD formation controller for the EMFF-FMI systems, as a pythonfmu FMU.

It has the interface of the controller role of the project's SSPs (ssp/*.ssp), for N = 5
satellites (frame I: inertial, origin at the formation's centre of mass; B_j: body frame of
satellite j):

* inputs   r[j,k] (m, frame I), v[j,k] (m/s, frame I), sigma[j,k] (1, MRP of B_j relative to I),
           omega[j,k] (rad/s, body frame B_j), h[j,k] (N.m.s, wheel momentum, body frame B_j);
* outputs  f_cmd[j,k] (N, frame I), tau_cmd[j,k] (N.m, frame I): the EM force and torque the
           dipole allocator is to generate on satellite j; hdot_cmd[j,k] (N.m, body frame B_j):
           the wheel torque dh_j/dt;
* parameters bound by the SSPs: rw_count (satellites 1..rw_count carry wheels), r_d[j,k] (m,
           frame I, target positions); its own: mass[j] (kg) and the gains below.

The law (j = 1..N, m = rw_count, C_j = C^{B_j/I} the rotation from I to B_j):

    position   f_j = mass_j (omega_p^2 (r_d,j - r_j) - 2 zeta_p omega_p v_j),  minus the mean over j
    attitude   t_j = -(k_sigma sigma_j + k_omega omega_j)                       (N.m, body frame B_j)
    torques    tau_j = C_j^T t_j for j > m (no wheels: the EM torque turns the satellite);
               tau_j = -(1/m) sum_k (r_k x f_k + [k > m] tau_k) for j <= m
    wheels     hdot_j = C_j tau_j - t_j for j <= m (the wheel takes the EM torque and applies t_j
               to the body), 0 for j > m

Subtracting the mean force makes sum_j f_j = 0 (EM forces are internal), and the wheel-carrying
satellites' torques make sum_j (r_j x f_j + tau_j) = 0: the allocator can only generate commands
that conserve the formation's linear and angular momentum. Attitude targets are sigma = 0 (B_j
aligned with I). The wheel momenta h are inputs of the contract that this law does not use. The
law feeds nothing forward, so the gravity-gradient (tidal) acceleration leaves a steady position
offset of about a_tidal / omega_p^2.
"""
from __future__ import annotations

import numpy as np
from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real

N = 5                              # satellites
AXES = 3
S15, C15 = 10.0 * np.sin(np.radians(15.0)), 10.0 * np.cos(np.radians(15.0))
MAINTENANCE_TARGETS = np.array([   # r_d (m, frame I) of the maintenance case, until the SSP binds its own
    [-S15, C15, -2.0], [-C15, S15, 2.0], [S15, -C15, -2.0], [C15, -S15, 2.0], [0.0, 0.0, 0.0]])


def mrp_to_dcm(sigma: np.ndarray) -> np.ndarray:
    """C^{B/I} (n, 3, 3) of the MRPs ``sigma`` (n, 3) of B relative to I."""
    s2 = np.einsum("jk,jk->j", sigma, sigma)[:, None, None]
    cross = np.zeros(sigma.shape + (3,))
    cross[:, 0, 1], cross[:, 0, 2], cross[:, 1, 2] = -sigma[:, 2], sigma[:, 1], -sigma[:, 0]
    cross -= np.transpose(cross, (0, 2, 1))
    return np.eye(3) + (8.0 * cross @ cross - 4.0 * (1.0 - s2) * cross) / (1.0 + s2) ** 2


def pd_law(r, v, sigma, omega, rw_count, r_d, mass, omega_p, zeta_p, k_sigma, k_omega):
    """(f_cmd, tau_cmd, hdot_cmd), each (n, 3), of the state (n, 3 each) as the module docstring says."""
    n = r.shape[0]
    m = int(rw_count)
    f = mass[:, None] * (omega_p ** 2 * (r_d - r) - 2.0 * zeta_p * omega_p * v)
    f -= f.mean(axis=0)                                   # sum_j f_j = 0
    C = mrp_to_dcm(sigma)                                 # I -> B_j
    t_body = -(k_sigma * sigma + k_omega * omega)         # attitude torque on each body, frame B_j
    tau = np.zeros((n, 3))
    tau[m:] = np.einsum("jlk,jl->jk", C[m:], t_body[m:])  # C_j^T t_j: the EM torque turns the body
    carriers = m if m > 0 else n                          # satellites 1..carriers take the formation's torque
    tau[:carriers] -= (np.cross(r, f).sum(axis=0) + tau.sum(axis=0)) / carriers   # sum_j (r_j x f_j + tau_j) = 0
    hdot = np.zeros((n, 3))
    hdot[:m] = np.einsum("jkl,jl->jk", C[:m], tau[:m]) - t_body[:m]
    return f, tau, hdot


class PdController(Fmi2Slave):
    """The FMU: the law above, its commands computed in doStep from the inputs at the step's start
    and held over the step."""

    author = "EMFF-FMI controller template"
    description = "PD formation controller conserving linear and angular momentum (controller template)"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.state = {name: np.zeros((N, AXES)) for name in ("r", "v", "sigma", "omega", "h")}
        self.commands = {name: np.zeros((N, AXES)) for name in ("f_cmd", "tau_cmd", "hdot_cmd")}
        self.r_d = MAINTENANCE_TARGETS.copy()
        self.mass = np.full(N, 200.0)
        self.rw_count = N
        self.omega_p = 0.1
        self.zeta_p = 1.0
        self.k_sigma = 10.0
        self.k_omega = 15.0
        state = {"r": "position of satellite {j}, {axis}, frame I (m)",
                 "v": "velocity of satellite {j}, {axis}, frame I (m/s)",
                 "sigma": "MRP of B_{j} relative to I, {axis} (1)",
                 "omega": "angular velocity of B_{j} relative to I, {axis}, body frame B_{j} (rad/s)",
                 "h": "wheel angular momentum of satellite {j}, {axis}, body frame B_{j} (N.m.s)"}
        commands = {"f_cmd": "commanded EM force on satellite {j}, {axis}, frame I (N)",
                    "tau_cmd": "commanded EM torque on satellite {j}, {axis}, frame I (N.m)",
                    "hdot_cmd": "commanded wheel torque dh/dt of satellite {j}, {axis}, body frame B_{j} (N.m)"}
        for name, text in state.items():
            self._array(name, self.state[name], text, Fmi2Causality.input)
        for name, text in commands.items():
            self._array(name, self.commands[name], text, Fmi2Causality.output)
        self.register_variable(Integer("rw_count", causality=Fmi2Causality.parameter,
                                       variability=Fmi2Variability.fixed,
                                       description="number of wheel-carrying satellites: 1..rw_count carry wheels"))
        self._array("r_d", self.r_d, "target position of satellite {j}, {axis}, frame I (m)", Fmi2Causality.parameter)
        for j in range(N):
            self.register_variable(Real(f"mass[{j + 1}]", causality=Fmi2Causality.parameter,
                                        variability=Fmi2Variability.fixed,
                                        description=f"mass of satellite {j + 1} (kg)",
                                        getter=lambda j=j: float(self.mass[j]),
                                        setter=lambda value, j=j: self.mass.__setitem__(j, value)))
        for name, text in (("omega_p", "position loop natural frequency (rad/s)"),
                           ("zeta_p", "position loop damping ratio (1)"),
                           ("k_sigma", "attitude gain on the MRP sigma_j (N.m)"),
                           ("k_omega", "attitude gain on the body rate omega_j (N.m.s)")):
            self.register_variable(Real(name, causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed,
                                        description=text))

    def _array(self, name, array, text, causality):
        """Register the (N, 3) ``array`` as the variables ``name[j,k]`` (1-based) of ``causality``,
        parameters fixed; ``text`` is their description with {j} and {axis}."""
        for j in range(N):
            for k in range(AXES):
                fixed = {"variability": Fmi2Variability.fixed} if causality == Fmi2Causality.parameter else {}
                setter = None if causality == Fmi2Causality.output else (
                    lambda value, j=j, k=k: array.__setitem__((j, k), value))
                self.register_variable(Real(f"{name}[{j + 1},{k + 1}]", causality=causality,
                                            description=text.format(j=j + 1, axis="xyz"[k]),
                                            getter=lambda j=j, k=k: float(array[j, k]), setter=setter, **fixed))

    def do_step(self, current_time, step_size):
        s = self.state
        f, tau, hdot = pd_law(s["r"], s["v"], s["sigma"], s["omega"], self.rw_count, self.r_d, self.mass,
                              self.omega_p, self.zeta_p, self.k_sigma, self.k_omega)
        self.commands["f_cmd"][...], self.commands["tau_cmd"][...], self.commands["hdot_cmd"][...] = f, tau, hdot
        return True
