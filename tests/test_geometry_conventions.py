"""The conventions, pinned by cases worked out by hand.

Head frame: y towards the LEFT ear, z to the front. Azimuth θ = -atan2(e_y, e_z), positive to
the RIGHT. SOFA's azimuth is -θ (counter-clockwise, 90° = left). A control (T_y, T_z, φ) moves
the head by T in its own frame, then turns it by φ (> 0: to the right); eq. (3):
x' = R(φ)ᵀ (x - T). World frame = F_0. ITD = t_left - t_right, positive when the right ear
leads (a source on the right). Channel 0 of the ears is the left ear.
"""

import numpy as np
import pytest

from binsim_loop.audio.render import PoseTrack, Renderer, VirtualSource
from binsim_loop.audio.signals import bandpass_noise
from binsim_loop.cues import calibrate, frame_itd
from binsim_loop.cues.itd_model import ItdModel, woodworth_itd
from binsim_loop.geometry import (
    azimuth,
    head_to_world,
    motion,
    pose_after_control,
    sofa_azimuth_to_theta,
    theta_to_sofa_azimuth,
    world_to_head,
    wrap_angle,
)

RIGHT, LEFT = np.pi / 2, -np.pi / 2


@pytest.mark.parametrize(
    ("e_y", "e_z", "theta"),
    [(0, 1, 0.0), (1, 0, LEFT), (-1, 0, RIGHT), (-1, 1, np.pi / 4), (-1e-9, -1, np.pi)],
)
def test_azimuth_is_positive_to_the_right(e_y, e_z, theta):
    assert azimuth(e_y, e_z) == pytest.approx(theta)
    assert abs(azimuth(0.0, -1.0)) == pytest.approx(np.pi)  # straight behind: ±π


def test_sofa_azimuth_is_counter_clockwise():
    assert theta_to_sofa_azimuth(RIGHT) == pytest.approx(270.0)
    assert theta_to_sofa_azimuth(LEFT) == pytest.approx(90.0)
    assert sofa_azimuth_to_theta(90.0) == pytest.approx(LEFT)
    assert sofa_azimuth_to_theta(180.0) == pytest.approx(np.pi)


def test_wrap_angle_lands_in_minus_pi_to_pi():
    assert wrap_angle(3 * np.pi / 2) == pytest.approx(-np.pi / 2)
    assert wrap_angle(-np.pi) == pytest.approx(np.pi)
    assert wrap_angle(np.pi) == pytest.approx(np.pi)
    from binsim_loop import dual

    d = wrap_angle(dual.seed(np.array([7.0, -4.0])))  # generic over duals: derivative kept
    np.testing.assert_allclose(d.value, [7.0 - 2 * np.pi, -4.0 + 2 * np.pi])
    np.testing.assert_array_equal(d.deriv, np.eye(2))


def test_turning_right_puts_the_front_source_on_the_left():
    # eq. (3) with T = 0, φ = +90°: R(φ)ᵀ (0, 1) = (sin φ, cos φ) = (1, 0), i.e. left
    np.testing.assert_allclose(
        motion(np.array([0.0, 1.0]), (0.0, 0.0, RIGHT)), [1.0, 0.0], atol=1e-15
    )


def test_stepping_forward_brings_a_front_source_closer():
    np.testing.assert_allclose(motion(np.array([0.0, 1.0]), (0.0, 0.4, 0.0)), [0.0, 0.6])
    # stepping to the left (T_y > 0) moves a front source to the right (e_y < 0)
    np.testing.assert_allclose(motion(np.array([0.0, 1.0]), (0.3, 0.0, 0.0)), [-0.3, 1.0])


def test_a_head_turned_right_walks_towards_the_world_right():
    # heading +90°: the head's front is the world's -y (y is left)
    pose = pose_after_control(np.array([0.0, 0.0, RIGHT]), (0.0, 1.0, 0.0))
    np.testing.assert_allclose(pose, [-1.0, 0.0, RIGHT], atol=1e-15)
    # the translation happens before the turn: forward along the old heading
    np.testing.assert_allclose(
        pose_after_control(np.zeros(3), (0.0, 1.0, RIGHT)), [0.0, 1.0, RIGHT], atol=1e-15
    )


def test_world_and_head_frames_agree_with_eq_3():
    rng = np.random.default_rng(0)
    for _ in range(20):
        pose = rng.normal(size=3)
        u = rng.normal(size=3)
        source = rng.normal(size=2) * 3
        before = world_to_head(source, pose)
        np.testing.assert_allclose(head_to_world(before, pose), source, atol=1e-12)
        after = world_to_head(source, pose_after_control(pose, u))
        np.testing.assert_allclose(after, motion(before, u), atol=1e-12)


def test_itd_is_positive_for_a_source_on_the_right():
    a, c = 0.0875, 343.0
    # Woodworth at 90°: (a/c)(π/2 + 1) = 655.8 µs
    assert woodworth_itd(RIGHT, a, c) == pytest.approx(a / c * (np.pi / 2 + 1))
    assert woodworth_itd(LEFT, a, c) == pytest.approx(-a / c * (np.pi / 2 + 1))
    # front/back symmetric
    assert woodworth_itd(np.pi - 0.3, a, c) == pytest.approx(woodworth_itd(0.3, a, c))
    model = ItdModel.woodworth(a, c)
    assert model.of_position(np.array([-1.0, 0.0])) > 0  # e_y < 0: on the right


@pytest.mark.parametrize("side", [RIGHT, LEFT])
def test_a_rendered_source_on_one_side_is_louder_and_earlier_at_that_ear(kemar, side):
    """End to end: the SOFA set, the renderer, channel order and the ITD estimator agree."""
    fs = kemar.fs
    rng = np.random.default_rng(1)
    signal = bandpass_noise(int(0.5 * fs), fs, rng, 1000.0, 1000.0)
    source = head_to_world(np.array([-np.sin(side), np.cos(side)]) * 1.4, np.zeros(3))
    ears = Renderer(kemar).render(signal, [VirtualSource(source)], PoseTrack.static(np.zeros(3)))
    near = 1 if side == RIGHT else 0  # channel 0 = left ear
    power = np.mean(ears**2, axis=1)
    assert power[near] > 3 * power[1 - near]
    itd, _ = frame_itd(ears, calibrate(kemar, sharpness_snr_db=None))
    assert np.sign(np.median(itd)) == np.sign(side)  # right ear leads: ITD > 0
    assert abs(np.median(itd)) > 400e-6
