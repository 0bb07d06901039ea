"""Reverberant shoebox rooms: image sources for the moving-head renderer, plus a late tail.

Pure numerics (numpy, scipy) and pyroomacoustics for the room's geometry, materials and image
sources; no file is opened here.

**Frames.** The room's frame has its origin in a floor corner, x along its length, y along its
width, z up (pyroomacoustics' frame). The world frame F_0 (the head frame at k = 0, see
`binsim_loop.geometry`) sits at ``origin_m`` on the floor plan, at the ears' height, its front
(z) axis at ``heading_rad`` from the room's x axis towards its y axis and its y axis to the
head's **left** (the front turned by +90°):
``room_xy = origin + z_w·(cos h, sin h) + y_w·(-sin h, cos h)``.

**Early part: image sources.** pyroomacoustics' image-source model of the static source, up to
``max_order``, gives each image's position, reflection order and per-octave-band amplitude
factor (the product of the walls' reflection factors ``sqrt(1 - α)``). Each image becomes a
`VirtualSource` of the renderer at its world ``(y, z)`` with its height relative to the ears
(which lengthens the path; the HRIRs are those of the horizontal ring), so it gets its own HRIR
direction, ``1/r`` gain and delay while the head moves. Where the amplitude depends on the band
(a named material; air absorption, ``exp(-m r / 2)`` with the room's per-band coefficient ``m``
and ``r`` from the head's initial position) the band factors become a short **minimum-phase**
FIR (causal, with almost no group delay, so arrival times stay right) and the broadband
``gain`` is their RMS over bands. A target ``rt60_s`` gives every wall the absorption of
``pyroomacoustics.inverse_sabine`` (frequency independent).

**Late tail: the missing image sources, as diffuse noise.** An image-source model truncated at
order N is complete only up to the first arrival of an order-(N+1) image, ``t₁``; after that ever
more of the reflections are missing, and after the last order-N arrival all of them are. The
tail supplies exactly the missing energy, per octave band ``b``:

- up to ``t_lat`` (1.3 × the last order-N arrival), the energy per second of the missing
  images, computed in closed form from the shoebox's image lattice (every image of order > N,
  amplitude ``β_b^order · exp(-m_b r/2) · r₀/r``), smoothed over 5 ms;
- after ``t_lat``, an exponential decay at the **Eyring** rate of band ``b``
  (``1/τ_b = c S (-ln(1 - α_b)) / 4V + c m_b``, the decay an image-source model converges to),
  its level fitted to the whole lattice's energy over ``[t_lat/2, t_lat]`` and crossfaded in; it
  runs for the slowest band's RT60 beyond ``t_lat`` (60 dB of decay), then fades out.

Its fine structure is a **binaurally decorrelated diffuse field**: independent white noise
arriving from every direction of the HRIR ring, each through its HRIR pair, summed (so the
interaural coherence and the spectrum are those of a horizontal diffuse field for this head),
split into complementary octave bands and each band shaped by the square root of its energy
envelope. The tail does not follow the head (a diffuse field sounds the same whichever way the
head turns); it is convolved with the source signal statically. The realised reverberation
time is Eyring's, a little shorter than a target ``rt60_s`` (which is Sabine's, as
pyroomacoustics' ``inverse_sabine``): 0.35 s for the office's 0.4 s target.

Times follow the renderer: output sample ``n`` holds what arrived along a path of length
``r₀ + c·n/fs`` (``r₀`` the HRIR set's distance).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.fft as sfft

from binsim_loop.audio.hrir import HrirRings, HrirSet
from binsim_loop.audio.render import PoseTrack, Renderer, VirtualSource
from binsim_loop.audio.signals import padded_slice
from binsim_loop.geometry import Rectangle

__all__ = [
    "ImageSources",
    "LateTail",
    "RoomModel",
    "Shoebox",
    "band_fir",
    "on_floor",
    "image_lattice",
    "image_sources",
    "late_tail",
    "render_room",
    "room_floor",
    "room_model",
    "room_to_world",
    "room_virtual_sources",
    "shoebox",
    "world_to_room",
]

#: Closest the head's centre and the source may come to a wall, floor or ceiling, m.
WALL_CLEARANCE_M = 0.1
#: Taps of the minimum-phase FIR of a band-dependent reflection (< the renderer's block).
BAND_FIR_TAPS = 128
#: Time resolution of the tail's energy envelopes, s.
ENVELOPE_STEP_S = 1e-3
#: Smoothing of the missing images' energy (Hann window length), s.
ENVELOPE_SMOOTHING_S = 5e-3
#: The lattice of images is followed up to this multiple of the last order-N arrival.
LATTICE_SPAN = 1.3


# --------------------------------------------------------------------------- the room


@dataclass(frozen=True)
class Shoebox:
    """A shoebox room in SI units: all the room numerics read.

    Built from a scenario's ``[room]`` by `binsim_loop.scenario.schema.RoomConfig.shoebox`; the checks
    that name scenario keys are the scenario's (`binsim_loop.scenario.load_scenario`), and
    nothing here knows the scenario.

    Attributes
    ----------
    dimensions_m : tuple of 3 float, m
        Length (x), width (y) and height of the room.
    origin_m : tuple of 2 float, m
        F_0's origin (the head's start) on the floor plan, ``(x, y)`` in the room's frame.
    heading_rad : float, rad
        Direction F_0's front (z) axis faces, from the room's x axis towards its y axis.
    ear_height_m, source_height_m : float, m
        Above the floor.
    absorption : float or None
        Energy absorption coefficient of every wall, frequency independent (from a target
        RT60 by inverse Sabine); None when ``material`` is given.
    material : str or None
        A pyroomacoustics material of every wall (band-dependent absorption), or None.
    max_order : int
        Image-source order.
    air_absorption : bool
        Air absorption of the paths.
    tail : bool
        Add the late reverberant tail.
    """

    dimensions_m: tuple
    origin_m: tuple
    heading_rad: float
    ear_height_m: float
    source_height_m: float
    absorption: float | None = None
    material: str | None = None
    max_order: int = 3
    air_absorption: bool = True
    tail: bool = True


# --------------------------------------------------------------------------- frames


def _axes(room: Shoebox) -> tuple[np.ndarray, np.ndarray]:
    """F_0's front (z) and left (y) axes on the room's floor plan, unit vectors (x, y)."""
    h = room.heading_rad
    return np.array([np.cos(h), np.sin(h)]), np.array([-np.sin(h), np.cos(h)])


def world_to_room(points, room: Shoebox) -> np.ndarray:
    """World-frame (F_0) points on the room's floor plan.

    Parameters
    ----------
    points : array_like, shape (..., 2), m
        ``(y, z)`` in F_0.
    room : Shoebox

    Returns
    -------
    ndarray, shape (..., 2), m
        ``(x, y)`` in the room's frame.
    """
    points = np.asarray(points, dtype=float)
    front, left = _axes(room)
    return np.asarray(room.origin_m) + points[..., 1:2] * front + points[..., 0:1] * left


def room_to_world(points, room: Shoebox) -> np.ndarray:
    """Room floor-plan points in the world frame F_0 (inverse of `world_to_room`).

    Parameters
    ----------
    points : array_like, shape (..., 2), m
        ``(x, y)`` in the room's frame.
    room : Shoebox

    Returns
    -------
    ndarray, shape (..., 2), m
        ``(y, z)`` in F_0.
    """
    d = np.asarray(points, dtype=float) - np.asarray(room.origin_m)
    front, left = _axes(room)
    return np.stack([d @ left, d @ front], axis=-1)


def room_floor(room: Shoebox) -> Rectangle:
    """Where the head's centre may go: the floor plan, `WALL_CLEARANCE_M` from the walls, in F_0.

    Parameters
    ----------
    room : Shoebox

    Returns
    -------
    Rectangle
        In F_0 ``(y, z)`` coordinates, edges along the room's x and y axes.
    """
    length, width, _ = room.dimensions_m
    lo = WALL_CLEARANCE_M
    corner = room_to_world(np.array([lo, lo]), room)
    axes = room_to_world(np.array([[lo + 1, lo], [lo, lo + 1]]), room) - corner
    return Rectangle(corner, axes, np.array([length - 2 * lo, width - 2 * lo]))


# --------------------------------------------------------------------------- checks


def on_floor(room: Shoebox, points_world) -> np.ndarray:
    """Whether world points are on the floor plan, `WALL_CLEARANCE_M` from every wall.

    Parameters
    ----------
    room : Shoebox
    points_world : array_like, shape (..., 2), m
        ``(y, z)`` in F_0.

    Returns
    -------
    ndarray of bool, shape (...)
    """
    length, width, _ = room.dimensions_m
    lo = WALL_CLEARANCE_M
    xy = world_to_room(points_world, room)
    return (
        (lo <= xy[..., 0])
        & (xy[..., 0] <= length - lo)
        & (lo <= xy[..., 1])
        & (xy[..., 1] <= width - lo)
    )


def _material(room: Shoebox):
    """The pyroomacoustics material of every wall."""
    import pyroomacoustics as pra

    if room.absorption is not None:
        return pra.Material(float(room.absorption))
    return pra.Material(room.material)


# --------------------------------------------------------------------------- image sources


def shoebox(room: Shoebox, source_world, fs: float, sound_speed: float, max_order=None):
    """The pyroomacoustics room with the source in it.

    Parameters
    ----------
    room : Shoebox
    source_world : array_like, shape (2,), m
    fs : float, Hz
    sound_speed : float, m/s
    max_order : int, optional
        Image-source order (default ``room.max_order``).

    Returns
    -------
    pyroomacoustics.ShoeBox
        Its sound speed set to ``sound_speed``; one omnidirectional source, no microphone.
    """
    import pyroomacoustics as pra

    if not on_floor(room, source_world):
        raise ValueError(f"the source {np.asarray(source_world).tolist()} is not inside the room")
    pra_room = pra.ShoeBox(
        list(room.dimensions_m),
        fs=int(round(fs)),
        materials=_material(room),
        max_order=room.max_order if max_order is None else max_order,
        air_absorption=room.air_absorption,
    )
    pra_room.set_sound_speed(sound_speed)
    pra_room.add_source(list(world_to_room(source_world, room)) + [room.source_height_m])
    return pra_room


@dataclass(frozen=True)
class ImageSources:
    """The source's image sources up to the room's order.

    Attributes
    ----------
    positions : ndarray, shape (n, 3), m
        In the room's frame (x, y, z up); the direct path is one of them (order 0).
    orders : ndarray of int, shape (n,)
        Reflections along each path.
    band_gains : ndarray, shape (n_bands, n)
        Amplitude factor per octave band: walls' reflection factors times air absorption
        (from the head's initial position), without ``1/r``.
    band_centres_hz : ndarray, shape (n_bands,), Hz
    distances_m : ndarray, shape (n,), m
        From the head's initial position (the centre of the head).
    reflection : ndarray, shape (n_bands,)
        One wall's amplitude reflection factor ``sqrt(1 - α_b)`` (the same for every wall).
    air : ndarray, shape (n_bands,), 1/m
        Air's energy attenuation per metre (zeros without air absorption).
    """

    positions: np.ndarray
    orders: np.ndarray
    band_gains: np.ndarray
    band_centres_hz: np.ndarray
    distances_m: np.ndarray
    reflection: np.ndarray
    air: np.ndarray


def image_sources(room: Shoebox, source_world, fs: float, sound_speed: float) -> ImageSources:
    """The source's image sources (pyroomacoustics), seen from the head's initial position.

    Parameters
    ----------
    room : Shoebox
    source_world : array_like, shape (2,), m
    fs : float, Hz
    sound_speed : float, m/s

    Returns
    -------
    ImageSources
    """
    pra_room = shoebox(room, source_world, fs, sound_speed)
    head = np.array([*room.origin_m, room.ear_height_m])
    pra_room.add_microphone(head[:, None])
    pra_room.image_source_model()
    src = pra_room.sources[0]
    n_bands = pra_room.octave_bands.n_bands
    positions = np.asarray(src.images, dtype=float).T
    distances = np.linalg.norm(positions - head, axis=1)
    air = (
        np.zeros(n_bands)
        if pra_room.air_absorption is None
        else np.asarray(pra_room.air_absorption)
    )
    damping = np.broadcast_to(np.asarray(src.damping, dtype=float), (n_bands, len(positions)))
    walls = np.asarray(pra_room.walls[0].absorption, dtype=float)
    absorption = np.broadcast_to(walls, (n_bands,))
    return ImageSources(
        positions=positions,
        orders=np.asarray(src.orders, dtype=int),
        band_gains=damping * np.exp(-0.5 * air[:, None] * distances),
        band_centres_hz=np.asarray(pra_room.octave_bands.centers, dtype=float),
        distances_m=distances,
        reflection=np.sqrt(1 - absorption),
        air=air,
    )


def band_fir(
    band_gains: np.ndarray, centres_hz: np.ndarray, fs: float, n_taps: int = BAND_FIR_TAPS
) -> np.ndarray:
    """A minimum-phase FIR whose magnitude passes through octave-band gains.

    The magnitude is interpolated linearly in log-frequency between the band centres (constant
    beyond them), made minimum phase by the real cepstrum (homomorphic method) and truncated
    with a half-Hann taper.

    Parameters
    ----------
    band_gains : ndarray, shape (n_bands,)
        Amplitude gains (> 0).
    centres_hz : ndarray, shape (n_bands,), Hz
    fs : float, Hz
    n_taps : int

    Returns
    -------
    ndarray, shape (n_taps,)
    """
    n_fft = 16 * n_taps
    f = np.fft.rfftfreq(n_fft, 1 / fs)
    log_gain = np.interp(
        np.log2(np.maximum(f, 1.0)), np.log2(centres_hz), np.log(np.maximum(band_gains, 1e-6))
    )
    cepstrum = np.fft.irfft(log_gain, n_fft)
    fold = np.zeros(n_fft)
    fold[0] = cepstrum[0]
    fold[1 : n_fft // 2] = 2 * cepstrum[1 : n_fft // 2]
    fold[n_fft // 2] = cepstrum[n_fft // 2]
    h = np.fft.irfft(np.exp(np.fft.rfft(fold)), n_fft)[:n_taps]
    taper = np.ones(n_taps)
    tail = n_taps // 4
    taper[-tail:] = np.cos(np.linspace(0, np.pi / 2, tail)) ** 2
    return h * taper


def room_virtual_sources(
    room: Shoebox,
    source_world,
    fs: float,
    sound_speed: float,
    rings: HrirRings | None = None,
) -> list[VirtualSource]:
    """The direct path and every image source up to ``max_order``, as renderer sources.

    Parameters
    ----------
    room : Shoebox
    source_world : array_like, shape (2,), m
        The source's ``(y, z)`` in F_0.
    fs : float, Hz
    sound_speed : float, m/s
    rings : HrirRings, optional
        The HRIR file's rings of constant elevation: each image source is played through the
        ring nearest to its elevation seen from the head's initial position (floor and ceiling
        reflections come from below and above). Without them every source uses the renderer's
        horizontal ring (the height then only lengthens the path).

    Returns
    -------
    list of VirtualSource
        Direct path first (gain 1, no FIR: without reflections and air absorption this is the
        free field).
    """
    images = image_sources(room, source_world, fs, sound_speed)
    world = room_to_world(images.positions[:, :2], room)
    heights = images.positions[:, 2] - room.ear_height_m
    planar = np.hypot(*(images.positions[:, :2] - np.asarray(room.origin_m)).T)
    elevations = np.arctan2(heights, planar)
    order = np.argsort(images.orders, kind="stable")
    sources = []
    for i in order:
        bands = images.band_gains[:, i]
        gain = float(np.sqrt(np.mean(bands**2)))
        fir = None
        if np.ptp(bands) > 1e-6 * gain:
            fir = band_fir(bands / gain, images.band_centres_hz, fs)
        hrirs = None if rings is None else rings.nearest(elevations[i])
        sources.append(
            VirtualSource(world[i], gain=gain, fir=fir, height=float(heights[i]), hrirs=hrirs)
        )
    return sources


# --------------------------------------------------------------------------- late tail


def image_lattice(dims, source_room, radius: float) -> tuple[np.ndarray, np.ndarray]:
    """Every image of a point in a shoebox within ``radius`` of the origin's images' grid.

    Along an axis of length L, image index m sits at ``m·L + p`` (m even) or
    ``(m + 1)·L - p`` (m odd), after ``|m|`` reflections.

    Parameters
    ----------
    dims : array_like, shape (3,), m
        The room's length, width and height.
    source_room : array_like, shape (3,), m
        The point, in room coordinates.
    radius : float, m

    Returns
    -------
    positions : ndarray, shape (n, 3), m
    orders : ndarray of int, shape (n,)
        Reflections of each image.
    """
    coords, counts = [], []
    for length, p in zip(dims, source_room, strict=True):
        m = np.arange(-int(np.ceil(radius / length)) - 1, int(np.ceil(radius / length)) + 2)
        coords.append(np.where(m % 2 == 0, m * length + p, (m + 1) * length - p))
        counts.append(np.abs(m))
    grids = np.meshgrid(*coords, indexing="ij")
    orders = sum(np.meshgrid(*counts, indexing="ij"))
    return np.stack([g.ravel() for g in grids], axis=1), orders.ravel()


def _band_weights(f: np.ndarray, centres_hz: np.ndarray) -> np.ndarray:
    """Complementary octave bands on a frequency grid: shape (n_bands, n_f), summing to one."""
    x = np.log2(np.maximum(f, 1e-3))
    c = np.log2(centres_hz)
    # above[b]: share of each frequency above the crossover between bands b and b + 1 (a raised
    # cosine between their centres); consecutive differences telescope to one
    above = [
        np.sin(np.pi / 2 * np.clip((x - c[b]) / (c[b + 1] - c[b]), 0, 1)) ** 2
        for b in range(len(c) - 1)
    ]
    edges = [np.ones(len(f)), *above, np.zeros(len(f))]
    weights = np.stack([edges[b] - edges[b + 1] for b in range(len(c))])
    return weights


@dataclass(frozen=True)
class LateTail:
    """The late reverberation as a static binaural filter.

    Attributes
    ----------
    offset : int, samples
        Renderer time of the filter's first tap (see the module docstring).
    filters : ndarray, shape (2, n)
        Left ear first.
    start_s : float, s
        Path time (``r/c``) where the image-source model stops being complete: the first
        arrival of an order ``max_order + 1`` image.
    decay_times_s : ndarray, shape (n_bands,), s
        Eyring RT60 per octave band.
    band_centres_hz : ndarray, shape (n_bands,), Hz
    """

    offset: int
    filters: np.ndarray
    start_s: float
    decay_times_s: np.ndarray
    band_centres_hz: np.ndarray


def late_tail(
    room: Shoebox,
    source_world,
    hrir_set: HrirSet,
    sound_speed: float,
    rng: np.random.Generator,
    images: ImageSources | None = None,
) -> LateTail:
    """The diffuse tail that stands in for the image sources above ``max_order``.

    Parameters
    ----------
    room : Shoebox
    source_world : array_like, shape (2,), m
    hrir_set : HrirSet
        At the rendering rate; its ring of directions makes the diffuse field.
    sound_speed : float, m/s
    rng : numpy.random.Generator
        Draws the noise.
    images : ImageSources, optional
        `image_sources` of the same room (computed when not given).

    Returns
    -------
    LateTail
    """
    fs = hrir_set.fs
    c = sound_speed
    r0 = hrir_set.distance_m
    if images is None:
        images = image_sources(room, source_world, fs, sound_speed)
    dims = np.asarray(room.dimensions_m, dtype=float)
    head = np.array([*room.origin_m, room.ear_height_m])
    source_room = images.positions[images.orders == 0][0]
    beta, air, centres = images.reflection, images.air, images.band_centres_hz
    volume = np.prod(dims)
    surface = 2 * (dims[0] * dims[1] + dims[0] * dims[2] + dims[1] * dims[2])
    rate = c * surface / (4 * volume) * -np.log(np.maximum(beta**2, 1e-12)) + c * air  # 1/s
    decay_times = 6 * np.log(10) / rate

    t_last = images.distances_m.max() / c
    t_lat = LATTICE_SPAN * t_last + 0.01
    positions, orders = image_lattice(dims, source_room, c * t_lat + np.linalg.norm(head))
    r = np.linalg.norm(positions - head, axis=1)
    keep = r <= c * t_lat
    r, orders = r[keep], orders[keep]
    start_s = float(r[orders > room.max_order].min() / c)
    # energy per image and band, as the renderer plays it (amplitude r₀/r at the ear)
    energy = (beta[:, None] ** orders * np.exp(-0.5 * air[:, None] * r) * r0 / r) ** 2

    step = ENVELOPE_STEP_S
    t_end = t_lat + decay_times.max()
    grid = np.arange(0.0, t_end + step, step)  # bin centres, s
    edges = np.append(grid - step / 2, grid[-1] + step / 2)
    missing = (
        np.stack(
            [np.histogram(r / c, edges, weights=e * (orders > room.max_order))[0] for e in energy]
        )
        / step
    )
    every = np.stack([np.histogram(r / c, edges, weights=e)[0] for e in energy]) / step
    smooth = np.hanning(int(round(ENVELOPE_SMOOTHING_S / step)) + 2)[1:-1]
    smooth /= smooth.sum()
    missing = np.stack([np.convolve(m, smooth, mode="same") for m in missing])
    # beyond the lattice: Eyring decay, level fitted to the whole lattice on [t_lat/2, t_lat]
    fit = (grid >= t_lat / 2) & (grid <= t_lat)
    level = every[:, fit].sum(1) / np.exp(-rate[:, None] * grid[fit]).sum(1)
    decay = level[:, None] * np.exp(-rate[:, None] * grid)
    blend = np.clip((grid - 0.8 * t_lat) / (0.2 * t_lat), 0, 1)
    power = (1 - blend) * missing + blend * decay  # energy per second, per band
    power *= grid >= start_s - ENVELOPE_SMOOTHING_S
    fade_out = np.clip((t_end - grid) / (0.1 * decay_times.max()), 0, 1)
    power *= fade_out

    # the diffuse binaural noise: every direction of the ring, through its HRIR pair
    t0 = start_s - ENVELOPE_SMOOTHING_S
    n = int(np.ceil((t_end - t0) * fs))
    n_fft = sfft.next_fast_len(max(n, 2 * hrir_set.n_taps))
    spectrum = np.zeros((2, n_fft // 2 + 1), dtype=complex)
    for pair in hrir_set.hrirs:
        noise = sfft.rfft(rng.standard_normal(n_fft))
        spectrum += sfft.rfft(pair, n_fft, axis=-1) * noise
    spectrum /= np.sqrt(len(hrir_set.hrirs))
    bands = _band_weights(np.fft.rfftfreq(n_fft, 1 / fs), centres)
    t = t0 + np.arange(n) / fs
    filters = np.zeros((2, n))
    for b in range(len(centres)):
        band = sfft.irfft(spectrum * bands[b], n_fft, axis=-1)[:, :n]
        filters += band * np.sqrt(np.interp(t, grid, power[b]) / fs)
    offset = int(round((t0 - r0 / c) * fs))
    return LateTail(offset, filters, start_s, decay_times, centres)


# --------------------------------------------------------------------------- rendering


@dataclass(frozen=True)
class RoomModel:
    """What `render_room` needs: the image sources and the tail, built once per room.

    Attributes
    ----------
    sources : list of VirtualSource
        Direct path first.
    tail : LateTail or None
        None when ``room.tail = false``.
    """

    sources: list
    tail: LateTail | None


def room_model(
    room: Shoebox,
    source_world,
    hrir_set: HrirSet,
    sound_speed: float,
    rng: np.random.Generator,
    rings: HrirRings | None = None,
) -> RoomModel:
    """Image sources and late tail of a room (build once, render any chunks with it).

    Parameters
    ----------
    room : Shoebox
    source_world : array_like, shape (2,), m
    hrir_set : HrirSet
        At the rendering rate.
    sound_speed : float, m/s
    rng : numpy.random.Generator
        Draws the tail's noise (unused without a tail).
    rings : HrirRings, optional
        The file's elevation rings (`binsim_loop.audio.sofa_io.load_hrir_rings`), for the image
        sources above and below the ears; see `room_virtual_sources`.

    Returns
    -------
    RoomModel
    """
    fs = hrir_set.fs
    sources = room_virtual_sources(room, source_world, fs, sound_speed, rings)
    tail = None
    if room.tail:
        tail = late_tail(room, source_world, hrir_set, sound_speed, rng)
    return RoomModel(sources, tail)


#: Output samples per overlap-save pass of the late tail (on a grid of absolute samples).
TAIL_HOP = 1 << 15


def _tail_part(signal, tail: LateTail, start: int, stop: int) -> np.ndarray:
    """``signal`` convolved with the tail on output samples ``[start, stop)``.

    Overlap-save on a grid of `TAIL_HOP` output samples tied to absolute indices: a sample is
    always computed in the same pass, so rendering in chunks gives the same samples bit for bit.
    """
    n_taps = tail.filters.shape[1]
    out = np.zeros((2, stop - start))
    if stop - tail.offset <= 0 or start - tail.offset - n_taps + 1 >= len(signal):
        return out
    n_fft = sfft.next_fast_len(TAIL_HOP + n_taps - 1, real=True)
    spectra = sfft.rfft(tail.filters, n_fft, axis=-1)
    for k in range(start // TAIL_HOP, -(-stop // TAIL_HOP)):
        lo = (
            k * TAIL_HOP - tail.offset - n_taps + 1
        )  # the pass reads the signal on [lo, lo + n_fft)
        x = padded_slice(signal, lo, lo + n_fft).astype(float)
        y = sfft.irfft(sfft.rfft(x) * spectra, n_fft, axis=-1)[:, n_taps - 1 :][:, :TAIL_HOP]
        a, b = max(start, k * TAIL_HOP), min(stop, (k + 1) * TAIL_HOP)
        out[:, a - start : b - start] = y[:, a - k * TAIL_HOP : b - k * TAIL_HOP]
    return out


def render_room(
    renderer: Renderer,
    signal: np.ndarray,
    model: RoomModel,
    track: PoseTrack,
    start: int = 0,
    stop: int | None = None,
) -> np.ndarray:
    """Ear signals in a room: image sources through the moving-head renderer, plus the tail.

    Exact in chunks: rendering ``[a, b)`` then ``[b, c)`` gives ``[a, c)`` (the same model).

    Parameters
    ----------
    renderer : Renderer
    signal : ndarray, shape (n,), or a streamed signal (`binsim_loop.audio.signals`)
        The source signal, sample 0 emitted at t = 0; zero outside.
    model : RoomModel
        From `room_model`.
    track : PoseTrack
    start, stop : int, samples
        Output range; ``stop`` defaults to ``len(signal)``.

    Returns
    -------
    ndarray, shape (2, stop - start)
        Left ear first.
    """
    stop = len(signal) if stop is None else stop
    ears = renderer.render_many_sources(signal, model.sources, track, start, stop)
    if model.tail is not None:
        ears += _tail_part(signal, model.tail, start, stop)
    return ears
