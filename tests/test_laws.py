"""Every law: shapes for n joints, signs, convergence, adaptation, bad input."""

import numpy as np
import pytest

from rbfntsm_controller.errors import InputError, NonFiniteOutputError
from rbfntsm_controller.laws import (
    ComputedTorque,
    EffortPid,
    Ntsmc,
    Rbfntsmstw,
    SuperTwisting,
    TimeDelayPd,
)

GAMMA = 11 / 9


class DoubleIntegrator:
    """``m ddq = tau`` per joint: the plant on which TDE with Mbar = m is exact."""

    def __init__(self, mass):
        self.mass = np.asarray(mass, dtype=float)

    def mass_matrix(self, q):
        return np.diag(self.mass)

    def nonlinear_effects(self, q, dq):
        return np.zeros_like(q)


def build(name, n, **overrides):
    ones = np.ones(n)
    sliding = dict(lambda_=1.5 * ones, gamma=GAMMA, mbar=2.0 * ones)
    if name == "ntsmc":
        return Ntsmc(k_sw=3 * ones, **{**sliding, **overrides})
    if name == "stw":
        return SuperTwisting(alpha=ones, beta=2 * ones, **{**sliding, **overrides})
    if name == "rbfntsmstw":
        networks = dict(nodes1=[18] * n, nodes2=[25] * n, sigma1=0.2 * ones, sigma2=0.2 * ones,
                        delta1=40 * ones, delta2=15 * ones)
        return Rbfntsmstw(**{**networks, **sliding, **overrides})
    if name == "tdc":
        return TimeDelayPd(kp=100 * ones, kd=20 * ones, mbar=2.0 * ones, **overrides)
    if name == "ctc":
        return ComputedTorque(model=DoubleIntegrator(2.0 * ones), kp=100 * ones, kd=20 * ones,
                              **overrides)
    if name == "pid":
        return EffortPid(kp=200 * ones, ki=10 * ones, kd=30 * ones, k_ff=0 * ones, **overrides)
    raise AssertionError(name)


LAWS = ("ntsmc", "stw", "rbfntsmstw", "tdc", "ctc", "pid")


def simulate(law, plant_mass, q0, duration, dt=1e-3, reference=None, dq0=None):
    """Closed loop on a double integrator; returns times, errors, torques, records."""
    n = len(q0)
    q, dq = np.array(q0, float), np.zeros(n) if dq0 is None else np.array(dq0, float)
    zeros = np.zeros(n)
    times, errors, torques, records = [], [], [], []
    for k in range(round(duration / dt)):
        q_d, dq_d, ddq_d = reference(k * dt) if reference else (zeros, zeros, zeros)
        out = law.step(q, dq, q_d, dq_d, ddq_d, dt)
        times.append(k * dt)
        errors.append(q_d - q)
        torques.append(out.torque)
        records.append(out.record)
        dq = dq + dt * out.torque / plant_mass
        q = q + dt * dq
    return np.array(times), np.array(errors), np.array(torques), records


@pytest.mark.parametrize("n", [1, 2, 6, 7])
@pytest.mark.parametrize("name", LAWS)
def test_every_law_returns_n_torques_and_a_full_record(name, n):
    law = build(name, n)
    rng = np.random.default_rng(n)
    for _ in range(3):
        q, dq, q_d, dq_d, ddq_d = rng.normal(size=(5, n))
        out = law.step(q, dq, q_d, dq_d, ddq_d, 0.01)
        assert out.torque.shape == (n,)
        assert np.isfinite(out.torque).all()
        record = out.record
        for field in ("sliding_variable", "switching_term", "tde_estimate", "torque_demand",
                      "saturated"):
            assert getattr(record, field).shape == (n,), field
            assert np.isfinite(getattr(record, field).astype(float)).all(), field
        assert record.rbf_weight_norms.shape == (n, 2)


