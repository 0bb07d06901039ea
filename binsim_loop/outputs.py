"""Writing results: files that follow the umask, folders replaced as a set, one command each.

**Files.** Every output file is written under a unique temporary name in its own folder
(`replacing`), given the mode the process's umask asks for (0644 under umask 022, 0600 under
077; a temporary file is created 0600), then renamed into place; if the writing fails, the
temporary file is removed and the old file, if any, is left as it was.

**Folders** (`results_folder`). A command's ``--out`` folder is written as a set:

- the command holds ``DIR/.lock`` (an advisory ``flock``) from before it writes anything until
  it ends, and removes the file as it lets go; a second command into the folder refuses in one
  line and touches nothing;
- ``DIR/.binsim-loop.json`` (`MARKER`) remembers which command wrote the folder and which files
  are its outputs; another kind of command refuses the folder in one line naming that command,
  before it writes anything (`OUTPUTS` lists what each command writes);
- the new outputs are written aside, in a hidden staging folder inside ``DIR``, and moved into
  place only when all of them are complete, with Ctrl-C held off for the few renames: an
  interrupted or failed command leaves the earlier results whole and unchanged, and the
  outputs of the earlier command that this one does not rewrite are removed in the same step;
- a batch's saved runs (``DIR/runs/``) are written in place as they finish, so that the same
  command resumes; they are the batch's store, not part of the set that is swapped;
- a folder the command created is removed again if it fails before saving anything.

Files that binsim-loop did not write are never touched.
"""

from __future__ import annotations

import contextlib
import datetime
import errno
import json
import os
import shutil
import signal
import tempfile
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from binsim_loop._version import __version__
from binsim_loop.errors import Interrupted, UserError, one_line

__all__ = [
    "MARKER",
    "OUTPUTS",
    "ResultsFolder",
    "file_mode",
    "pose_track_json",
    "render_truth",
    "replacing",
    "results_folder",
    "signals_held",
    "write_csv_atomic",
    "write_json_atomic",
    "write_text_atomic",
]

#: Every file (and, for the batches, the ``runs`` folder) each command writes into its --out.
OUTPUTS: dict[str, tuple[str, ...]] = {
    "render": ("binaural.wav", "render.json", "run.mp4"),
    "run": (
        "steps.csv",
        "summary.json",
        "trajectory.png",
        "entropy.png",
        "binaural.wav",
        "render.json",
        "run.mp4",
    ),
    "cues": ("cues.csv", "itd.png", "likelihood.png"),
    "montecarlo": ("runs", "runs.csv", "entropy_per_step.csv", "summary.json", "montecarlo.png"),
    "compare": ("runs", "comparison.csv", "comparison.md", "comparison.png", "compare.json"),
    "sweep": ("runs", "sweep.csv", "sweep.md", "sweep.png", "sweep.json"),
    "figures": (
        "runs",
        "fig2a_trajectories.png",
        "fig2a_trajectories.csv",
        "fig2b_entropy.png",
        "fig2b_entropy.csv",
        "fig3_entropy_boxplots.png",
        "fig3_entropy_runs.csv",
        "fig3_entropy_stats.csv",
        "fig3_paired_differences.csv",
        "fig3_predictions.png",
        "fig3_predictions.csv",
        "figures.json",
    ),
}
#: The folder's record of the command that wrote it (JSON: command, outputs, version, time).
MARKER = ".binsim-loop.json"
LOCK = ".lock"
#: Prefix of the staging folders inside --out (one per command while it writes).
STAGING_PREFIX = ".binsim-loop-new."
#: A batch's store of saved runs (written in place, never swapped).
RUNS = "runs"
#: What a command leaves in a folder besides its outputs.
BOOKKEEPING = (MARKER, LOCK, ".write-test")
#: Signals held off while a set of outputs is moved into place.
_HELD_SIGNALS = tuple(
    getattr(signal, name) for name in ("SIGINT", "SIGTERM", "SIGHUP") if hasattr(signal, name)
)


