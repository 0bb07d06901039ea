"""Ear order from the data: louder and earlier for sources on its side; positions break ties.

The files are the shipped KEMAR ring (read with netCDF4, not the loader) written in two layouts:
SOFA 0.4 as the ARI SOFA API (<= 1.1.0) wrote it (``ReceiverPosition`` (R, C, I)), and SOFA 1.0
(``ReceiverPosition`` (R, C)), with receiver positions that agree with the data or contradict it.
"""

from __future__ import annotations

import csv
import logging

import numpy as np
import pytest
import scipy.signal
import soundfile
from conftest import (
    SOFA_0_4_ATTRIBUTES,
    SOFA_1_0_ATTRIBUTES,
    kemar_ring_raw,
    sofa_variables,
    write_raw_sofa,
)

from binsim_loop.audio.hrir import delayed_responses, ear_evidence, onset_delays
from binsim_loop.audio.sofa_io import load_hrir_set
from binsim_loop.cli import main

LEFT_AT_0 = ((0, 0.09, 0), (0, -0.09, 0))  # receiver 0 at +y: the left ear (SOFA's default)
LEFT_AT_1 = ((0, -0.09, 0), (0, 0.09, 0))

#: (layout attributes, ReceiverPosition dims, positions, data's left receiver, a note expected)
CASES = {
    "1.0, positions agree": (SOFA_1_0_ATTRIBUTES, ("R", "C"), LEFT_AT_0, 0, False),
    "1.0, right ear first, positions agree": (SOFA_1_0_ATTRIBUTES, ("R", "C"), LEFT_AT_1, 1, False),
    "1.0, positions contradict": (SOFA_1_0_ATTRIBUTES, ("R", "C"), LEFT_AT_0, 1, True),
    "0.4 (old ARI API), positions contradict": (
        SOFA_0_4_ATTRIBUTES,
        ("R", "C", "I"),
        LEFT_AT_1,
        0,
        True,
    ),
    "0.4, positions agree": (SOFA_0_4_ATTRIBUTES, ("R", "C", "I"), LEFT_AT_0, 0, False),
}


def write_case(folder, name):
    attributes, dims, receivers, data_left, _ = CASES[name]
    azimuth, ir = kemar_ring_raw()  # receiver 0 = left ear
    if data_left == 1:
        ir = ir[:, ::-1]
    path = folder / (
        name.replace(" ", "_").replace(",", "").replace("(", "").replace(")", "") + ".sofa"
    )
    return write_raw_sofa(
        path, sofa_variables(azimuth, ir, receivers=receivers, receiver_dims=dims), attributes
    )


@pytest.mark.parametrize("name", list(CASES))
def test_the_data_decide_and_a_contradiction_is_noted(tmp_path, name, caplog):
    path = write_case(tmp_path, name)
    azimuth, ir = kemar_ring_raw()
    with caplog.at_level(logging.WARNING, logger="binsim_loop"):
        hrir_set = load_hrir_set(path)
    # reference: the raw responses, left ear first, at the loaded set's directions
    for i, theta in enumerate(hrir_set.azimuths):
        raw = int(np.argmin(np.abs((azimuth + np.rad2deg(theta) + 180) % 360 - 180)))
        np.testing.assert_array_equal(hrir_set.hrirs[i], ir[raw])
    notes = [r.getMessage() for r in caplog.records]
    if CASES[name][4]:
        assert len(notes) == 1 and str(path) in notes[0] and "following the data" in notes[0]
        assert "\n" not in notes[0]
    else:
        assert notes == []


def test_symmetric_data_follow_the_positions(tmp_path, caplog):
    """A set whose two ears are identical says nothing: ReceiverPosition decides, no note."""
    azimuth, ir = kemar_ring_raw()
    left_only = np.stack([ir[:, 0], 0.5 * ir[:, 0]], axis=1)  # receiver 1 quieter everywhere
    same = np.stack([ir[:, 0], ir[:, 0]], axis=1)
    assert ear_evidence(same, np.sin(np.deg2rad(azimuth)), 44100).left is None
    # a constant level difference at every direction is not a lateral cue either
    assert ear_evidence(left_only, np.sin(np.deg2rad(azimuth)), 44100).left is None
    variables = sofa_variables(azimuth, left_only, receivers=LEFT_AT_1)
    with caplog.at_level(logging.WARNING, logger="binsim_loop"):
        hrir_set = load_hrir_set(
            write_raw_sofa(tmp_path / "sym.sofa", variables, SOFA_1_0_ATTRIBUTES)
        )
    assert caplog.records == []
    np.testing.assert_array_equal(hrir_set.hrirs[:, 0], 0.5 * hrir_set.hrirs[:, 1])


