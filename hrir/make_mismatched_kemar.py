"""Make ``hrir/kemar_mismatched_head.sofa``: a head that is not the listener's model of itself.

A real robot never has its own HRIRs exactly. This script makes, from the shipped MIT KEMAR
set's horizontal ring, the HRIRs of a different head to *hear* with (``audio.hrir``) while the
listener keeps calibrating its cues on the shipped set (``cues.hrir``):

1. **ITDs scaled by 1.1** (a head about 10 % wider): each direction's two onsets (the -20 dB
   onsets of `binsim_loop.audio.hrir.onset_delays`) are moved apart about their mean by 10 %.
2. **Spectra warped** as a 10 % larger head and pinna would: each onset-aligned spectrum is
   read at 1.1·f (``H'(f) = H(1.1 f)``: every spectral feature moves down by 1/1.1), faded to
   zero over the top 10 % of the band where 1.1·f leaves it.
3. **Not mirror-symmetric:** each response gets a smooth, seeded spectral ripple of ±1.5 dB
   (three cosines in log-frequency, drawn per direction and ear), as real heads and microphones
   differ from ear to ear.

The onsets are put back as exact phase ramps; the responses keep 512 taps at 44.1 kHz, 1.4 m.
Usage (deterministic; about a second)::

    python hrir/make_mismatched_kemar.py            # writes hrir/kemar_mismatched_head.sofa

Checked when written (printed): the calibrated ITD in the 1 kHz band of the directions within
60° of the interaural axis grows by 9.5 % (median; the fitted Woodworth radius from 0.100 to
0.109 m), the broadband interaural level differences change by up to 2.6 dB, and the set is no
longer a mirror image (13 % of the peak).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import scipy.fft as sfft
import sofar

from binsim_loop.audio.hrir import onset_delays
from binsim_loop.audio.sofa_io import load_hrir_set
from binsim_loop.cues import calibrate

HERE = Path(__file__).resolve().parent
SOURCE = HERE / "mit_kemar_normal_pinna.sofa"
TARGET = HERE / "kemar_mismatched_head.sofa"
#: The head's scale: ITDs × SCALE, spectral features at f / SCALE.
SCALE = 1.1
#: Peak of the per-response spectral ripple, dB.
RIPPLE_DB = 1.5
SEED = 2017


def _ramp(delay: np.ndarray, n_fft: int) -> np.ndarray:
    k = np.arange(n_fft // 2 + 1)
    return np.exp(-2j * np.pi * np.asarray(delay)[..., None] * k / n_fft)


def mismatched(hrirs: np.ndarray, fs: float, rng: np.random.Generator) -> np.ndarray:
    """The three steps of the module docstring on responses of shape (M, 2, N)."""
    n_taps = hrirs.shape[-1]
    n_fft = 8 * n_taps
    onsets = onset_delays(hrirs)  # (M, 2), samples
    aligned = sfft.rfft(hrirs, n_fft, axis=-1) * _ramp(-onsets, n_fft)
    freqs = np.fft.rfftfreq(n_fft, 1 / fs)
    read_at = np.minimum(SCALE * freqs, fs / 2)
    warped = np.empty_like(aligned)
    for index in np.ndindex(aligned.shape[:2]):
        h = aligned[index]
        warped[index] = np.interp(read_at, freqs, h.real) + 1j * np.interp(read_at, freqs, h.imag)
    top = fs / 2 / SCALE  # above it, 1.1 f is beyond Nyquist: fade out over the last 10 %
    fade = np.clip((top - freqs) / (0.1 * top), 0, 1)
    warped *= np.sin(0.5 * np.pi * fade) ** 2
    log_f = np.log(np.maximum(freqs, 20.0) / 20.0) / np.log(fs / 2 / 20.0)  # 0 … 1
    phases = rng.uniform(0, 2 * np.pi, aligned.shape[:2] + (3,))
    cycles = np.array([1.0, 2.3, 4.1])
    ripple_db = (
        RIPPLE_DB
        / 3
        * np.sum(np.cos(2 * np.pi * cycles * log_f[:, None] + phases[..., None, :]), axis=-1)
    )
    warped *= 10 ** (ripple_db / 20)
    centre = onsets.mean(axis=1, keepdims=True)
    new_onsets = centre + SCALE * (onsets - centre)
    out = sfft.irfft(warped * _ramp(new_onsets, n_fft), n_fft, axis=-1)
    return out[..., :n_taps]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=str(TARGET), help="SOFA file to write")
    args = parser.parse_args(argv)
    kemar = load_hrir_set(SOURCE)
    hrirs = mismatched(kemar.hrirs, kemar.fs, np.random.default_rng(SEED))
    sofa = sofar.Sofa("SimpleFreeFieldHRIR")
    sofa.GLOBAL_Title = "MIT KEMAR, horizontal ring, made into another head"
    sofa.GLOBAL_Comment = (
        f"hrir/make_mismatched_kemar.py: ITDs x {SCALE}, spectra read at {SCALE} f, "
        f"+-{RIPPLE_DB} dB seeded ripple (seed {SEED}); from MIT KEMAR (Gardner & Martin 1994)"
    )
    sofa.GLOBAL_License = "as the MIT KEMAR set: free use, cite Gardner & Martin (1995)"
    sofa.Data_IR = hrirs
    sofa.Data_SamplingRate = kemar.fs
    theta_deg = np.rad2deg(kemar.azimuths)
    sofa.SourcePosition = np.column_stack(
        [
            np.mod(-theta_deg, 360),
            np.zeros_like(theta_deg),
            np.full_like(theta_deg, kemar.distance_m),
        ]
    )
    sofar.write_sofa(args.out, sofa)

    made = load_hrir_set(args.out)
    lateral = np.abs(np.abs(np.rad2deg(kemar.azimuths)) - 90) <= 60
    old = calibrate(kemar, sharpness_snr_db=None).measured_itd_s  # in the 1 kHz band
    new = calibrate(made, sharpness_snr_db=None).measured_itd_s
    ratio = np.median(new[lateral] / old[lateral])
    ild = lambda h: 10 * np.log10(np.sum(h[:, 0] ** 2, -1) / np.sum(h[:, 1] ** 2, -1))  # noqa: E731
    theta = made.azimuths
    mirror_of = [int(np.argmin(np.abs(np.angle(np.exp(1j * (theta + t)))))) for t in theta]
    mirrored = made.hrirs[mirror_of][:, ::-1]  # direction -θ, ears swapped
    mirror = np.max(np.abs(mirrored - made.hrirs)) / np.max(np.abs(made.hrirs))
    print(
        f"wrote {args.out}: lateral ITD ratio (1 kHz band) {ratio:.3f}, ILD change up to "
        f"{np.max(np.abs(ild(made.hrirs) - ild(kemar.hrirs))):.1f} dB, mirror asymmetry {mirror:.2f}"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