# --------------------------------------------------------------------------- file modes
def _umask() -> int:
    """The process's file-creation mask.

    Read from ``/proc/self/status`` where there is one (setting the mask to read it, the only
    portable way, races with threads that create files); else set and set back.
    """
    try:
        with open("/proc/self/status", encoding="ascii") as status:
            for line in status:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError, IndexError):
        pass
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def file_mode() -> int:
    """The mode a new file gets from ``open()`` under the current umask (0o666 & ~umask)."""
    return 0o666 & ~_umask()


@contextmanager
def replacing(path: str | Path) -> Iterator[Path]:
    """A unique temporary path beside ``path``, renamed to ``path`` when the block succeeds.

    Parameters
    ----------
    path : str or Path
        The file to (re)place.

    Yields
    ------
    Path
        ``.NAME.XXXXXXXX.tmp`` in the same folder (unique, so two processes writing the same
        file never share a temporary file), already given the umask's mode (`file_mode`:
        ``mkstemp`` creates it 0600); the caller writes it. If the block raises, the temporary
        file is removed and ``path`` is untouched.
    """
    path = Path(path)
    fd, name = tempfile.mkstemp(
        prefix=f".{path.stem}.", suffix=f".tmp{path.suffix}", dir=path.parent
    )
    tmp = Path(name)
    try:
        mode = file_mode()
        os.fchmod(fd, mode)
        os.close(fd)
        fd = -1
        yield tmp
        os.chmod(tmp, mode)  # in case the writer replaced the file rather than writing it
        os.replace(tmp, path)
    finally:
        if fd >= 0:
            os.close(fd)
        if tmp.exists():
            tmp.unlink()


# --------------------------------------------------------------------------- folders
def _what_wrote(folder: Path) -> tuple[str | None, list[str], dict | None]:
    """The command that wrote ``folder`` and its outputs there: ``(command, outputs, marker)``.

    From the marker; for a folder without one (written by binsim-loop 0.2 or by hand), the
    command is None and the outputs are binsim-loop's file names found in it.
    """
    try:
        marker = json.loads((folder / MARKER).read_text(encoding="utf-8"))
        command = marker.get("command") if isinstance(marker, dict) else None
        outputs = marker.get("outputs", []) if isinstance(marker, dict) else []
        if command in OUTPUTS and isinstance(outputs, list):
            return command, [str(n) for n in outputs if str(n) in OUTPUTS[command]], marker
    except (OSError, ValueError):
        pass
    known = {name for names in OUTPUTS.values() for name in names}
    try:
        present = sorted(name for name in os.listdir(folder) if name in known)
    except OSError:
        present = []
    return None, present, None


def _refusal(folder: Path, command: str) -> str | None:
    """Why ``command`` may not write into ``folder`` (another command's results), or None."""
    if not folder.is_dir():
        return None
    for name in OUTPUTS[command]:  # what is in the way is refused before any work
        where = folder / name
        if name == RUNS and os.path.lexists(where) and not where.is_dir():
            return (
                f"--out {_shown(folder)}: {name} is a file where the batch keeps its saved runs; "
                "move it away or choose another folder"
            )
        if name != RUNS and where.is_dir():
            return (
                f"--out {_shown(folder)}: {name} is a folder where binsim-loop {command} writes "
                "a file; move it away or choose another folder"
            )
    other, outputs, _ = _what_wrote(folder)
    mine = set(OUTPUTS[command])
    if other is not None and other != command:
        return (
            f"--out {_shown(folder)}: holds the results of 'binsim-loop {other}'; "
            f"'binsim-loop {command}' writes other files and would mix the two sets: choose "
            "another folder (or delete this one)"
        )
    if other is None:
        foreign = [name for name in outputs if name not in mine]
        if foreign:
            return (
                f"--out {_shown(folder)}: holds {foreign[0]}, an output of another binsim-loop "
                f"command; 'binsim-loop {command}' would mix the two sets: choose another "
                "folder (or delete this one)"
            )
    return None


def _shown(path: Path) -> str:
    text = one_line(path)
    return text if len(text) <= 200 else text[:100] + "..." + text[-60:]