@pytest.mark.parametrize("n", [2, 7])
@pytest.mark.parametrize("name", LAWS)
def test_step_checked_gives_step_s_results_to_the_bit(name, n):
    """The core's fast path (no input checks) against the public, checking step:
    limits and rate limits on, so every branch after the law's computation runs.
    """
    checking = build(name, n, effort_limits=np.full(n, 5.0))
    fast = build(name, n, effort_limits=np.full(n, 5.0))
    for law in (checking, fast):
        law.set_effort_rate_limit(np.full(n, 2000.0))
    rng = np.random.default_rng(7 * n)
    for _ in range(50):
        q, dq, q_d, dq_d, ddq_d = rng.normal(size=(5, n))
        period = float(rng.uniform(0.5e-3, 2e-3))
        expected = checking.step(list(q), dq, q_d, dq_d, ddq_d, np.float64(period))
        got = fast.step_checked(q, dq, q_d, dq_d, ddq_d, period)
        assert type(got) is type(expected) and type(got.record) is type(expected.record)
        assert got.torque.tobytes() == expected.torque.tobytes()
        for field, value in expected.record._asdict().items():
            assert getattr(got.record, field).tobytes() == value.tobytes(), field
    with pytest.raises(InputError):  # the public step still checks
        fast.step(q[:-1], dq, q_d, dq_d, ddq_d, 0.001)


@pytest.mark.parametrize("name", LAWS)
def test_every_law_regulates_a_double_integrator_to_zero(name):
    """A wrong sign in e, S, the equivalent term or u makes this diverge."""
    # RBFNTSMSTW: each joint's networks read (S_i, S_i) here; with the paper's coupled
    # input (S_i, S_i+1) and diagonal centres, S_1 = -S_2 lies outside every node (see
    # test_diagonal_centres_cover_only_equal_inputs). It learns only while de != 0,
    # so the arm starts moving (see the test after).
    law = build(name, 2, input_pairing="self") if name == "rbfntsmstw" else build(name, 2)
    _, errors, torques, _ = simulate(law, plant_mass=2.0, q0=[0.3, -0.2], dq0=[0.1, -0.1],
                                     duration=8.0)
    assert np.abs(errors[-500:]).max() < 5e-3
    assert np.isfinite(torques).all()


def test_diagonal_centres_cover_only_equal_inputs():
    """The paper leaves the 2-D centres open; on the diagonal c_j = (t_j, t_j) a network
    input (S_i, S_i+1) off the diagonal activates no node: the coupled input then only
    works while joints have similar S, as in the paper's experiment (same reference on
    both joints). The grid layout covers the square."""
    from rbfntsm_controller.laws.rbf import RbfBank
    sigma = np.array([0.2])
    diagonal = RbfBank([25], [25], sigma, sigma, (-1.0, 1.0), "diagonal")
    grid = RbfBank([25], [25], sigma, sigma, (-1.0, 1.0), "grid")
    on = (np.array([0.5]), np.array([0.5]))
    off = (np.array([0.5]), np.array([-0.5]))
    assert diagonal.activations(*on).max() > 0.9
    assert diagonal.activations(*off).max() < 5e-3  # the nearest node, (0, 0), is 0.71 away
    assert grid.activations(*off).max() > 0.9


def test_networks_of_different_sizes_leave_unused_nodes_silent():
    law = build("rbfntsmstw", 2, nodes1=[18, 15], nodes2=[25, 20])
    for _ in range(20):
        law.step([0, 0], [0, 0], [0.2, 0.1], [0.5, 0.3], [0, 0], 0.01)
    weights1, weights2 = law.weights
    assert weights1.shape == (2, 18) and weights2.shape == (2, 25)
    np.testing.assert_array_equal(weights1[1, 15:], 0.0)
    np.testing.assert_array_equal(weights2[1, 20:], 0.0)
    assert np.all(weights1[1, :15] != 0) and np.all(weights2[1, :20] != 0)


def test_rbfntsmstw_at_rest_with_zero_weights_does_not_move():
    """A property of eqs. (15)-(27), documented: with W = 0 and de = 0 exactly, u = 0 and
    adaptation pauses (|de|^(gamma-1) = 0), so the law only feeds forward ddq_d and the
    equivalent term. A reference that moves (any trajectory) or the slightest velocity
    error starts it; an exact set-point step from rest does not."""
    law = build("rbfntsmstw", 2)
    _, errors, torques, _ = simulate(law, plant_mass=2.0, q0=[0.3, -0.2], duration=1.0)
    np.testing.assert_allclose(torques, 0.0)
    np.testing.assert_allclose(errors[-1], [-0.3, 0.2])


