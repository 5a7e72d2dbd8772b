"""sim_node's ``damping.zeta1``: the experiments' structural damping, without a model file."""
import numpy as np
import pytest
import rclpy
from rclpy.parameter import Parameter

from sim_node.node import SimNode


def sim_node(context, **overrides):
    return SimNode(context=context, parameter_overrides=[
        Parameter(k, value=v) for k, v in overrides.items()])


@pytest.fixture
def context():
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    yield ctx
    ctx.try_shutdown()


def test_zeta1_redamps_mode_1_only(context):
    stored = sim_node(context)
    lowered = sim_node(context, **{'damping.zeta1': 0.01})
    try:
        assert stored.model.damping_ratios[0] == pytest.approx(0.11)
        assert lowered.model.damping_ratios[0] == 0.01
        np.testing.assert_array_equal(lowered.model.damping_ratios[1:],
                                      stored.model.damping_ratios[1:])
        # the beam the node steps is built from the re-damped model: mode 1 rings longer
        assert not np.array_equal(lowered.rig.beam.Ad, stored.rig.beam.Ad)
    finally:
        stored.destroy_node()
        lowered.destroy_node()


def test_zeta1_zero_keeps_the_model_file_bit_for_bit(context):
    default = sim_node(context)
    zero = sim_node(context, **{'damping.zeta1': 0.0})
    try:
        np.testing.assert_array_equal(default.model.A, zero.model.A)
    finally:
        default.destroy_node()
        zero.destroy_node()