def _make_folder(folder: Path) -> list[Path]:
    """Create ``folder`` and its missing parents; return those this process created."""
    missing = []
    probe = folder.absolute()
    while not os.path.lexists(probe):
        missing.append(probe)
        probe = probe.parent
    created = []
    for path in reversed(missing):
        try:
            path.mkdir()
            created.append(path)
        except FileExistsError:
            if not path.is_dir():
                raise
    return created


class _Lock:
    """``folder/.lock`` held with ``flock``; the file is removed by its holder on release.

    A process that opened the file just before its holder removed it may lock the removed
    file: after locking, the path is checked to still be the file locked (else it tries
    again), so two commands never both hold a folder.
    """

    def __init__(self, folder: Path):
        import fcntl

        self.path = folder / LOCK
        for _ in range(50):
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o666)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                holder = os.read(fd, 100).decode("ascii", "replace").strip() or "another process"
                os.close(fd)
                raise UserError(
                    f"--out {_shown(folder)}: another binsim-loop command ({holder}) is writing "
                    "into this folder; wait for it to finish or choose another folder"
                ) from None
            try:
                same = os.path.samestat(os.stat(self.path), os.fstat(fd))
            except FileNotFoundError:
                same = False
            if same:
                break
            os.close(fd)  # the holder removed it as we opened it: try the new one
        else:  # pragma: no cover - fifty commands racing
            raise UserError(f"--out {_shown(folder)}: cannot lock the folder; try again")
        self.fd = fd
        os.ftruncate(fd, 0)
        os.write(fd, f"pid {os.getpid()}".encode("ascii"))

    def release(self) -> None:
        """Remove the lock file, then let go of it (in that order: see the class)."""
        with contextlib.suppress(OSError):
            os.unlink(self.path)
        os.close(self.fd)


@contextmanager
def signals_held() -> Iterator[None]:
    """Hold Ctrl-C (and SIGTERM, SIGHUP) off for the block; deliver them when it ends."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    pending: list[int] = []
    handlers = {s: signal.getsignal(s) for s in _HELD_SIGNALS}
    for s in handlers:
        signal.signal(s, lambda signum, frame: pending.append(signum))
    try:
        yield
    finally:
        for s, handler in handlers.items():
            signal.signal(s, handler if handler is not None else signal.SIG_DFL)
        for s in dict.fromkeys(pending):
            signal.raise_signal(s)


class ResultsFolder:
    """A command's ``--out`` folder while it writes (see `results_folder`).

    ``folder / "steps.csv"`` is where the command writes that output now: in the staging
    folder, moved into ``folder.path`` when the command completes.

    Attributes
    ----------
    path : Path
        The ``--out`` folder.
    command : str
    staging : Path
    """

    def __init__(self, path: Path, command: str, staging: Path):
        self.path = path
        self.command = command
        self.staging = staging

    def __truediv__(self, name: str) -> Path:
        if name not in OUTPUTS[self.command] or name == RUNS:
            raise ValueError(f"{name} is not an output of binsim-loop {self.command}")
        return self.staging / name

    def __str__(self) -> str:
        return str(self.path)

    def _commit(self) -> None:
        """Move the staged outputs into place and remove the earlier ones not rewritten."""
        _, previous, _ = _what_wrote(self.path)
        written = sorted(os.listdir(self.staging))
        marker = {
            "command": self.command,
            "outputs": ([RUNS] if RUNS in OUTPUTS[self.command] else []) + written,
            "complete": True,
            "version": __version__,
            "written": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        }
        write_json_atomic(self.staging / MARKER, marker)
        for name in written:
            os.replace(self.staging / name, self.path / name)
        for name in set(previous) - set(written) - {RUNS}:
            target = self.path / name
            if target.is_file() or target.is_symlink():
                target.unlink()
        os.replace(self.staging / MARKER, self.path / MARKER)  # last: the set is whole
        os.rmdir(self.staging)


def _mark_batch(path: Path, command: str) -> None:
    """A batch folder is marked as its command's when it starts saving runs there."""
    _, outputs, marker = _what_wrote(path)
    if marker is None:
        write_json_atomic(
            path / MARKER,
            {"command": command, "outputs": outputs, "version": __version__, "complete": False},
        )