def test_ntsm_converges_in_finite_time_on_a_double_integrator():
    """Exact TDE (Mbar = m): after reaching S = 0 the error follows
    de = -sig(Lambda e, 1/gamma), which reaches e = 0 in finite time
    t_s = |e0|^(1 - 1/gamma) / (lambda^(1/gamma) (1 - 1/gamma)); a linear surface would
    only approach it exponentially."""
    lambda_, k_sw = 1.5, 20.0
    law = Ntsmc(k_sw=[k_sw], lambda_=[lambda_], gamma=GAMMA, mbar=[1.0])
    times, errors, _, records = simulate(law, plant_mass=1.0, q0=[-0.5], duration=8.0, dt=1e-4)
    sliding = np.array([r.sliding_variable[0] for r in records])
    reached = np.argmax(np.abs(sliding) < 1e-3)
    assert 0 < reached and times[reached] < 2.0
    e_reach = abs(errors[reached, 0])
    settle = e_reach ** (1 - 1 / GAMMA) / (lambda_ ** (1 / GAMMA) * (1 - 1 / GAMMA))
    after = times >= times[reached] + 1.2 * settle
    assert after.any()
    assert np.abs(errors[after, 0]).max() < 2e-3
    # Finite time, not exponential: the error is tiny at the predicted settling time
    # while an exponential with the surface's initial rate would still be far off.
    linear_rate = lambda_ ** (1 / GAMMA) * e_reach ** (1 / GAMMA - 1)
    assert np.abs(errors[after, 0]).max() < 0.1 * e_reach * np.exp(-linear_rate * 1.2 * settle)


def test_ntsmc_switching_term_is_k_sign_s():
    law = build("ntsmc", 2)
    out = law.step([0, 0], [0, 0], [0.1, -0.1], [0, 0], [0, 0], 0.01)
    np.testing.assert_allclose(out.record.switching_term, [3.0, -3.0])
    # First step: TDE memory is zero, so tau = Mbar (eq + u) = 2 * (+-3).
    np.testing.assert_allclose(out.torque, [6.0, -6.0])


def test_tde_uses_the_previous_torque_and_the_measured_acceleration():
    law = build("tdc", 1)
    law.step([0.0], [0.0], [0.0], [0.0], [0.0], 0.01)  # tau_prev = 0
    first = law.step([0.0], [0.0], [0.1], [0.0], [0.0], 0.01)
    tau_prev = first.torque
    out = law.step([0.0], [0.05], [0.1], [0.0], [0.0], 0.01)
    ddq_prev = (0.05 - 0.0) / 0.01
    np.testing.assert_allclose(out.record.tde_estimate, tau_prev - 2.0 * ddq_prev)
    expected = tau_prev - 2.0 * ddq_prev + 2.0 * (20 * (0 - 0.05) + 100 * 0.1)
    np.testing.assert_allclose(out.torque, expected)


def test_acceleration_filter_smooths_the_estimate():
    raw, filtered = build("tdc", 1), build("tdc", 1, acceleration_filter=0.05)
    for law in (raw, filtered):
        law.step([0.0], [0.0], [0.0], [0.0], [0.0], 0.01)
    jump_raw = raw.step([0.0], [0.1], [0.0], [0.0], [0.0], 0.01).record.tde_estimate
    jump_filtered = filtered.step([0.0], [0.1], [0.0], [0.0], [0.0], 0.01).record.tde_estimate
    # blend = L / (L + T) = 1/6 of the raw acceleration estimate 10 rad/s^2
    np.testing.assert_allclose(jump_raw, -2.0 * 10.0)
    np.testing.assert_allclose(jump_filtered, -2.0 * 10.0 / 6.0)


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_rbf_adaptation_drives_u_toward_sign_s(sign):
    """Eq. (27) makes S * u grow: the weights learn a term that opposes S."""
    law = build("rbfntsmstw", 2)
    q_d = sign * np.array([0.2, 0.1])
    dq_d = sign * np.array([0.5, 0.3])       # de != 0 so adaptation runs
    outputs = [law.step([0, 0], [0, 0], q_d, dq_d, [0, 0], 0.01) for _ in range(5)]
    assert np.all(outputs[0].record.switching_term == 0)  # weights start at zero
    sliding = outputs[-1].record.sliding_variable
    assert np.all(np.sign(sliding) == sign)
    assert np.all(outputs[-1].record.switching_term * sliding > 0)
    norms = np.array([o.record.rbf_weight_norms for o in outputs])
    assert np.all(np.diff(norms, axis=0) > 0)


