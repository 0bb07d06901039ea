"""The pictures of a run's (or a render's) video: the scene from above, the belief.

The picture (1280 × 720, 25 frames/s by default) shows

- **left**, the world frame from above (z, the initial front, to the right; y, the initial
  left, up): the source, the head (to scale, its nose towards its front, its left ear blue
  and right ear red), its path so far and, in a closed-loop run, the belief of the latest
  step: every Gaussian component's 99 % ellipse (the more opaque, the heavier) and the
  planner's Gaussian (the hand-off) in bold with its mean;
- **right**, for a run, the entropy of the belief so far and the azimuth pseudo-likelihood
  the belief was last updated with (head-frame θ at the time of listening, with the true
  azimuth and its front/back mirror, and the azimuths of the belief's components); for a
  render (no belief), the source's azimuth seen from the head and the level at each ear.

The frame shown at ``i / fps`` is the scene at that time. `RunFrames.draw` gives it as an RGBA
array; `binsim_loop.plotting.video.encoding` turns the pictures and the sound into an MP4.

**Speed.** Figures are drawn on the Agg canvas with blitting: the axes and everything that
changes only once per control step (the belief, the entropy so far, the pseudo-likelihood)
are drawn once per step into a background, and each frame restores that background and
draws only the moving parts (the head, its path, the time cursors).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from binsim_loop.constants import DEFAULT_HEAD_RADIUS_M, DEFAULT_SOUND_SPEED
from binsim_loop.geometry import azimuth, world_to_head
from binsim_loop.plotting.run import CHI2_99, source_colours, track_colours, world_axes_ellipse

__all__ = [
    "HEAD_FACE",
    "HEAD_NOSE",
    "LEFT_EAR",
    "RIGHT_EAR",
    "RunFrames",
    "VideoSettings",
    "ear_levels",
    "room_walls",
]

#: Colours of the moving head (the tests find the head by its face colour).
HEAD_FACE = "#f6a04d"
HEAD_NOSE = "#6b2f0b"
LEFT_EAR = "#1f4fd0"
RIGHT_EAR = "#d0201f"


@dataclass(frozen=True)
class VideoSettings:
    """How the video is made.

    Attributes
    ----------
    width, height : int, pixels
        Even numbers (yuv420p).
    fps : int, frames per second
    crf : int
        x264's constant rate factor (lower: better and larger; 23 is its default).
    preset : str
        x264's speed preset.
    audio_bit_rate : int, bit/s
        AAC, both channels together.
    hold_s : float, s
        The last picture is held this long after the sound ends (silence).
    """

    width: int = 1280
    height: int = 720
    fps: int = 25
    crf: int = 23
    preset: str = "superfast"
    audio_bit_rate: int = 320_000
    hold_s: float = 1.0

    def __post_init__(self):
        if self.width % 2 or self.height % 2 or self.width < 320 or self.height < 240:
            raise ValueError(f"video size {self.width}x{self.height}: even, at least 320x240")
        if self.fps < 1:
            raise ValueError(f"fps {self.fps}: at least 1")


def _wrapped(times_s: np.ndarray, angle_deg: np.ndarray):
    """Break a curve of angles where it wraps around ±180° (NaN in the gaps)."""
    jumps = np.flatnonzero(np.abs(np.diff(angle_deg)) > 180) + 1
    return np.insert(times_s, jumps, np.nan), np.insert(angle_deg, jumps, np.nan)


def _ellipse_params(mean, cov, prob_scale=CHI2_99):
    """Centre (z, y), width, height and angle (deg) of a 99 % ellipse on the z-right, y-up page."""
    e = world_axes_ellipse(mean, cov, prob_scale)
    return e.center, e.width, e.height, e.angle


def _heard_nothing(record) -> np.ndarray:
    """Steps whose listening window was analysed and did not update the belief, shape (K+1,)."""
    return np.isfinite(record.heard_share) & ~record.updated


class RunFrames:
    """The video's pictures: a figure on the Agg canvas, drawn for any time of the run.

    Parameters
    ----------
    track : PoseTrack
        The head's keyframes (``(y, z, heading)`` in the world frame, m, m, rad).
    duration_s : float, s
        Of the sound; the time axis of the panels.
    source_world : array_like, shape (2,) or (n_sources, 2), m
        ``(y, z)`` of the source, or of each of several (each drawn in its own colour, with
        the believed sources of a run's `RunRecord.sources` in the colour of the true source
        each is assigned to).
    record : RunRecord, optional
        A closed-loop run: its belief, entropy and pseudo-likelihood are shown. None (a render):
        the source's azimuth and the ear levels are shown instead.
    levels : tuple of (ndarray, ndarray), optional
        Render: ``(times_s (n,), levels_db (2, n))``, the level at each ear over time.
    walls : ndarray, shape (n, 2), optional, m
        Corners ``(y, z)`` of the room's walls in the world frame, drawn as a closed line.
    title : str
    settings : VideoSettings
    activity : binsim_loop.audio.activity.Activity or tuple of them, optional
        When the source plays (its star is hollow while the head does not hear it); one per
        source for several.
    """

    def __init__(
        self,
        track,
        duration_s: float,
        source_world,
        record=None,
        levels=None,
        walls=None,
        title: str = "",
        settings: VideoSettings | None = None,
        activity=None,
    ):
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        self.settings = settings or VideoSettings()
        self.track = track
        self.duration_s = float(duration_s)
        self.sources = np.asarray(source_world, dtype=float).reshape(-1, 2)
        self.source = self.sources[0]
        self.several = np.ndim(source_world) == 2
        self.record = record
        self.activities = tuple(activity) if isinstance(activity, tuple) else (activity,)
        self.activities += (None,) * (len(self.sources) - len(self.activities))
        if all(a is None or a.always for a in self.activities):
            self.activities = (None,) * len(self.sources)
        self.activity = self.activities[0]
        dpi = 100
        w, h = self.settings.width, self.settings.height
        self.figure = Figure(figsize=(w / dpi, h / dpi), dpi=dpi)
        self.canvas = FigureCanvasAgg(self.figure)
        scale = h / 720  # fonts follow the picture's height
        self._font = 9 * scale
        self.figure.text(0.5, 0.975, title, ha="center", va="top", fontsize=13 * scale)
        # the world view: a square in pixels, so metres are equal on both axes
        side = 0.74 * h
        self.world_ax = self.figure.add_axes([80 * scale / w, 0.15, side / w, side / h])
        right = (80 * scale + side) / w + 0.08
        width = 0.975 - right
        self.top_ax = self.figure.add_axes([right, 0.58, width, 0.32])
        self.bottom_ax = self.figure.add_axes([right, 0.15, width, 0.32])
        self._animated = []  # drawn every frame (the head, its path, the cursors)
        self._per_step = []  # drawn once per step (the belief and its panels)
        self._step_artists = []  # the per-step artists made anew each step
        self._static = None  # the canvas without either
        self._background = None  # the static canvas with the step's artists
        self._step = None
        self.cursors = []  # the time cursors of the panels beside the world view
        self._setup_world(walls)
        if record is not None:
            self._setup_entropy()
            self._setup_likelihood()
        else:
            self._setup_azimuth()
            self._setup_levels(levels)
        for artist in self._animated + self._per_step:
            artist.set_animated(True)

    # -- set-up: static parts -------------------------------------------------------------------
    def _setup_world(self, walls) -> None:
        from matplotlib.lines import Line2D
        from matplotlib.patches import Circle, Polygon

        ax = self.world_ax
        f = self._font
        points = np.concatenate([self.track.poses[:, :2], self.sources])
        scene_lo, scene_hi = points.min(axis=0), points.max(axis=0)
        # the belief's 99 % boxes and the walls too, but no more than 1.5 m beyond the scene
        # (a wide first belief or a large hall's far walls would make the head a dot)
        extra = []
        if self.record is not None:
            rec = self.record
            reach = np.sqrt(CHI2_99 * np.diagonal(rec.cov_world, axis1=1, axis2=2))
            extra += [rec.estimate_world - reach, rec.estimate_world + reach]
        if walls is not None:
            extra.append(np.asarray(walls, dtype=float))
        lo, hi = scene_lo, scene_hi
        if extra:
            extra = np.concatenate(extra)
            lo = np.maximum(np.minimum(lo, extra.min(axis=0)), scene_lo - 1.5)
            hi = np.minimum(np.maximum(hi, extra.max(axis=0)), scene_hi + 1.5)
        centre, half = (lo + hi) / 2, max((hi - lo).max() / 2 + 0.35, 0.6)
        ax.set_xlim(centre[1] - half, centre[1] + half)
        ax.set_ylim(centre[0] - half, centre[0] + half)
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(True, alpha=0.3)
        ax.tick_params(labelsize=f)
        ax.set_xlabel("z (m): front of the head at t = 0", fontsize=f)
        ax.set_ylabel("y (m): left of the head at t = 0", fontsize=f)
        if walls is not None:
            w = np.asarray(walls, dtype=float)
            ax.plot(
                np.append(w[:, 1], w[0, 1]),
                np.append(w[:, 0], w[0, 0]),
                "-",
                color="0.2",
                lw=2.5,
                label="walls",
            )
        colours = source_colours(len(self.sources)) if self.several else ["k"]
        self.source_stars = [
            ax.plot(p[1], p[0], "*", color=c, mec="k", ms=14, label="source", zorder=4)[0]
            for p, c in zip(self.sources, colours, strict=True)
        ]
        self.source_star = self.source_stars[0]
        for star, a in zip(self.source_stars, self.activities, strict=True):
            if a is not None:  # filled while its sound reaches the head, else hollow
                self._animated.append(star)
        # the head: to scale, but never smaller than 1.6 % of the view
        self.head_radius = max(DEFAULT_HEAD_RADIUS_M, 0.016 * 2 * half)
        self.path_line = ax.plot([], [], "-", color="0.35", lw=1.2, label="head's path")[0]
        self.head = Circle((0, 0), self.head_radius, fc=HEAD_FACE, ec="none", zorder=6)
        self.nose = Polygon(np.zeros((3, 2)), closed=True, fc=HEAD_NOSE, ec="none", zorder=6)
        self.ears = [
            Line2D([], [], marker="o", ms=4.5, color=c, lw=0, zorder=7)
            for c in (LEFT_EAR, RIGHT_EAR)
        ]
        ax.add_patch(self.head)
        ax.add_patch(self.nose)
        for ear in self.ears:
            ax.add_line(ear)
        self.clock = ax.text(
            0.02,
            0.98,
            "",
            transform=ax.transAxes,
            va="top",
            ha="left",
            fontsize=f * 1.15,
            family="monospace",
            bbox={"fc": "white", "ec": "0.7", "alpha": 0.85},
        )
        self._animated += [self.path_line, self.head, self.nose, *self.ears, self.clock]
        handles = [
            Line2D([], [], marker="*", color="k", ms=10, lw=0),
            Line2D([], [], marker="o", color=HEAD_FACE, ms=9, lw=0),
            Line2D([], [], marker="o", color=LEFT_EAR, ms=5, lw=0),
            Line2D([], [], marker="o", color=RIGHT_EAR, ms=5, lw=0),
            Line2D([], [], color="0.35", lw=1.2),
        ]
        labels = ["source", "head (nose: front)", "left ear", "right ear", "path so far"]
        if any(a is not None for a in self.activities):
            handles[0] = Line2D([], [], marker="*", color="k", mfc="none", ms=10, lw=0)
            labels[0] = "source (hollow: silent)"
        if self.several:
            paused = any(a is not None for a in self.activities)
            labels[0] = "sources" + (" (hollow: silent)" if paused else "")
        if walls is not None:
            handles.append(Line2D([], [], color="0.2", lw=2.5))
            labels.append("walls")
        if self.record is not None:
            from binsim_loop.plotting.run import ellipse_handle

            if getattr(self.record, "sources", None) is not None:
                handles += [
                    ellipse_handle(ec="0.3", lw=2.2),
                    Line2D([], [], marker="+", color="0.3", ms=9, mew=2, lw=0),
                ]
                labels += ["believed source (99 %)", "its estimate (its source's colour)"]
            else:
                handles += [
                    ellipse_handle(ec="C0", lw=2.2),
                    Line2D([], [], marker="+", color="C0", ms=9, mew=2, lw=0),
                    ellipse_handle(ec="C0", lw=0.8),
                ]
                labels += ["belief (99 %): planner's Gaussian", "its mean", "its components"]
        from binsim_loop.plotting.run import LEGEND_HANDLERS

        ax.legend(
            handles,
            labels,
            loc="upper center",
            bbox_to_anchor=(0.5, -0.085),
            ncols=4,
            fontsize=f * 0.9,
            handler_map=LEGEND_HANDLERS,
            frameon=False,
            columnspacing=1.2,
        )

    def _setup_entropy(self) -> None:
        ax, rec, f = self.top_ax, self.record, self._font
        values = np.concatenate([rec.entropy, rec.mixture_entropy])
        values = values[np.isfinite(values)]
        lo, hi = values.min(), values.max()
        pad = 0.08 * max(hi - lo, 0.1)
        ax.set_xlim(-0.02 * self.duration_s, self.duration_s)
        ax.set_ylim(lo - pad, hi + pad)
        ax.grid(True, alpha=0.3)
        ax.tick_params(labelsize=f)
        ax.set_xlabel("time (s)", fontsize=f)
        ax.set_ylabel("entropy (nats)", fontsize=f)
        self.entropy_title = ax.text(
            0.5, 1.025, "", transform=ax.transAxes, ha="center", va="bottom", fontsize=f * 1.15
        )
        self._per_step.append(self.entropy_title)
        self.entropy_line = ax.plot(
            [], [], "o-", color="C0", ms=3, lw=1.6, label="planner's Gaussian"
        )[0]
        self._per_step.append(self.entropy_line)
        self.unheard_marks = ax.plot(
            [], [], "o", mfc="white", mec="C3", mew=1.4, ms=6, lw=0,
            label="heard nothing: belief only predicted",
        )[0]  # fmt: skip
        self._per_step.append(self.unheard_marks)
        self.track_lines = {}
        if getattr(rec, "sources", None) is not None:  # every believed source, its colour
            colours = track_colours(rec.sources, -1)
            for label in rec.sources.labels:
                self.track_lines[label] = ax.plot([], [], "-", color=colours[label], lw=1)[0]
                self._per_step.append(self.track_lines[label])
            finite = rec.sources.entropy[np.isfinite(rec.sources.entropy)]
            if finite.size:
                lo, hi = min(lo, finite.min()), max(hi, finite.max())
                ax.set_ylim(lo - pad, hi + pad)
        self.mixture_line = None
        if np.any(rec.components > 1) and not self.track_lines:
            self.mixture_line = ax.plot(
                [], [], "--", color="C0", lw=1, label="whole mixture (moment-matched)"
            )[0]
            self._per_step.append(self.mixture_line)
        ax.legend(loc="upper right", fontsize=f * 0.85)
        self.cursors.append(ax.axvline(0, color="0.5", lw=1))
        self._animated.append(self.cursors[-1])

    def _setup_likelihood(self) -> None:
        ax, f = self.bottom_ax, self._font
        ax.set_xlim(-180, 180)
        ax.set_ylim(0, 1.12)
        ax.set_xticks(np.arange(-180, 181, 45))
        ax.grid(True, alpha=0.3)
        ax.tick_params(labelsize=f)
        ax.set_xlabel("azimuth θ in the head frame (deg), > 0: right", fontsize=f)
        ax.set_ylabel("pseudo-likelihood / max", fontsize=f)
        self.likelihood_title = ax.text(
            0.5, 1.025, "", transform=ax.transAxes, ha="center", va="bottom", fontsize=f * 1.15
        )
        self.likelihood_line = ax.plot([], [], "-", color="C1", lw=1.5, label="pseudo-likelihood")[
            0
        ]
        self.truth_line = ax.axvline(0, color="k", lw=1.2, label="true azimuth")
        self.mirror_line = ax.axvline(0, color="k", lw=1, ls=":", label="its mirror π - θ")
        self.more_truths = []  # the other sources' azimuths, in their colours
        if self.several:
            colours = source_colours(len(self.sources))
            self.truth_line.set_color(colours[0])
            self.mirror_line.set_color(colours[0])
            for c in colours[1:]:
                self.more_truths.append(
                    (ax.axvline(0, color=c, lw=1.2), ax.axvline(0, color=c, lw=1, ls=":"))
                )
            self._per_step += [line for pair in self.more_truths for line in pair]
        self.component_marks = ax.scatter(
            [],
            [],
            marker="v",
            color="C0",
            s=[],
            zorder=5,
            label="azimuths of the belief's components",
        )
        self._per_step += [
            self.likelihood_title,
            self.likelihood_line,
            self.truth_line,
            self.mirror_line,
            self.component_marks,
        ]
        from matplotlib.lines import Line2D

        handles = [
            self.likelihood_line,
            self.truth_line,
            self.mirror_line,
            Line2D([], [], marker="v", color="C0", ms=7, lw=0),
        ]
        ax.legend(
            handles,
            [h.get_label() for h in handles[:3]] + [self.component_marks.get_label()],
            loc="upper center",
            bbox_to_anchor=(0.5, -0.2),
            ncols=2,
            fontsize=f * 0.9,
            frameon=False,
        )

    def _setup_azimuth(self) -> None:
        ax, f = self.top_ax, self._font
        t = np.linspace(0, self.duration_s, max(int(self.duration_s * 50), 2))
        head = world_to_head(self.source, self.track.at(t))
        self._azimuth_t = t
        self._azimuth_deg = np.rad2deg(azimuth(head[:, 0], head[:, 1]))
        ax.plot(*_wrapped(t, self._azimuth_deg), color="C0", lw=1.5)
        ax.set_xlim(0, self.duration_s)
        ax.set_ylim(-180, 180)
        ax.set_yticks(np.arange(-180, 181, 90))
        ax.grid(True, alpha=0.3)
        ax.tick_params(labelsize=f)
        ax.set_xlabel("time (s)", fontsize=f)
        ax.set_ylabel("θ (deg), > 0: right", fontsize=f)
        ax.set_title("the source's azimuth seen from the head", fontsize=f * 1.15)
        self.azimuth_dot = ax.plot([], [], "o", color="C0", ms=6)[0]
        self.cursors.append(ax.axvline(0, color="0.5", lw=1))
        self._animated += [self.azimuth_dot, self.cursors[-1]]

    def _setup_levels(self, levels) -> None:
        ax, f = self.bottom_ax, self._font
        ax.set_xlim(0, self.duration_s)
        ax.grid(True, alpha=0.3)
        ax.tick_params(labelsize=f)
        ax.set_xlabel("time (s)", fontsize=f)
        ax.set_ylabel("level (dB re full scale)", fontsize=f)
        ax.set_title("level at each ear (0.1 s windows)", fontsize=f * 1.15)
        if levels is not None:
            t, db = levels
            ax.plot(t, db[0], color=LEFT_EAR, lw=1.2, label="left ear")
            ax.plot(t, db[1], color=RIGHT_EAR, lw=1.2, label="right ear")
            finite = db[np.isfinite(db)]
            if finite.size:
                ax.set_ylim(finite.min() - 3, finite.max() + 3)
            ax.legend(loc="lower right", fontsize=f * 0.85)
        self.cursors.append(ax.axvline(0, color="0.5", lw=1))
        self._animated.append(self.cursors[-1])

    # -- per step: the belief -------------------------------------------------------------------
    def step_at(self, t_s: float) -> int:
        """The latest control step at ``t_s`` (-1 before the first belief; 0 for a render)."""
        if self.record is None:
            return 0
        return int(np.searchsorted(self.record.t_s, t_s + 1e-9, side="right")) - 1

    def _draw_step(self, k: int) -> None:
        """Set the belief of step k in the step-level artists (k = -1: none yet)."""
        from matplotlib.collections import EllipseCollection
        from matplotlib.colors import to_rgba

        rec, ax = self.record, self.world_ax
        for artist in self._step_artists:
            artist.remove()
        self._step_artists = []
        self.entropy_title.set_text(
            "entropy of the belief so far" + (f" (step k = {k})" if k >= 0 else "")
        )
        if k < 0:
            self.entropy_line.set_data([], [])
            self.likelihood_line.set_data([], [])
            self.likelihood_title.set_text("no measurement yet")
            self.truth_line.set_visible(False)
            self.mirror_line.set_visible(False)
            return
        if getattr(rec, "sources", None) is not None:
            self._draw_tracks(k)
        elif rec.mixtures is not None:
            m = rec.mixtures[k]
            shapes = [
                _ellipse_params(mean, cov) for mean, cov in zip(m["means"], m["covs"], strict=True)
            ]
            weights = np.asarray(m["weights"], dtype=float)
            alpha = 0.25 + 0.75 * weights / max(weights.max(), 1e-12)
            colours = [to_rgba("C0", a) for a in alpha]
            components = EllipseCollection(
                [s[1] for s in shapes],
                [s[2] for s in shapes],
                [s[3] for s in shapes],
                units="xy",
                offsets=[s[0] for s in shapes],
                offset_transform=ax.transData,
                facecolors="none",
                edgecolors=colours,
                linewidths=0.8,
                zorder=3,
            )
            self._step_artists.append(ax.add_collection(components, autolim=False))
        if getattr(rec, "sources", None) is None:
            handoff = world_axes_ellipse(
                rec.estimate_world[k], rec.cov_world[k], ec="C0", lw=2.2, zorder=3
            )
            self._step_artists.append(ax.add_patch(handoff))
            estimate = rec.estimate_world[k]
            self._step_artists.append(
                ax.plot(estimate[1], estimate[0], "+", color="C0", ms=10, mew=2, zorder=3)[0]
            )
        for artist in self._step_artists:
            artist.set_animated(True)
        self.entropy_line.set_data(rec.t_s[: k + 1], rec.entropy[: k + 1])
        for j, label in enumerate(self.track_lines):
            self.track_lines[label].set_data(rec.t_s[: k + 1], rec.sources.entropy[: k + 1, j])
        unheard = np.flatnonzero(_heard_nothing(rec)[: k + 1])
        self.unheard_marks.set_data(rec.t_s[unheard], rec.entropy[unheard])
        if self.mixture_line is not None:
            self.mixture_line.set_data(rec.t_s[: k + 1], rec.mixture_entropy[: k + 1])
        self._draw_likelihood(k)

    def _draw_likelihood(self, k: int) -> None:
        rec = self.record
        row = None if rec.likelihood is None else rec.likelihood[k]
        if _heard_nothing(rec)[k]:
            self.likelihood_line.set_data([], [])
            self.likelihood_title.set_text(
                f"the listen that ended at t = {rec.t_s[k]:.2f} s heard nothing "
                f"({100 * rec.heard_share[k]:.0f} % of its frames): no update"
            )
        elif row is None or not np.all(np.isfinite(row)) or rec.likelihood_grid is None:
            self.likelihood_line.set_data([], [])
            self.likelihood_title.set_text(f"step {k}: no measurement yet")
        else:
            grid = np.rad2deg(rec.likelihood_grid)
            self.likelihood_line.set_data(grid, row / max(row.max(), 1e-300))
            self.likelihood_title.set_text(
                f"pseudo-likelihood of the listen that ended at t = {rec.t_s[k]:.2f} s"
            )
        theta = rec.true_azimuth[k]
        for line, angle in ((self.truth_line, theta), (self.mirror_line, np.pi - theta)):
            line.set_xdata([np.rad2deg(np.angle(np.exp(1j * angle)))] * 2)
            line.set_visible(True)
        for (line, mirror), position in zip(self.more_truths, self.sources[1:], strict=True):
            head = world_to_head(position, rec.pose[k])
            angle = azimuth(head[0], head[1])
            line.set_xdata([np.rad2deg(angle)] * 2)
            mirror.set_xdata([np.rad2deg(np.angle(np.exp(1j * (np.pi - angle))))] * 2)
        if getattr(rec, "sources", None) is not None:
            self._track_marks(k)
        elif rec.mixtures is not None:
            m = rec.mixtures[k]
            head = world_to_head(np.asarray(m["means"]), rec.pose[k])
            theta_c = np.rad2deg(azimuth(head[:, 0], head[:, 1]))
            w = np.asarray(m["weights"], dtype=float)
            self.component_marks.set_offsets(np.column_stack([theta_c, np.full(len(w), 1.06)]))
            self.component_marks.set_sizes(15 + 85 * w / max(w.max(), 1e-12))

    def _draw_tracks(self, k: int) -> None:
        """Every believed source at step k: its 99 % ellipse and estimate, in its colour."""
        ax, sources = self.world_ax, self.record.sources
        colours = track_colours(sources, k)
        for j, label in enumerate(sources.labels):
            mean, cov = sources.estimate_world[k, j], sources.cov_world[k, j]
            if not np.all(np.isfinite(mean)):
                continue
            c, lw = colours[label], 2.2 if sources.believed[k, j] else 1.0
            self._step_artists.append(ax.add_patch(world_axes_ellipse(mean, cov, ec=c, lw=lw)))
            self._step_artists.append(ax.plot(mean[1], mean[0], "+", color=c, ms=10, mew=2)[0])

    def _track_marks(self, k: int) -> None:
        """The believed sources' azimuths above the pseudo-likelihood, in their colours."""
        rec, sources = self.record, self.record.sources
        alive = np.flatnonzero(np.isfinite(sources.existence[k]))
        colours = track_colours(sources, k)
        head = world_to_head(sources.estimate_world[k, alive], rec.pose[k]).reshape(-1, 2)
        theta = np.rad2deg(azimuth(head[:, 0], head[:, 1]))
        self.component_marks.set_offsets(np.column_stack([theta, np.full(len(alive), 1.06)]))
        self.component_marks.set_sizes(np.full(len(alive), 60.0))
        self.component_marks.set_color([colours[sources.labels[j]] for j in alive])

    def _source_heard(self, t_s: float, head_yz: np.ndarray, i: int = 0) -> bool:
        """Whether source i's sound reaches the head at ``t_s`` (about its delay r/c)."""
        r = float(np.hypot(*(self.sources[i] - head_yz)))
        return bool(self.activities[i].plays(t_s - r / DEFAULT_SOUND_SPEED)[0])

    # -- per frame: the head --------------------------------------------------------------------
    def _draw_head(self, t_s: float) -> None:
        pose = self.track.at([t_s])[0]
        y, z, heading = pose
        times = self.track.times_s
        past = self.track.poses[times < t_s]
        path = np.vstack([past[:, :2], pose[None, :2]])
        self.path_line.set_data(path[:, 1], path[:, 0])
        r = self.head_radius
        front = np.array([-np.sin(heading), np.cos(heading)])  # (y, z) of the head's front
        left = np.array([np.cos(heading), np.sin(heading)])  # (y, z) of its left ear
        centre = np.array([y, z])
        self.head.set_center((z, y))
        tip, base = centre + 1.6 * r * front, centre + 0.9 * r * front  # base at the rim
        nose = np.array([tip, base + 0.5 * r * left, base - 0.5 * r * left])
        self.nose.set_xy(nose[:, ::-1])
        for ear, side in zip(self.ears, (1.0, -1.0), strict=True):
            p = centre + side * r * left
            ear.set_data([p[1]], [p[0]])
        moving = self._moving(t_s)
        if self.record is not None:
            what = "moving" if moving else "listening"
        else:
            what = "moving" if moving else "still"
        self.clock.set_text(f"t = {t_s:5.2f} s  {what}")
        silent = []
        for i, (star, a) in enumerate(zip(self.source_stars, self.activities, strict=True)):
            if a is None:
                continue
            heard = self._source_heard(t_s, centre, i)
            star.set_markerfacecolor(star.get_color() if heard else "none")
            if not heard:
                silent.append(i)
        if silent and not self.several:
            self.clock.set_text(f"t = {t_s:5.2f} s  {what}, source silent")
        elif silent:
            self.clock.set_text(f"t = {t_s:5.2f} s  {what}, {len(silent)} silent")
        for cursor in self.cursors:
            cursor.set_xdata([t_s, t_s])
        if self.record is None:
            i = min(int(np.searchsorted(self._azimuth_t, t_s)), len(self._azimuth_t) - 1)
            self.azimuth_dot.set_data([t_s], [self._azimuth_deg[i]])

    def _moving(self, t_s: float) -> bool:
        """Whether the head moves at ``t_s`` (its keyframes on both sides differ)."""
        times = self.track.times_s
        j = int(np.searchsorted(times, t_s, side="right"))
        if j == 0 or j >= len(times):
            return False
        return not np.allclose(self.track.poses[j - 1], self.track.poses[j])

    # -- public -------------------------------------------------------------------------------
    def draw(self, t_s: float) -> np.ndarray:
        """The picture at time ``t_s``.

        Parameters
        ----------
        t_s : float, s

        Returns
        -------
        ndarray, shape (height, width, 4), uint8
            RGBA; a view of the canvas, valid until the next call.
        """
        k = self.step_at(t_s)
        if self._static is None:
            self.canvas.draw()  # once: everything but the per-step and per-frame artists
            self._static = self.canvas.copy_from_bbox(self.figure.bbox)
        if self._background is None or k != self._step:
            self.canvas.restore_region(self._static)
            if self.record is not None:
                self._draw_step(k)
                for artist in self._step_artists + self._per_step:
                    if artist.get_visible():
                        artist.axes.draw_artist(artist)
            self._step = k
            self._background = self.canvas.copy_from_bbox(self.figure.bbox)
        self.canvas.restore_region(self._background)
        self._draw_head(t_s)
        for artist in self._animated:
            artist.axes.draw_artist(artist)
        return np.asarray(self.canvas.buffer_rgba())

    def world_to_pixel(self, points) -> np.ndarray:
        """Pixel positions of world points in the picture.

        Parameters
        ----------
        points : array_like, shape (n, 2), m
            ``(y, z)`` in the world frame.

        Returns
        -------
        ndarray, shape (n, 2)
            ``(column, row)``, from the top-left corner of the picture (pixel centres at
            integers).
        """
        points = np.atleast_2d(np.asarray(points, dtype=float))
        display = self.world_ax.transData.transform(points[:, ::-1])
        return np.column_stack([display[:, 0] - 0.5, self.settings.height - display[:, 1] - 0.5])