def _remove_if_empty(created: list[Path]) -> None:
    """Remove the folders this command created if they hold nothing but its bookkeeping."""
    if not created:
        return
    top = created[0]
    try:
        tree = list(os.walk(top, topdown=False))
        if any(set(files) - set(BOOKKEEPING) for _, _, files in tree):
            return
        for root, dirs, files in tree:
            for name in files:
                os.unlink(os.path.join(root, name))
            for name in dirs:
                os.rmdir(os.path.join(root, name))
        os.rmdir(top)
    except OSError:
        pass


def _cannot_write(folder: Path, error: OSError) -> UserError:
    if error.errno in (errno.ENOSPC, errno.EDQUOT):
        why = "the disk is full" if error.errno == errno.ENOSPC else "disk quota exceeded"
        return UserError(f"--out {_shown(folder)}: cannot write into the folder ({why})")
    return UserError(
        f"--out {_shown(folder)}: cannot write into the folder ({error.strerror or error})"
    )


@contextmanager
def results_folder(out: str | Path, command: str) -> Iterator[ResultsFolder]:
    """Hold ``out`` for ``command``; its outputs, written to ``folder / NAME``, land as a set.

    Parameters
    ----------
    out : str or Path
        The ``--out`` folder (created with its parents if missing).
    command : str
        A key of `OUTPUTS`.

    Yields
    ------
    ResultsFolder

    Raises
    ------
    UserError
        One line, before anything is written: ``out`` is a file, cannot be created or written,
        is held by another command, or holds the results of another kind of command.
    Interrupted
        On Ctrl-C, saying what the folder holds (the earlier results, unchanged).
    """
    path = Path(out)
    if os.path.lexists(path) and not path.is_dir():
        raise UserError(
            f"--out {_shown(path)}: a file, not a folder; name a folder (it is created)"
        )
    refusal = _refusal(path, command)  # read only: a refused command touches nothing
    if refusal:
        raise UserError(refusal)
    try:
        created = _make_folder(path)
    except OSError as error:
        in_the_way = next((p for p in path.parents if os.path.lexists(p) and not p.is_dir()), None)
        if in_the_way is not None:
            raise UserError(
                f"--out {_shown(path)}: {_shown(in_the_way)} is a file, not a folder"
            ) from None
        raise UserError(
            f"--out {_shown(path)}: cannot create the folder ({error.strerror or error})"
        ) from None
    try:
        lock = _Lock(path)  # a folder held by another command is refused here, untouched
    except OSError as error:
        _remove_if_empty(created)
        raise _cannot_write(path, error) from None
    staging, done = None, False
    try:
        refusal = _refusal(path, command)  # again, now that no other command can write
        if refusal:
            raise UserError(refusal)
        earlier = _complete_results(path)
        try:
            for stale in path.glob(STAGING_PREFIX + "*"):  # of a killed command
                shutil.rmtree(stale, ignore_errors=True)
            staging = Path(tempfile.mkdtemp(prefix=STAGING_PREFIX, dir=path))
            if RUNS in OUTPUTS[command]:
                _mark_batch(path, command)
        except OSError as error:
            raise _cannot_write(path, error) from None
        folder = ResultsFolder(path, command, staging)
        try:
            yield folder
        except (KeyboardInterrupt, Interrupted) as stop:
            said = str(stop) if isinstance(stop, Interrupted) else "interrupted"
            raise Interrupted(f"{said}; {_kept(path, command, earlier, created)}") from None
        try:
            with signals_held():
                folder._commit()
                done = True
        except KeyboardInterrupt:
            if not done:
                raise
            raise Interrupted(
                f"interrupted once the outputs were complete: {_shown(path)} holds this "
                "command's results, whole"
            ) from None
    finally:
        with signals_held():
            if not done:
                if staging is not None:
                    shutil.rmtree(staging, ignore_errors=True)
                _remove_if_empty(created)
            lock.release()


