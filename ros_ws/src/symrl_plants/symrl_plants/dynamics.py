"""Plant dynamics of the paper's benchmarks, in pure numpy (no ROS import).

Each plant is a continuous-time ODE integrated by fixed-step RK4 (the paper's
integrator) with ``substeps`` equal steps per sampling period Ts, and a
zero-order hold on the input over the period.

State vectors are in the paper's order:
  arm    [alpha, alpha_dot]      (eq. 14; alpha = 0 points down, pi up)
  hopper [y1, v1, y2, v2]        (eqs. 9-11 with x fixed to 0)
  cartpole [x, x_dot, theta, theta_dot]  (theta = 0 hanging, pi upright)

Only ``output(state)`` is meant to leave a simulator: the method is
input-output and a learner must never see the hidden velocities.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

# Default RK4 sub-steps per Ts, measured by test/test_dynamics.py against a
# 1000-sub-step reference (figures from one run on the 2-core dev machine):
#  - arm, 10 sub-steps (h = 5 ms): on a smooth trajectory (no velocity
#    reversal) RK4 shows its 4th order (observed 4.6); under random inputs the
#    sign friction makes the ODE discontinuous at zero velocity, and the
#    one-step error is rms 1.1e-4, max 5.6e-4 rad, 40x below the paper's best
#    model RMSE 4.43e-3. Long free runs still drift apart (10 vs 100 sub-steps:
#    1.1e-2 rad over 200 random steps) because stick-slip amplifies small
#    differences; more sub-steps do not remove that, they move it.
#  - hopper, 4 sub-steps (h = 0.5 ms): one-step error max 1.3e-8 m, 180x
#    below the best y1 RMSE 2.30e-6; the contact clamp acts per sub-step.
#  - cartpole, 10 sub-steps (h = 5 ms): one-step error max 1.9e-8 (m and rad)
#    over 200 steps of uniform random forces in [-10, 10] N, 50000x below the
#    learnt models' 1e-3 (issue 26).
ARM_SUBSTEPS = 10
HOPPER_SUBSTEPS = 4
CARTPOLE_SUBSTEPS = 10


def rk4_step(deriv, state: np.ndarray, u: float, h: float) -> np.ndarray:
    """One classical fourth-order Runge-Kutta step of dx/dt = deriv(x, u)."""
    k1 = deriv(state, u)
    k2 = deriv(state + 0.5 * h * k1, u)
    k3 = deriv(state + 0.5 * h * k2, u)
    k4 = deriv(state + h * k3, u)
    return state + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


@dataclass(frozen=True, kw_only=True)
class Plant:
    """What every simulated plant declares, and the integration loop they share.

    name, ts, the input limits and the output names are the plant's facts of
    record in specs.py, which builds plants (``make_plant``); a model class
    adds what only the model knows: its states, which of them are measured,
    its default state, its physical parameters.
    """

    # The physical parameters a user may change (plant_sim's ``physics``, evaluate's
    # --physics), with the ones that must be > 0 and the ones that must be >= 0.
    POSITIVE: ClassVar[tuple[str, ...]] = ()
    NONNEGATIVE: ClassVar[tuple[str, ...]] = ()

    name: str
    ts: float
    output_names: tuple[str, ...]
    u_min: float
    u_max: float
    state_names: tuple[str, ...]
    output_index: tuple[int, ...]  # which state entries are measured
    default_state: tuple[float, ...]
    substeps: int

    def __post_init__(self):
        if self.substeps < 1:
            raise ValueError(f"{self.name}: substeps must be >= 1, got {self.substeps}")
        if not (self.ts > 0 and self.u_min <= self.u_max):
            raise ValueError(f"{self.name}: needs ts > 0 and u_min <= u_max, got ts={self.ts}, "
                             f"limits [{self.u_min}, {self.u_max}]")
        if len(self.output_names) != len(self.output_index):
            raise ValueError(f"{self.name}: {len(self.output_names)} output names for "
                             f"{len(self.output_index)} measured states")
        for key in self.POSITIVE + self.NONNEGATIVE:
            v = getattr(self, key)
            if not np.isfinite(v) or v < 0 or (v == 0 and key in self.POSITIVE):
                bound = "> 0" if key in self.POSITIVE else ">= 0"
                raise ValueError(f"{self.name}: parameter {key} must be finite and {bound}, got {v!r}")

    def physics(self) -> dict[str, float]:
        """The physical parameters and their values (what the overrides may change)."""
        return {k: float(getattr(self, k)) for k in self.POSITIVE + self.NONNEGATIVE}

    def saturate(self, u: float) -> float:
        """The input actually applied: clipped to [u_min, u_max]."""
        return float(min(max(float(u), self.u_min), self.u_max))

    def check_state(self, state) -> np.ndarray:
        """A state vector as float array, or ValueError naming what is wrong."""
        x = np.asarray(state, dtype=float).reshape(-1)
        if x.size != len(self.state_names):
            raise ValueError(
                f"{self.name}: state must have {len(self.state_names)} entries "
                f"{list(self.state_names)}, got {x.size}"
            )
        if not np.all(np.isfinite(x)):
            raise ValueError(f"{self.name}: state must be finite, got {x.tolist()}")
        return x

    def output(self, state: np.ndarray) -> np.ndarray:
        return np.asarray(state, dtype=float)[list(self.output_index)]

    def deriv(self, state: np.ndarray, u: float) -> np.ndarray:
        raise NotImplementedError

    def constrain(self, state: np.ndarray) -> np.ndarray:
        """Applied after each sub-step (e.g. ground contact); identity by default."""
        return state

    def step(self, state, u: float) -> np.ndarray:
        """Advance one sampling period Ts under the saturated input u (ZOH)."""
        u = self.saturate(u)
        x = np.asarray(state, dtype=float)
        h = self.ts / self.substeps
        for _ in range(self.substeps):
            x = self.constrain(rk4_step(self.deriv, x, u, h))
        return x

    def simulate(self, state, inputs) -> np.ndarray:
        """States x_0..x_N for inputs u_0..u_{N-1}; row k is x_k."""
        x = self.check_state(state)
        out = [x]
        for u in inputs:
            x = self.step(x, u)
            out.append(x)
        return np.array(out)


@dataclass(frozen=True, kw_only=True)
class ArmPlant(Plant):
    """1-DOF robot arm, eq. (14), with the paper's parameters (section III-B)."""

    POSITIVE: ClassVar[tuple[str, ...]] = ("J", "R", "m", "l", "K")
    NONNEGATIVE: ClassVar[tuple[str, ...]] = ("g", "b", "c")  # g = 0: an arm that turns in a horizontal plane
    state_names: tuple[str, ...] = ("alpha", "alpha_dot")
    output_index: tuple[int, ...] = (0,)
    default_state: tuple[float, ...] = (0.0, 0.0)
    substeps: int = ARM_SUBSTEPS
    J: float = 1.7937e-4  # kg m^2
    R: float = 9.5  # Ohm
    g: float = 9.81  # m s^-2
    m: float = 0.055  # kg
    l: float = 0.042  # m  # noqa: E741 (the paper's symbol for the arm's length)
    b: float = 1.94e-5  # N m s rad^-1
    K: float = 0.0536  # N m A^-1
    c: float = 8.5e-4  # kg m^2 s^-2 (Coulomb friction)

    def deriv(self, state, u):
        alpha, omega = state
        torque = (
            self.K / self.R * u
            - self.m * self.g * self.l * np.sin(alpha)
            - (self.b + self.K**2 / self.R) * omega
            - self.c * np.sign(omega)
        )
        return np.array([omega, torque / self.J])