def test_no_receiver_positions_at_all(tmp_path):
    azimuth, ir = kemar_ring_raw()
    variables = sofa_variables(azimuth, ir[:, ::-1])
    del variables["ReceiverPosition"]
    hrir_set = load_hrir_set(write_raw_sofa(tmp_path / "bare.sofa", variables, SOFA_1_0_ATTRIBUTES))
    right = hrir_set.hrirs[int(np.argmin(np.abs(hrir_set.azimuths - np.pi / 2)))]
    assert np.sum(right[1] ** 2) > 10 * np.sum(right[0] ** 2)


#: Still head, source 1.4 m away at these θ (deg, positive to the right).
SIDES_DEG = (-90.0, -45.0, 45.0, 90.0)


@pytest.mark.parametrize(
    "name",
    [
        "0.4 (old ARI API), positions contradict",
        pytest.param("1.0, positions contradict", marks=pytest.mark.slow),
    ],
)
def test_near_ear_louder_and_leading_in_the_wav_and_the_cues(tmp_path, name, capsys):
    """``render`` then ``cues`` with the file: the note once, one line; the near ear leads."""
    path = write_case(tmp_path, name)
    for theta_deg in SIDES_DEG:
        theta = np.deg2rad(theta_deg)
        scenario = tmp_path / f"s{theta_deg:+.0f}.toml"
        scenario.write_text(
            f'[audio]\nhrir = "{path}"\n[head]\nduration_s = 0.5\n'
            f"[source]\nposition = [{float(-1.4 * np.sin(theta))!r}, {float(1.4 * np.cos(theta))!r}]\n"
        )
        out = tmp_path / f"r{theta_deg:+.0f}"
        assert main(["render", str(scenario), "--out", str(out)]) == 0
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and str(path) in err[0] and "note:" in err[0]
        ears, _ = soundfile.read(str(out / "binaural.wav"), always_2d=True)
        near, far = (1, 0) if theta_deg > 0 else (0, 1)
        rms = np.sqrt(np.mean(ears**2, axis=0))
        assert rms[near] > 1.5 * rms[far]
        xcorr = scipy.signal.correlate(ears[:, far], ears[:, near], "full", method="fft")
        lag = np.argmax(xcorr) - (len(ears) - 1)
        assert lag > 0  # the far ear hears it later
        if abs(theta_deg) == 90.0:
            cues_out = tmp_path / f"c{theta_deg:+.0f}"
            wav = str(out / "binaural.wav")
            assert main(["cues", wav, "--hrir", str(path), "--out", str(cues_out)]) == 0
            assert capsys.readouterr().err.count("note:") == 1
            with open(cues_out / "cues.csv", newline="") as f:
                itd = np.array([float(r["itd_us"]) for r in csv.DictReader(f)])
            assert np.all(np.sign(itd) == np.sign(theta_deg))  # ITD > 0: the right ear leads


def test_level_and_onset_contradicting_each_other_say_nothing():
    """Receiver 0 louder on the left but later there: no decision (the positions break it)."""
    azimuth, ir = kemar_ring_raw()
    lateral = np.sin(np.deg2rad(azimuth))
    base = np.broadcast_to(ir[18, 0], (len(azimuth), 2, ir.shape[-1]))  # one response
    delays = np.column_stack([10 + 10 * lateral, np.full_like(lateral, 10)])  # r0 later on the left
    pairs = delayed_responses(base, delays)
    pairs[:, 0] *= 10 ** (lateral[:, None] / 2)  # ... and louder there (+10 dB at 90°)
    evidence = ear_evidence(pairs, lateral, 44100)
    assert evidence.level_db > 1 and evidence.onset_s < -20e-6
    assert evidence.left is None


def test_the_onsets_of_data_delay_count(tmp_path, caplog):
    """Identical responses, the ITD only in Data.Delay (right ear first): the delays decide."""
    azimuth, ir = kemar_ring_raw()
    same = np.stack([ir[:, 0, :], ir[:, 0, :]], axis=1)
    same[:, :, :] = ir[36, 0]  # one response everywhere, both ears: no level cue at all
    itd = 30 * np.sin(np.deg2rad(azimuth))  # samples, the left ear leading on the left
    delays = np.column_stack([30 - itd / 2, 30 + itd / 2])[:, ::-1]  # stored right ear first
    variables = sofa_variables(azimuth, same, receivers=LEFT_AT_0, delay=delays)
    path = write_raw_sofa(tmp_path / "delays.sofa", variables, SOFA_1_0_ATTRIBUTES)
    with caplog.at_level(logging.WARNING, logger="binsim_loop"):
        hrir_set = load_hrir_set(path)
    assert (
        len(caplog.records) == 1 and "receiver 1 is louder (0 dB)" in caplog.records[0].getMessage()
    )
    onsets = onset_delays(hrir_set.hrirs)
    right = int(np.argmin(np.abs(hrir_set.azimuths - np.pi / 2)))
    assert onsets[right, 1] < onsets[right, 0] - 20
