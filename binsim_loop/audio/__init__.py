"""What the head hears: SOFA files, HRIRs, source signals, the moving-head renderer, rooms, WAV.

- `sofa_io`: reading and checking SOFA files (the edge where HRIR files are opened);
- `hrir`: HRIR sets, onset-aligned interpolation in azimuth;
- `signals`: streamed source signals (band-passed noise, sensor noise), SNR, resampling;
- `render`: the time-varying binaural renderer of a moving head;
- `room`: shoebox rooms (image sources through the renderer, a late tail);
- `wav`: reading and writing WAV files in blocks (the edge where audio files are opened).
"""
