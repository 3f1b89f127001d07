"""Physics of the plants: the behaviours the paper describes, and RK4 accuracy."""

import numpy as np
import pytest

from symrl_plants.dynamics import ARM_SUBSTEPS, HOPPER_SUBSTEPS
from symrl_plants.heuristics import hopper_heuristic
from symrl_plants.specs import make_plant, spec_of


def foot_flights(y2, ts):
    """(start time, apex) of each interval with the foot off the ground."""
    flights, start = [], None
    for k, airborne in enumerate(y2 > 0.0):
        if airborne and start is None:
            start = k
        elif not airborne and start is not None:
            flights.append((start * ts, float(y2[start:k].max())))
            start = None
    return flights


def test_hopper_unforced_lands_bounces_and_stays_down():
    hopper = make_plant("hopper")
    x = hopper.simulate(hopper.default_state, np.zeros(5000))  # 10 s
    y2 = x[:, 2]
    landing = np.argmax(y2 <= 0.0) * hopper.ts
    assert landing == pytest.approx(0.216, abs=0.004)  # free fall, slowed by the foot damper
    flights = foot_flights(y2[int(landing / hopper.ts):], hopper.ts)
    apexes = [apex for _, apex in flights]
    assert apexes[0] > 0.10  # it jumps once (15.5 cm measured)
    assert all(a > b for a, b in zip(apexes, apexes[1:]))  # and every lift-off is lower
    late = [apex for t, apex in flights if t > 3.0]
    assert late and max(late) < 0.01  # after 3 s: millimetre lift-offs only
    assert np.all(y2 >= 0.0)


def test_hopper_heuristic_keeps_it_hopping():
    hopper = make_plant("hopper")
    x = np.array(hopper.default_state)
    y = [hopper.output(x)]
    for _ in range(5000):
        u = hopper_heuristic(y[-1][0], y[-2][0] if len(y) > 1 else y[-1][0])
        x = hopper.step(x, u)
        y.append(hopper.output(x))
    y2 = np.array(y)[:, 1]
    last_two_seconds = y2[-1000:]
    assert last_two_seconds.max() > 0.2
    assert (last_two_seconds == 0.0).any()  # and it still touches down


def arm_energy(arm, x):
    alpha, omega = x[..., 0], x[..., 1]
    return 0.5 * arm.J * omega**2 + arm.m * arm.g * arm.l * (1.0 - np.cos(alpha))


def test_arm_released_settles_down_losing_energy():
    arm = make_plant("arm")
    x = arm.simulate([np.pi / 2, 0.0], np.zeros(200))  # 10 s
    energy = arm_energy(arm, x)
    # Friction holds it wherever gravity cannot beat Coulomb friction c.
    stiction_angle = np.arcsin(arm.c / (arm.m * arm.g * arm.l))
    assert abs(x[-1, 0]) <= stiction_angle + 1e-6
    # At rest: sign friction chatters the velocity by mrad/s around 0, the angle holds.
    assert np.ptp(x[-20:, 0]) < 1e-3
    # Monotone up to RK4 error at the friction discontinuity.
    assert np.max(np.diff(energy)) < 1e-6 * energy[0]
    assert energy[-1] < 0.01 * energy[0]


def test_arm_held_voltage_reaches_steady_state_velocity():
    u = 5.0
    # Without gravity the balance K/R u = (b + K^2/R) w + c has one solution.
    arm = make_plant("arm", g=0.0)  # (a horizontal arm; a mass must be > 0)
    w_ss = (arm.K / arm.R * u - arm.c) / (arm.b + arm.K**2 / arm.R)
    x = arm.simulate([0.0, 0.0], np.full(400, u))  # 20 s, 34 time constants
    assert x[-1, 1] == pytest.approx(w_ss, rel=1e-6)
    # With gravity it spins over the top (motor torque 0.0282 > mgl 0.0227 N m),
    # and its mean velocity is close to that balance.
    arm = make_plant("arm")
    x = arm.simulate([0.0, 0.0], np.full(200, u))
    mean_w = (x[-1, 0] - x[-41, 0]) / (40 * arm.ts)
    assert mean_w == pytest.approx(w_ss, rel=0.05)