def ear_levels(ears: np.ndarray, fs: float, window_s: float = 0.05):
    """Level of each ear in consecutive windows, dB re full scale (for a render's video).

    Parameters
    ----------
    ears : ndarray, shape (2, n)
        As written to the WAV (scaled).
    fs : float, Hz
    window_s : float, s

    Returns
    -------
    times_s : ndarray, shape (m,), s
        Window centres.
    levels_db : ndarray, shape (2, m), dB
        ``20 log10(rms)``; a silent window is -inf.
    """
    n = max(int(round(window_s * fs)), 1)
    m = ears.shape[1] // n
    blocks = np.asarray(ears[:, : m * n], dtype=float).reshape(2, m, n)
    rms = np.sqrt(np.mean(blocks**2, axis=-1))
    with np.errstate(divide="ignore"):
        return (np.arange(m) + 0.5) * n / fs, 20 * np.log10(rms)


def room_walls(room_cfg) -> np.ndarray | None:
    """The corners of a scenario's room in the world frame, for `write_video`'s ``walls``.

    Parameters
    ----------
    room_cfg : binsim_loop.audio.room.Shoebox or None

    Returns
    -------
    ndarray, shape (4, 2), m, or None
        ``(y, z)`` in F_0, in order around the floor plan; None in free field.
    """
    if room_cfg is None:
        return None
    from binsim_loop.audio.room import room_to_world

    length, width, _ = room_cfg.dimensions_m
    corners = np.array([[0.0, 0.0], [length, 0.0], [length, width], [0.0, width]])
    return room_to_world(corners, room_cfg)
