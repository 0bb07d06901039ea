"""Source activity: on-intervals, the gate they put on a signal, a signal's own envelope."""

from __future__ import annotations

import numpy as np
import pytest

from binsim_loop.audio.activity import RAMP_S, Activity, GatedSignal, envelope_activity
from binsim_loop.audio.signals import BandpassNoise

FS = 8000.0


def test_always_and_never():
    assert Activity().always and Activity().plays([0.0, 1e3]).all()
    assert Activity(()).never and not Activity(()).plays([0.0, 1.0]).any()
    assert np.array_equal(Activity().gate(10, 20, FS), np.ones(10))
    assert not Activity(()).gate(0, 100, FS).any()


def test_plays_inside_intervals_only():
    a = Activity(((1.0, 2.0), (3.0, 3.5)))
    t = np.array([0.5, 1.0, 1.5, 1.999, 2.0, 2.5, 3.2, 3.5, 9.0])
    assert a.plays(t).tolist() == [False, True, True, True, False, False, True, False, False]


def test_gate_is_one_inside_zero_outside_with_raised_cosine_ramps():
    a = Activity(((0.1, 0.3),))
    g = a.gate(0, int(0.5 * FS), FS)
    t = np.arange(len(g)) / FS
    assert np.all(g[t < 0.1] == 0) and np.all(g[t >= 0.3] == 0)
    inner = (t >= 0.1 + RAMP_S) & (t <= 0.3 - RAMP_S)
    assert np.all(g[inner] == 1)
    edge = (t > 0.1) & (t < 0.1 + RAMP_S)
    x = (t[edge] - 0.1) / RAMP_S
    assert np.allclose(g[edge], 0.5 - 0.5 * np.cos(np.pi * x))


def test_gate_is_the_same_in_any_chunks():
    a = Activity(((0.01, 0.2), (0.25, 0.26), (0.4, 1.0)))
    whole = a.gate(-50, 6000, FS)
    parts = np.concatenate([a.gate(lo, min(lo + 777, 6000), FS) for lo in range(-50, 6000, 777)])
    assert np.array_equal(whole, parts)


def test_gated_signal_multiplies_the_stream():
    noise = BandpassNoise(FS, 1000.0, 500.0, (1, 2, 3, 4), 8000)
    a = Activity(((0.2, 0.6),))
    gated = GatedSignal(noise, a, FS)
    assert np.array_equal(gated.samples(0, 8000), noise.samples(0, 8000) * a.gate(0, 8000, FS))
    assert len(gated) == len(noise)


def test_intervals_must_increase():
    with pytest.raises(ValueError, match="increasing"):
        Activity(((1.0, 2.0), (1.5, 3.0)))
    with pytest.raises(ValueError, match="increasing"):
        Activity(((2.0, 1.0),))


def test_envelope_finds_the_pauses_of_a_signal():
    rng = np.random.default_rng(3)
    x = rng.standard_normal(int(2.0 * FS))
    x[int(0.5 * FS) : int(1.2 * FS)] = 0.0  # a pause of 0.7 s
    a = envelope_activity(x, FS, len(x))
    assert len(a.on_s) == 2
    (on0, off0), (on1, off1) = a.on_s
    assert on0 == 0.0 and abs(off0 - 0.5) <= 0.02
    assert abs(on1 - 1.2) <= 0.02 and abs(off1 - 2.0) <= 0.02


def test_envelope_of_a_looped_signal_repeats_its_period():
    x = np.zeros(int(1.0 * FS))
    x[: int(0.4 * FS)] = np.random.default_rng(4).standard_normal(int(0.4 * FS))
    a = envelope_activity(x, FS, int(3.0 * FS), period=len(x))
    assert [round(v, 2) for pair in a.on_s for v in pair] == [0.0, 0.4, 1.0, 1.4, 2.0, 2.4]