@dataclass(frozen=True, kw_only=True)
class HopperPlant(Plant):
    """Vertical hopping robot, eqs. (9)-(11) with x fixed to 0 (section III-A).

    The spring force acts on body and foot in opposite directions; the foot
    alone is damped by b. kappa = kappa_nominal + u.
    """

    POSITIVE: ClassVar[tuple[str, ...]] = ("g", "m1", "m2", "L0", "kappa_nominal")
    NONNEGATIVE: ClassVar[tuple[str, ...]] = ("b",)
    state_names: tuple[str, ...] = ("y1", "v1", "y2", "v2")
    output_index: tuple[int, ...] = (0, 2)
    default_state: tuple[float, ...] = (1.2, 0.0, 0.2, 0.0)
    substeps: int = HOPPER_SUBSTEPS
    g: float = 9.81
    m1: float = 10.0  # body, kg
    m2: float = 2.0  # foot, kg
    L0: float = 1.0  # spring rest length, m
    b: float = 10.0  # foot damping, kg s^-1
    kappa_nominal: float = 1000.0  # kg s^-2

    def deriv(self, state, u):
        y1, v1, y2, v2 = state
        dy = y1 - y2
        length = abs(dy)
        kappa = self.kappa_nominal + u
        # kappa * dy / l * (L0 - l): the spring's push on the body along +y.
        push = kappa * dy / length * (self.L0 - length) if length > 0.0 else 0.0
        a1 = -self.g + push / self.m1
        a2 = -self.g - push / self.m2 - self.b / self.m2 * v2
        return np.array([v1, a1, v2, a2])

    def constrain(self, state):
        # Ground contact as in the paper: y2 = v2 = 0 whenever a step gives y2 < 0.
        below = state[2] < 0.0
        if not np.any(below):
            return state
        state = np.array(state, dtype=float)
        state[2] = np.where(below, 0.0, state[2])
        state[3] = np.where(below, 0.0, state[3])
        return state