def test_saturation_and_state_checks():
    arm = make_plant("arm")
    assert arm.saturate(7.0) == 5.0 and arm.saturate(-9.0) == -5.0
    np.testing.assert_array_equal(arm.step([0.3, 0.0], 50.0), arm.step([0.3, 0.0], 5.0))
    with pytest.raises(ValueError, match="2 entries"):
        arm.check_state([0.0])
    with pytest.raises(ValueError, match="finite"):
        make_plant("hopper").check_state([1.0, np.nan, 0.0, 0.0])
    with pytest.raises(ValueError, match="unknown plant"):
        make_plant("crane")
    with pytest.raises(ValueError, match="no parameter"):
        make_plant("arm", mass=1.0)


def max_error(plant_name, substeps, x0, inputs, ref_substeps, outputs):
    ref = make_plant(plant_name, substeps=ref_substeps).simulate(x0, inputs)
    got = make_plant(plant_name, substeps=substeps).simulate(x0, inputs)
    return np.abs(got[:, outputs] - ref[:, outputs]).max()


def test_rk4_fourth_order_without_velocity_reversal():
    # Spinning at 5 V from 5 rad/s: the velocity never crosses 0, the ODE is smooth.
    inputs = np.full(20, 5.0)
    errors = [max_error("arm", n, [0.0, 5.0], inputs, 2000, [0]) for n in (2, 4, 8)]
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    print(f"\narm smooth: max error vs 2000 sub-steps {errors}, observed orders {orders}")
    assert np.all(orders > 3.5)


def one_step_errors(plant_name, substeps, x0, inputs, ref_substeps):
    ref_plant = make_plant(plant_name, substeps=ref_substeps)
    plant = make_plant(plant_name, substeps=substeps)
    ref = ref_plant.simulate(x0, inputs)
    errs = [plant.output(plant.step(ref[k], u)) - plant.output(ref[k + 1]) for k, u in enumerate(inputs)]
    return np.abs(np.array(errs))


@pytest.mark.slow
def test_default_substeps_are_well_below_model_rmse():
    """The default sub-steps, measured against a 1000-sub-step reference."""
    rng = np.random.default_rng(7)
    u_arm = rng.integers(-5, 6, 200).astype(float)  # many velocity reversals
    arm_err = one_step_errors("arm", ARM_SUBSTEPS, [0.0, 0.0], u_arm, 1000)
    drift = max_error("arm", 10, [0.0, 0.0], u_arm, 100, [0])
    print(
        f"\narm, {ARM_SUBSTEPS} sub-steps: one-step error rms {np.sqrt(np.mean(arm_err**2)):.2e} "
        f"max {arm_err.max():.2e} rad; 10 vs 100 sub-steps drift {drift:.2e} rad over 200 steps"
    )
    # The paper's best arm model has RMSE 4.43e-3 rad.
    assert np.sqrt(np.mean(arm_err**2)) < 4.43e-4
    u_hop = rng.choice(np.array(spec_of("hopper").actions), 2000)
    hop_err = one_step_errors("hopper", HOPPER_SUBSTEPS, [1.2, 0.0, 0.2, 0.0], u_hop, 200)
    print(f"hopper, {HOPPER_SUBSTEPS} sub-steps: one-step error max {hop_err.max():.2e} m")
    # The paper's best hopper y1 model has RMSE 2.30e-6 m.
    assert hop_err.max() < 2.3e-7


# ---------------------------------------------------------------- cart-pole


def cartpole_jacobian(plant, state, u=0.0, eps=1e-6):
    """d(deriv)/d(state) by central differences."""
    state = np.asarray(state, dtype=float)
    cols = []
    for i in range(4):
        d = np.zeros(4)
        d[i] = eps
        cols.append((plant.deriv(state + d, u) - plant.deriv(state - d, u)) / (2 * eps))
    return np.column_stack(cols)