def test_rbf_adaptation_pauses_at_zero_velocity_error():
    law = build("rbfntsmstw", 2)
    out = law.step([0, 0], [0, 0], [0.2, 0.1], [0, 0], [0, 0], 0.01)
    np.testing.assert_allclose(out.record.rbf_weight_norms, 0.0)


def test_rbf_weight_limit_and_leakage_bound_the_weights():
    limited = build("rbfntsmstw", 1, weight_limit=0.5)
    leaky = build("rbfntsmstw", 1, leakage=5.0)
    free = build("rbfntsmstw", 1)
    for _ in range(200):
        norms = [law.step([0], [0], [0.5], [1.0], [0], 0.01).record.rbf_weight_norms
                 for law in (limited, leaky, free)]
    assert norms[0].max() <= 0.5 + 1e-12
    assert norms[1].max() < norms[2].max()


def test_stw_integrates_sign_s_with_the_real_period():
    law = build("stw", 1)
    first = law.step([0], [0], [0.1], [0], [0], 0.01)
    second = law.step([0], [0], [0.1], [0], [0], 0.03)
    # u = beta sqrt|S| + alpha * integral(sign S): integral 0.01 then 0.04
    np.testing.assert_allclose(first.record.switching_term, 2 * np.sqrt(0.1) + 0.01)
    np.testing.assert_allclose(second.record.switching_term, 2 * np.sqrt(0.1) + 0.04)


def test_effort_limits_clamp_and_report_saturation():
    law = build("ntsmc", 2, effort_limits=[1.0, 100.0])
    out = law.step([0, 0], [0, 0], [0.1, -0.1], [0, 0], [0, 0], 0.01)
    np.testing.assert_allclose(out.torque, [1.0, -6.0])
    np.testing.assert_array_equal(out.record.saturated, [True, False])
    np.testing.assert_allclose(out.record.torque_demand, [6.0, -6.0])
    # TDE continues from the applied torque, not the demand.
    again = law.step([0, 0], [0, 0], [0.1, -0.1], [0, 0], [0, 0], 0.01)
    np.testing.assert_allclose(again.record.tde_estimate, [1.0, -6.0])


def test_reset_forgets_the_past():
    law = build("rbfntsmstw", 2)
    first = law.step([0, 0], [0, 0], [0.2, 0.1], [0.5, 0.3], [0, 0], 0.01)
    for _ in range(10):
        law.step([0, 0], [0.1, 0], [0.2, 0.1], [0.5, 0.3], [0, 0], 0.01)
    law.reset()
    again = law.step([0, 0], [0, 0], [0.2, 0.1], [0.5, 0.3], [0, 0], 0.01)
    np.testing.assert_allclose(again.torque, first.torque)


GOOD = dict(q=[0, 0], dq=[0, 0], q_d=[0, 0], dq_d=[0, 0], ddq_d=[0, 0], period=0.01)


@pytest.mark.parametrize("name", LAWS)
@pytest.mark.parametrize("argument, value, message", [
    ("q", [0, 0, 0], r"q must have shape \(2,\)"),
    ("dq", [[0, 0]], r"dq must have shape \(2,\)"),
    ("q_d", ["a", 0], "q_d must be a sequence of 2 numbers"),
    ("dq_d", [np.nan, 0], "must be finite"),
    ("ddq_d", [np.inf, 0], "must be finite"),
    ("q", [0, -np.inf], "must be finite"),
    ("period", 0.0, "period must be a finite number > 0"),
    ("period", -0.01, "period must be a finite number > 0"),
    ("period", float("nan"), "period must be a finite number > 0"),
    ("period", "0.01", "period must be a finite number > 0"),
])
def test_bad_step_input_is_rejected_with_a_clear_error(name, argument, value, message):
    law = build(name, 2)
    with pytest.raises(InputError, match=message):
        law.step(**{**GOOD, argument: value})