@dataclass(frozen=True, kw_only=True)
class CartPolePlant(Plant):
    """A cart on a track with a pole on a pivot, pushed by a horizontal force u (N), after PILCO's cart-pole
    (Deisenroth & Rasmussen 2011; ``dynamics_cp.m`` of the PILCO code) with the masses, length and friction
    of the issue that asked for it (#26). theta = 0 hangs down, pi is upright.

    Derivation (Lagrange; docs/design/cartpole.md). The pole is a uniform rod of mass m and length l on a
    frictionless pivot; its centre of mass at (x + l/2 sin theta, -l/2 cos theta). With F = u - b x_dot,

        T = 1/2 (M + m) x_dot^2 + 1/2 m l cos(theta) x_dot theta_dot + 1/6 m l^2 theta_dot^2
        V = -1/2 m g l cos(theta)

    give (M + m) x_dd + m l/2 (cos(theta) theta_dd - sin(theta) theta_dot^2) = F and
    m l/2 cos(theta) x_dd + m l^2/3 theta_dd + m g l/2 sin(theta) = 0, solved for the accelerations:

        x_dd     = (2 m l sin(theta) theta_dot^2 + 3 m g sin(theta) cos(theta) + 4 F) / (4 (M + m) - 3 m cos^2)
        theta_dd = -3 / (2 l) (cos(theta) x_dd + g sin(theta))

    which is dynamics_cp.m's pair (its dz(2), dz(3)) written in x_dd.

    The track ends at +-track (end stops, inelastic): a sub-step that leaves the track puts the cart on the
    stop at rest. The stop's impulse acts on x alone, so the pole's generalised momentum
    p_theta = m l/2 cos(theta) x_dot + m l^2/3 theta_dot is kept: theta_dot jumps by
    3 / (2 l) cos(theta) x_dot (the cart's lost velocity). A run that reaches a stop is a failed run (the
    spec's output limits, which judge every closed loop).
    """

    POSITIVE: ClassVar[tuple[str, ...]] = ("M", "m", "l", "g", "track")
    NONNEGATIVE: ClassVar[tuple[str, ...]] = ("b",)
    state_names: tuple[str, ...] = ("x", "x_dot", "theta", "theta_dot")
    output_index: tuple[int, ...] = (0, 2)
    default_state: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0)
    substeps: int = CARTPOLE_SUBSTEPS
    M: float = 0.5  # cart, kg
    m: float = 0.5  # pole, kg
    l: float = 0.6  # pole length, m  # noqa: E741 (PILCO's symbol)
    b: float = 0.1  # cart friction, N s m^-1
    g: float = 9.82  # m s^-2 (PILCO's)
    track: float = 1.5  # the end stops at +-track, m

    def deriv(self, state, u):
        _, v, theta, omega = state
        s, c = np.sin(theta), np.cos(theta)
        force = u - self.b * v
        m, l = self.m, self.l  # noqa: E741 (PILCO's symbol)
        x_dd = (2 * m * l * s * omega**2 + 3 * m * self.g * s * c + 4 * force) / (4 * (self.M + m) - 3 * m * c**2)
        theta_dd = -3.0 / (2.0 * l) * (c * x_dd + self.g * s)
        return np.array([v, x_dd, omega, theta_dd])

    def energy(self, state) -> np.ndarray:
        """Kinetic plus potential energy (J) of states (..., 4): conserved without friction and input."""
        x = np.asarray(state, dtype=float)
        v, theta, omega = x[..., 1], x[..., 2], x[..., 3]
        m, l = self.m, self.l  # noqa: E741
        kinetic = 0.5 * (self.M + m) * v**2 + 0.5 * m * l * np.cos(theta) * v * omega + m * l**2 * omega**2 / 6
        return kinetic - 0.5 * m * self.g * l * np.cos(theta)

    def constrain(self, state):
        """One state (4,) or many (4, n) at once (optimal.vector_step)."""
        out = np.abs(state[0]) > self.track
        if not np.any(out):
            return state
        state = np.array(state, dtype=float)
        state[3] = np.where(out, state[3] + 1.5 / self.l * np.cos(state[2]) * state[1], state[3])  # p_theta kept
        state[1] = np.where(out, 0.0, state[1])
        state[0] = np.where(out, np.copysign(self.track, state[0]), state[0])
        return state


__all__ = [
    "ARM_SUBSTEPS",
    "CARTPOLE_SUBSTEPS",
    "CartPolePlant",
    "HOPPER_SUBSTEPS",
    "ArmPlant",
    "HopperPlant",
    "Plant",
    "rk4_step",
]
