"""Write ``speech_like.wav``: 6 s of a synthetic, speech-like voice (deterministic).

Real recordings cannot be shipped or downloaded here, so this makes a signal with speech's
statistics that matter for localization: a glottal pulse train with a wandering pitch
(100-160 Hz) through vowel formant resonances that change every syllable (about 4 syllables
per second, with pauses), plus short fricative noise bursts. Its pseudo-likelihood modes are
broader and its cues intermittent, unlike the paper's steady band-passed noise.

Usage: ``python scenarios/make_speech_like.py`` (writes beside this file).
"""

from pathlib import Path

import numpy as np
import scipy.signal as ssig
import soundfile

FS = 16000
SECONDS = 6.0
#: (F1, F2, F3) in Hz of a few vowels.
VOWELS = [
    (730, 1090, 2440),
    (270, 2290, 3010),
    (300, 870, 2240),
    (530, 1840, 2480),
    (570, 840, 2410),
]


def resonator(f, bw, fs):
    r = np.exp(-np.pi * bw / fs)
    return [1 - r], [1, -2 * r * np.cos(2 * np.pi * f / fs), r * r]


def main() -> None:
    rng = np.random.default_rng(2017)
    n = int(SECONDS * FS)
    t = np.arange(n) / FS
    pitch = 130 + 25 * np.sin(2 * np.pi * 0.7 * t) + 8 * np.sin(2 * np.pi * 3.1 * t)
    phase = np.cumsum(pitch / FS)
    pulses = np.diff(np.floor(phase), prepend=0.0)  # one impulse per glottal period
    source = ssig.lfilter([1.0], [1, -0.95], pulses)  # glottal roll-off
    out = np.zeros(n)
    syllable = int(0.25 * FS)
    for start in range(0, n, syllable):
        stop = min(start + syllable, n)
        seg = source[start:stop]
        if rng.random() < 0.2:  # a pause
            continue
        f1, f2, f3 = VOWELS[rng.integers(len(VOWELS))]
        voiced = sum(
            ssig.lfilter(*resonator(f, 80 + 0.05 * f, FS), seg) * g
            for f, g in ((f1, 1.0), (f2, 0.6), (f3, 0.3))
        )
        env = np.sin(np.pi * np.linspace(0, 1, len(seg))) ** 1.5
        out[start:stop] += voiced * env
        if rng.random() < 0.4:  # a fricative at the syllable's start
            m = min(int(0.06 * FS), len(seg))
            hiss = ssig.lfilter(
                *ssig.butter(4, [3000, 7000], "bandpass", fs=FS), rng.standard_normal(m)
            )
            out[start : start + m] += 0.15 * hiss * np.hanning(m)
    out *= 0.5 / np.abs(out).max()
    path = Path(__file__).with_name("speech_like.wav")
    soundfile.write(path, out, FS, subtype="PCM_16")
    print(f"wrote {path} ({SECONDS:g} s, {FS} Hz)")


if __name__ == "__main__":
    main()