@pytest.mark.parametrize("build_bad, message", [
    (lambda: Ntsmc(k_sw=[1, 1], lambda_=[1, -1], gamma=GAMMA, mbar=[1, 1]),
     "lambda values must be > 0"),
    (lambda: Ntsmc(k_sw=[1], lambda_=[1, 1], gamma=GAMMA, mbar=[1, 1]),
     r"k_sw must have 2 values \(one per joint\)"),
    (lambda: Ntsmc(k_sw=[1, 1], lambda_=[1, 1], gamma=2.5, mbar=[1, 1]), "1 < gamma < 2"),
    (lambda: Ntsmc(k_sw=[1, 1], lambda_=[1, 1], gamma=GAMMA, mbar=[1, 0]), "diagonal Mbar"),
    (lambda: Ntsmc(k_sw=[1, 1], lambda_=[1, 1], gamma=GAMMA, mbar=[1, 2, 3, 1]), "symmetric"),
    (lambda: Ntsmc(k_sw=[1, 1], lambda_=[1, 1], gamma=GAMMA, mbar=[1, 2, 2, 1]),
     "positive definite"),
    (lambda: Ntsmc(k_sw=[1, 1], lambda_=[1, 1], gamma=GAMMA, mbar=[1, 1, 1]), "Mbar must have"),
    (lambda: Ntsmc(k_sw=[1, 1], lambda_=[1, 1], gamma=GAMMA, mbar=[1, 1],
                   acceleration_filter=-1), "acceleration_filter"),
    (lambda: build("rbfntsmstw", 2, centre_layout="ring"), "centre layout"),
    (lambda: build("rbfntsmstw", 2, input_pairing="next"), "input_pairing"),
    (lambda: build("ntsmc", 2, effort_limits=[1, 0]), "effort_limits values must be > 0 N m"),
    (lambda: EffortPid(kp=[1], ki=[-1], kd=[0], k_ff=[0]), "ki values must be >= 0"),
    (lambda: ComputedTorque(model=object(), kp=[1], kd=[1]), "needs a model"),
])
def test_bad_gains_are_rejected(build_bad, message):
    with pytest.raises(InputError, match=message):
        build_bad()


@pytest.mark.filterwarnings("ignore:overflow encountered")
def test_a_non_finite_torque_raises_and_leaves_the_state_as_it_was():
    law = Ntsmc(k_sw=[1e308, 1e308], lambda_=[1, 1], gamma=GAMMA, mbar=[10, 10])
    with pytest.raises(NonFiniteOutputError, match="non-finite torque"):
        law.step([0, 0], [0, 0], [0.1, 0.1], [0, 0], [0, 0], 0.01)
    # The failed step was not committed: the TDE memory is still empty.
    assert law._velocity_prev is None
    np.testing.assert_allclose(law._torque_prev, 0.0)


def test_the_laws_surface_and_equivalent_term_are_the_documented_ones():
    """The hot path inlines powers.sliding_variable and powers.equivalent_term."""
    from rbfntsm_controller.laws import equivalent_term, sliding_variable
    law = build("ntsmc", 3)
    q, dq = np.array([0.1, -0.2, 0.3]), np.array([0.4, -0.5, 0.0])
    q_d, dq_d = np.array([-0.3, 0.2, 0.1]), np.array([0.2, 0.1, -0.6])
    out = law.step(q, dq, q_d, dq_d, np.zeros(3), 0.01)
    lambda_ = np.full(3, 1.5)
    sliding = sliding_variable(q_d - q, dq_d - dq, lambda_, GAMMA)
    np.testing.assert_allclose(out.record.sliding_variable, sliding, rtol=1e-14)
    expected = 2.0 * (equivalent_term(dq_d - dq, lambda_, GAMMA) + 3.0 * np.sign(sliding))
    np.testing.assert_allclose(out.torque, expected, rtol=1e-14)