def _complete_results(path: Path) -> str | None:
    """Whose complete results ``path`` holds, for a message (None: no results yet)."""
    command, outputs, marker = _what_wrote(path)
    if not [name for name in outputs if name != RUNS]:
        return None
    if marker is None:
        return "an earlier binsim-loop command"
    return f"'binsim-loop {command}'" if marker.get("complete", True) else None


def _kept(path: Path, command: str, earlier: str | None, created: list[Path]) -> str:
    """What an interrupted command leaves in its folder, for the message."""
    batch = RUNS in OUTPUTS[command]
    if earlier is not None:
        what = "the other results" if batch else "the results"
        return f"{what} in {_shown(path)} are the earlier ones of {earlier}, unchanged"
    if created and not batch:
        return f"nothing was written ({_shown(path)} is removed)"
    return f"nothing {'else ' if batch else ''}was written in {_shown(path)}"


def write_text_atomic(path: str | Path, text: str) -> None:
    """Write text under a temporary name, then rename it into place."""
    with replacing(path) as tmp:
        tmp.write_text(text, encoding="utf-8")


def _default(value):
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f"cannot write {type(value).__name__} as JSON")


def write_json_atomic(path: str | Path, data: dict) -> None:
    """Write a JSON document atomically (numpy values converted)."""
    write_text_atomic(path, json.dumps(data, indent=2, default=_default) + "\n")


def pose_track_json(track) -> dict:
    """Head keyframes as ``{"t_s": [...], "y": [...], "z": [...], "heading_deg": [...]}``.

    Parameters
    ----------
    track : binsim_loop.audio.render.PoseTrack
        Read through its ``times_s`` and ``poses`` only, so that this module (below ``audio``
        in the layers) imports nothing of the layers above it.
    """
    return {
        "t_s": track.times_s.tolist(),
        "y": track.poses[:, 0].tolist(),
        "z": track.poses[:, 1].tolist(),
        "heading_deg": np.rad2deg(track.poses[:, 2]).tolist(),
    }


def render_truth(
    scenario, fs: float, gain: float, n_samples: int, noise_rms: float, track, activity=None
):
    """``render.json``: what was rendered, for the ``cues`` command's truth overlay.

    Parameters
    ----------
    scenario : binsim_loop.scenario.Scenario
    fs : float, Hz
    gain : float
        The WAV's scale factor (file = gain × ears).
    n_samples : int
    noise_rms : float
        Sensor noise RMS before scaling (0: none).
    track : binsim_loop.audio.render.PoseTrack
        The head's keyframes.
    activity : binsim_loop.audio.activity.Activity or tuple of them, optional
        When the source played (on its own clock); default always. A scene of several
        sources gives one per source: ``source_position`` and ``source_activity`` are then
        the first's, and ``sources`` lists every one's name, position and activity.

    Returns
    -------
    dict
    """
    several = isinstance(activity, tuple)
    first = activity[0] if several else activity
    truth = {
        "fs": fs,
        "hrir": str(scenario.hrir_path),
        "gain": gain,
        "seed": scenario.seed,
        "source_position": list(scenario.source.position),
        "duration_s": n_samples / fs,
        "noise_rms": noise_rms,
        "poses": pose_track_json(track),
        "source_activity": "always" if first is None else first.to_json(),
        "scenario": scenario.to_dict(),
    }
    if several:
        truth["sources"] = [
            {"name": src.name, "position": list(src.position), "activity": a.to_json()}
            for src, a in zip(scenario.sources, activity, strict=True)
        ]
    return truth


def write_csv_atomic(path: str | Path, columns: list[str], rows: list[list]) -> None:
    """Write a CSV (full float precision, ``nan`` for missing) atomically."""

    def cell(v):
        if isinstance(v, float | np.floating):
            return repr(float(v))
        return str(v)

    lines = [",".join(columns)] + [",".join(cell(v) for v in row) for row in rows]
    write_text_atomic(path, "\n".join(lines) + "\n")
