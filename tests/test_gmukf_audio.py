"""The GMsrUKF through the audio pipeline: renderer → cues → mixture, front/back with a head
that turns, and a still head that cannot tell front from back.

With a turn per step the heaviest component ends on the right side with either extractor. The
ITD-only (gcc) likelihood leaves the first listen and a still head ambiguous, and one turn
decides; the HRTF likelihood's spectral cues already lean to the right side after the first
listen (its `itd_only_weight` keeps the mirror hypothesis alive)."""

import numpy as np
import pytest

from binsim_loop.audio.render import PoseTrack, Renderer, VirtualSource, add_sensor_noise
from binsim_loop.audio.signals import bandpass_noise
from binsim_loop.cues import (
    calibrate,
    gcc_likelihood,
    hrtf_likelihood,
    mixture_summary,
)
from binsim_loop.estimation import gmukf
from binsim_loop.estimation.gmukf import MixtureSettings
from binsim_loop.geometry import azimuth, pose_after_control, world_to_head

SNR_DB = 20.0
LISTEN_S = 0.3
PHI_MAX = np.deg2rad(15.0)
#: The issue's bars.
FRONT_BACK_SUCCESS = 0.95
STILL_MIN_WEIGHT = 0.05


@pytest.fixture(scope="module")
def pipeline(kemar):
    """Renderer and cue models (both extractors) of the KEMAR set, calibrated at 20 dB."""
    return Renderer(kemar), calibrate(kemar, sharpness_snr_db=SNR_DB, seed=0)


def listen(renderer, cues, extractor, source, pose, rng):
    n = int(LISTEN_S * renderer.fs)
    x = bandpass_noise(n + 2048, renderer.fs, rng)
    clean = renderer.render(x, [VirtualSource(source)], PoseTrack.static(pose), 2048, n + 2048)
    heard = add_sensor_noise(clean, np.sqrt(np.mean(clean**2)) * 10 ** (-SNR_DB / 20), rng)
    p = (hrtf_likelihood if extractor == "hrtf" else gcc_likelihood)(heard, cues)
    return mixture_summary(cues.grid, p)


def run(pipeline, extractor, source, phi, steps, seed):
    """First listen → mixture; then `steps` times: turn by phi, listen, predict, update."""
    renderer, cues = pipeline
    rng = np.random.default_rng(seed)
    settings = MixtureSettings()
    pose = np.zeros(3)
    mixture = gmukf.initial_mixture(
        listen(renderer, cues, extractor, source, pose, rng), (0.5, 5.0), 6, settings
    )
    u = np.array([0.0, 0.0, phi])
    for _ in range(steps):
        pose = pose_after_control(pose, u)
        mixture = gmukf.predict(mixture, u, 0.005 * np.eye(2), settings.params)
        mixture = gmukf.update(
            mixture, listen(renderer, cues, extractor, source, pose, rng), settings
        )
    return mixture, pose


def correct_side_weight(mixture, pose, source):
    """Mass of the components within 90 deg of the true azimuth (head frame of ``pose``)."""
    true = world_to_head(source, pose)
    theta = azimuth(mixture.means[:, 0], mixture.means[:, 1])
    same = np.abs(np.angle(np.exp(1j * (theta - azimuth(*true))))) < np.pi / 2
    return mixture.weights[same].sum()


def side_is_right(mixture, pose, source):
    """The heaviest component is within 90 deg of the true azimuth."""
    top = mixture.means[np.argmax(mixture.weights)]
    true = world_to_head(source, pose)
    return abs(np.angle(np.exp(1j * (azimuth(*top) - azimuth(*true))))) < np.pi / 2


def source_at(theta_deg, r):
    t = np.deg2rad(theta_deg)
    return np.array([-r * np.sin(t), r * np.cos(t)])


@pytest.mark.slow
@pytest.mark.parametrize(("extractor", "runs"), [("hrtf", 60), ("gcc", 40)])
def test_turning_head_resolves_front_back(pipeline, extractor, runs):
    """Source at 150 deg (behind, right), 2 m; the head turns by phi_max per step, 10 steps."""
    source = source_at(150.0, 2.0)
    correct = [
        side_is_right(*run(pipeline, extractor, source, PHI_MAX, 10, seed), source)
        for seed in range(runs)
    ]
    assert np.mean(correct) >= FRONT_BACK_SUCCESS


def test_itd_only_cues_need_the_turn(pipeline):
    """With the ITD-only likelihood the first listen is ambiguous, and stays so for a still
    head; it is the head's turn that decides (the previous test)."""
    source = source_at(150.0, 2.0)
    for seed in range(3):
        first = correct_side_weight(*run(pipeline, "gcc", source, 0.0, 0, seed), source)
        still = correct_side_weight(*run(pipeline, "gcc", source, 0.0, 10, seed), source)
        turned = correct_side_weight(*run(pipeline, "gcc", source, PHI_MAX, 1, seed), source)
        assert 0.3 < first < 0.7 and 0.3 < still < 0.7
        assert turned > 0.99


@pytest.mark.parametrize("extractor", ["hrtf", "gcc"])
def test_still_head_keeps_front_and_back(pipeline, extractor):
    """Straight ahead at 2 m, still head, 10 listens: the back hypothesis keeps >= 5 %."""
    source = source_at(0.0, 2.0)
    for seed in range(5):
        mixture, pose = run(pipeline, extractor, source, 0.0, 10, seed)
        front = correct_side_weight(mixture, pose, source)
        assert min(front, 1 - front) >= STILL_MIN_WEIGHT