@pytest.mark.parametrize("values, finite", [
    ([1.0, -2.0], True),
    ([1e308, 1e308], True),      # the fast sum overflows; the exact check decides
    ([np.inf, 0.0], False),
    ([np.inf, -np.inf], False),  # a sum would be NaN, not inf
    ([np.nan, 1.0], False),
])
def test_all_finite_agrees_with_numpy(values, finite):
    from rbfntsm_controller.laws.base import all_finite
    assert all_finite(np.array(values), np.zeros(2)) is finite
    assert bool(np.isfinite(values).all()) is finite


FUSED_CASES = [
    ("default", {}),
    ("effort limits and filter", dict(effort_limits=[0.5] * 3, acceleration_filter=0.003)),
    ("full Mbar", dict(mbar=(np.eye(3) * 2.0 + 0.1).ravel())),
    ("leakage", dict(leakage=0.5)),
    ("weight limit", dict(weight_limit=0.01)),
    ("self pairing, grid", dict(input_pairing="self", centre_layout="grid")),
    ("unequal networks", dict(nodes1=[3, 7, 18], nodes2=[25, 2, 9])),
]


@pytest.mark.parametrize("floats", [True, False], ids=["python floats", "numpy arrays"])
@pytest.mark.parametrize("case,overrides", FUSED_CASES, ids=[c for c, _ in FUSED_CASES])
def test_rbfntsmstw_fused_step_is_bit_exact(case, overrides, floats):
    # The fused _compute (the hot path, either way of its (n,) part) against the law's
    # unfused parts, to the last bit: a replayed bag must give exactly the recorded efforts.
    fused, plain = build("rbfntsmstw", 3, **overrides), build("rbfntsmstw", 3, **overrides)
    assert fused._fused and fused._python_vectors  # 3 joints: floats by default
    fused._python_vectors = floats
    plain._fused = False
    rng = np.random.default_rng(3)
    inputs = rng.normal(scale=0.1, size=(400, 5, 3))
    inputs[::7, 1] = inputs[::7, 3]  # de = 0 exactly
    inputs[::5, 0] = inputs[::5, 2]  # e = 0 exactly
    inputs[::9, 1, 0] = inputs[::9, 3, 0] = -0.0
    for k, (q, dq, q_d, dq_d, ddq_d) in enumerate(inputs):
        if k == 200:
            fused.reset()
            plain.reset()
        period = 1e-3 * (1.0 + (k % 4) / 8)
        a = fused.step(q, dq, q_d, dq_d, ddq_d, period)
        b = plain.step(q, dq, q_d, dq_d, ddq_d, period)
        for x, y in zip((a.torque, *a.record), (b.torque, *b.record), strict=True):
            assert x.tobytes() == y.tobytes(), (case, k)
    assert fused._weights.tobytes() == plain._weights.tobytes()


def test_rbfntsmstw_fused_step_after_take_memory_leaves_the_other_law_alone():
    old, new = build("rbfntsmstw", 2), build("rbfntsmstw", 2, delta1=[10.0, 10.0])
    rng = np.random.default_rng(4)
    for q, dq, q_d, dq_d, ddq_d in rng.normal(scale=0.1, size=(20, 5, 2)):
        old.step(q, dq, q_d, dq_d, ddq_d, 1e-3)
    kept = old._weights.copy()
    new.take_memory(old)
    for q, dq, q_d, dq_d, ddq_d in rng.normal(scale=0.1, size=(5, 5, 2)):
        new.step(q, dq, q_d, dq_d, ddq_d, 1e-3)
    assert old._weights.tobytes() == kept.tobytes()
    assert not np.array_equal(new._weights, kept)


def test_a_subclass_that_changes_the_robust_term_gets_the_unfused_step():
    class Zero(Rbfntsmstw):
        def _robust_term(self, sliding, error_rate_magnitude, period):
            return np.zeros_like(sliding), np.zeros((len(sliding), 2))

    ones = np.ones(2)
    law = Zero(nodes1=[3, 3], nodes2=[3, 3], sigma1=ones, sigma2=ones, delta1=ones,
               delta2=ones, lambda_=ones, gamma=GAMMA, mbar=ones)
    assert not law._fused
    out = law.step(np.zeros(2), np.zeros(2), ones, ones, np.zeros(2), 1e-3)
    assert (out.record.switching_term == 0).all()