def test_cartpole_conserves_energy_without_friction_and_input():
    cp = make_plant("cartpole", b=0.0)
    x = cp.simulate([0.0, 0.0, 2.5, 0.0], np.zeros(200))  # 10 s of large swings, the cart rocking
    energy = cp.energy(x)
    assert np.ptp(energy) < 2e-6 * abs(energy[0])  # 5.8e-7 measured
    assert np.ptp(x[:, 2]) > 3.0  # it did swing (over the top and back)
    with_friction = make_plant("cartpole").simulate([0.0, 0.0, 2.5, 0.0], np.zeros(200))
    assert make_plant("cartpole").energy(with_friction[-1]) < energy[0] - 0.01  # friction takes some


def test_cartpole_linearisation_at_hanging_and_upright():
    cp = make_plant("cartpole")
    M, m, l, g, b = cp.M, cp.m, cp.l, cp.g, cp.b  # noqa: E741 (the plant's symbols)
    den = 4 * M + m
    # Small angles phi about the rest: x_dd = (4 (u - b v) + 3 m g phi) / (4 M + m) at both; theta_dd =
    # -3/(2l) (x_dd + g phi) hanging, +3/(2l) (x_dd + g phi) upright (derived by hand from the equations).
    for theta0, sign in ((0.0, -1.0), (np.pi, 1.0)):
        a = np.array([[0, 1, 0, 0], [0, -4 * b / den, 3 * m * g / den, 0], [0, 0, 0, 1],
                      [0, sign * 1.5 / l * (-4 * b / den), sign * 1.5 / l * (3 * m * g / den + g), 0]])
        got = cartpole_jacobian(cp, [0.0, 0.0, theta0, 0.0])
        np.testing.assert_allclose(got, a, atol=1e-6)
        du = (cp.deriv(np.array([0, 0, theta0, 0.0]), 1e-3) - cp.deriv(np.array([0, 0, theta0, 0.0]), -1e-3)) / 2e-3
        np.testing.assert_allclose(du, [0, 4 / den, 0, sign * 1.5 / l * 4 / den], atol=1e-8)
    # Upright is unstable (a positive eigenvalue), hanging is not.
    assert max(np.linalg.eigvals(cartpole_jacobian(cp, [0, 0, np.pi, 0])).real) > 1.0
    assert max(np.linalg.eigvals(cartpole_jacobian(cp, [0, 0, 0.0, 0])).real) < 1e-9


def test_cartpole_rk4_converges_to_a_fine_reference():
    reference = make_plant("cartpole", substeps=1000)
    inputs = np.sin(np.arange(40) * 0.3) * 3.0  # a smooth push, 2 s, that keeps off the stops
    start = [0.0, 0.0, 0.3, 0.0]
    ref = reference.simulate(start, inputs)
    errors = [np.abs(make_plant("cartpole", substeps=n).simulate(start, inputs) - ref)[:, [0, 2]].max()
              for n in (2, 4)]
    assert np.abs(ref[:, 0]).max() < 1.4
    assert errors[0] / errors[1] > 12  # 4th order: 16x per halving (15.6x measured)
    default = make_plant("cartpole").simulate(start, inputs)
    assert np.abs(default - ref)[:, [0, 2]].max() < 1e-6


def test_cartpole_end_stops_hold_the_cart_and_keep_the_poles_momentum():
    cp = make_plant("cartpole")
    x = cp.simulate([1.4, 2.0, 0.5, 0.0], np.full(10, 10.0))  # driven into the right stop
    assert np.all(np.abs(x[:, 0]) <= cp.track)
    hit = int(np.argmax(x[:, 0] == cp.track))
    assert hit > 0 and np.all(x[hit:, 0] == cp.track) and np.all(x[hit:, 1] == 0.0)
    # The stop's impulse acts on x alone: the pole's generalised momentum across it is kept.
    state = np.array([cp.track + 1e-3, 1.0, 0.4, 0.2])
    stopped = cp.constrain(state)
    p_theta = lambda s: cp.m * cp.l / 2 * np.cos(s[2]) * s[1] + cp.m * cp.l**2 / 3 * s[3]  # noqa: E731
    assert stopped[0] == cp.track and stopped[1] == 0.0
    assert p_theta(stopped) == pytest.approx(p_theta(state), rel=1e-12)
    assert cp.constrain(np.array([0.5, 1.0, 0.4, 0.2])).tolist() == [0.5, 1.0, 0.4, 0.2]
    with pytest.raises(ValueError, match="track"):
        make_plant("cartpole", track=0.0)
