"""What the head hears: SOFA files, HRIRs, source signals, the moving-head renderer, rooms, WAV.

- `sofa_io`: reading and checking SOFA files (the edge where HRIR files are opened);
- `hrir`: HRIR sets, onset-aligned interpolation in azimuth;
- `signals`: streamed source signals (band-passed noise, sensor noise), SNR, resampling;
- `render`: the time-varying binaural renderer of a moving head;
- `room`: shoebox rooms (image sources through the renderer, a late tail);
- `wav`: reading and writing WAV files in blocks (the edge where audio files are opened);
- `activity`, `source`: when a source plays, and the recipes of what it plays.
"""

from binsim_loop._lazy import lazy_exports

#: Public name → the module that defines it (imported on first use).
_EXPORTS = {
    "Activity": "binsim_loop.audio.activity",
    "FileSignal": "binsim_loop.audio.source",
    "HrirSet": "binsim_loop.audio.hrir",
    "NoiseSignal": "binsim_loop.audio.source",
    "PoseTrack": "binsim_loop.audio.render",
    "Renderer": "binsim_loop.audio.render",
    "Shoebox": "binsim_loop.audio.room",
    "Source": "binsim_loop.audio.source",
    "VirtualSource": "binsim_loop.audio.render",
    "WavStats": "binsim_loop.audio.wav",
    "bandpass_noise": "binsim_loop.audio.signals",
    "load_hrir_rings": "binsim_loop.audio.sofa_io",
    "load_hrir_set": "binsim_loop.audio.sofa_io",
    "shipped_hrir_path": "binsim_loop.shipped",
    "write_binaural_wav": "binsim_loop.audio.wav",
}

__all__ = sorted(_EXPORTS)

__getattr__, __dir__ = lazy_exports(__name__, globals(), _EXPORTS)
