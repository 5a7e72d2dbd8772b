"""Tests of sim_node.beam.ReducedBeam: exact ZOH stepping of a reduced state-space model."""
import control
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from sim_node.beam import ReducedBeam

RATE_HZ = 10_000.0


def random_stable_system(seed=3, n=6, n_in=2, n_out=2):
    """A lightly damped, stable random system: modes between 20 and 900 Hz."""
    rng = np.random.default_rng(seed)
    blocks = []
    for f_hz, zeta in zip(rng.uniform(20, 900, n // 2), rng.uniform(0.01, 0.2, n // 2)):
        # Real modal form of the pole pair -zeta w +- j w sqrt(1 - zeta^2): well scaled.
        sigma, wd = zeta * 2 * np.pi * f_hz, np.sqrt(1 - zeta ** 2) * 2 * np.pi * f_hz
        blocks.append(np.array([[-sigma, wd], [-wd, -sigma]]))
    modal = np.zeros((n, n))
    for i, block in enumerate(blocks):
        modal[2 * i:2 * i + 2, 2 * i:2 * i + 2] = block
    # A well-conditioned similarity transform mixes the modes.
    basis = np.eye(n) + 0.3 * rng.standard_normal((n, n))
    A = basis @ modal @ np.linalg.inv(basis)
    return (A, rng.standard_normal((n, n_in)), rng.standard_normal((n_out, n)),
            rng.standard_normal((n_out, n_in)))


def test_discretisation_matches_python_control_zoh():
    A, B, C, D = random_stable_system()
    beam = ReducedBeam(A, B, C, D, RATE_HZ)
    reference = control.sample_system(control.ss(A, B, C, D), 1 / RATE_HZ, method='zoh')
    np.testing.assert_allclose(beam.Ad, reference.A, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(beam.Bd, reference.B, rtol=1e-10, atol=1e-15)


def test_simulation_matches_python_control_forced_response():
    A, B, C, D = random_stable_system()
    U = np.random.default_rng(9).standard_normal((3000, 2))
    Y = ReducedBeam(A, B, C, D, RATE_HZ).simulate(U)
    reference = control.sample_system(control.ss(A, B, C, D), 1 / RATE_HZ, method='zoh')
    expected = control.forced_response(reference, inputs=U.T).outputs.T
    np.testing.assert_allclose(Y, expected, rtol=0, atol=1e-9 * np.max(np.abs(expected)))


def test_constant_input_settles_to_the_dc_gain():
    A, B, C, D = random_stable_system(seed=5)
    u = np.array([0.7, -1.3])
    beam = ReducedBeam(A, B, C, D, RATE_HZ)
    # The slowest mode (>= 20 Hz, zeta >= 0.01) has decayed by far more than 1e-9 in 20 s.
    y = beam.simulate(np.tile(u, (200_000, 1)))[-1]
    dc_gain = D - C @ np.linalg.solve(A, B)
    np.testing.assert_allclose(y, dc_gain @ u, rtol=1e-6)


def test_simulate_is_bit_identical_to_repeated_step_and_reset_restarts():
    A, B, C, D = random_stable_system()
    U = np.random.default_rng(1).standard_normal((500, 2))
    beam = ReducedBeam(A, B, C, D, RATE_HZ)
    stepped = np.array([beam.step(u) for u in U])
    final_state = beam.state
    beam.reset()
    assert np.array_equal(beam.state, np.zeros(beam.n_states))
    assert np.array_equal(beam.simulate(U), stepped)
    assert np.array_equal(beam.state, final_state)


def test_output_uses_the_state_before_the_update():
    A, B, C, D = random_stable_system()
    beam = ReducedBeam(A, B, C, D, RATE_HZ)
    x0 = np.arange(beam.n_states, dtype=float)
    beam.reset(x0)
    u = np.array([1.0, 2.0])
    np.testing.assert_allclose(beam.step(u), C @ x0 + D @ u)
    np.testing.assert_allclose(beam.state, beam.Ad @ x0 + beam.Bd @ u)


def test_state_is_a_copy():
    beam = ReducedBeam(*random_stable_system(), RATE_HZ)
    beam.state[0] = 5.0
    assert beam.state[0] == 0.0


@pytest.mark.parametrize('name, replace', [
    ('A', np.zeros((6, 5))), ('B', np.zeros((5, 2))), ('C', np.zeros((2, 5))),
    ('D', np.zeros((3, 2))), ('A', np.full((6, 6), np.nan))])
def test_rejects_inconsistent_matrices_by_name(name, replace):
    matrices = dict(zip('ABCD', random_stable_system()))
    matrices[name] = replace
    with pytest.raises(ValueError, match=f'^{name} '):
        ReducedBeam(**matrices, sample_rate_hz=RATE_HZ)


@pytest.mark.parametrize('bad', [0.0, -5.0, np.nan, np.inf, '10'])
def test_rejects_bad_sample_rate(bad):
    with pytest.raises(ValueError, match='sample_rate_hz'):
        ReducedBeam(*random_stable_system(), bad)


def test_rejects_wrongly_shaped_inputs():
    beam = ReducedBeam(*random_stable_system(), RATE_HZ)
    with pytest.raises(ValueError, match='u must have shape'):
        beam.step(np.zeros(3))
    with pytest.raises(ValueError, match='U must have shape'):
        beam.simulate(np.zeros((10, 3)))
    with pytest.raises(ValueError, match='state must have shape'):
        beam.reset(np.zeros(2))


@settings(max_examples=50, deadline=None)
@given(inputs=st.lists(st.tuples(st.floats(-1e3, 1e3), st.floats(-1e3, 1e3))
                       | st.just((-0.0, 0.0)), min_size=1, max_size=30))
def test_output_then_advance_is_step_bit_for_bit(inputs):
    # the rig's sample-answer-hold path (output, then advance) against step()
    sampled, stepped = ReducedBeam(*random_stable_system(), RATE_HZ), ReducedBeam(
        *random_stable_system(), RATE_HZ)
    for i, u in enumerate(inputs):
        y = stepped.step(np.array(u))
        floats = sampled.output_floats(np.array(u))
        assert all(type(v) is float for v in floats)
        assert np.array(floats).tobytes() == y.tobytes() == sampled.output(u).tobytes()
        if i % 2:
            sampled.advance(u)
        else:
            sampled.advance_array(np.array(u))
        assert sampled.state.tobytes() == stepped.state.tobytes()


@settings(max_examples=50, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.sampled_from([2, 4, 10, 16]),
       inputs=st.lists(st.tuples(st.floats(-1e3, 1e3), st.floats(-1e3, 1e3)),
                       min_size=1, max_size=20))
def test_each_sample_is_numpys_matmul_of_the_discrete_model_bit_for_bit(seed, n, inputs):
    # The per-sample path calls ndarray.dot for its speed: the bits must stay np.matmul's,
    # those the shipped bags were recorded with.
    beam = ReducedBeam(*random_stable_system(seed, n), RATE_HZ)
    x = np.zeros(n)
    for u in map(np.array, inputs):
        y = np.add(np.matmul(beam.C, x), np.matmul(beam.D, u))
        assert beam.step(u).tobytes() == y.tobytes()
        x = np.add(np.matmul(beam.Ad, x), np.matmul(beam.Bd, u))
        assert beam.state.tobytes() == x.tobytes()
