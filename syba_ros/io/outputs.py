"""
Output files that appear whole or not at all: written to a temporary name, then renamed.

See docs/reliability.md, "Command line".
"""
import contextlib
import csv
import os
from pathlib import Path
import shutil

import cv2
import numpy as np

from .frames import opencv_path
from ..errors import InputError

# mp4v plays 1-120 fps wherever OpenCV's FFmpeg runs (0.001 or 30000 fps do not open)
VIDEO_FPS_RANGE = (1.0, 120.0)


def temporary_file(path: Path) -> Path:
    """Return where a file output is written before it is renamed to ``path``."""
    return path.with_name(f'.{path.name}.partial{path.suffix}')


def folder_leftovers(path: Path):
    """
    Return (temporary, earlier) of a folder output.

    Where the folder output is built, and where the earlier run's folder waits for removal while
    the new one is renamed into place.
    """
    return path.with_name(f'.{path.name}.partial'), path.with_name(f'.{path.name}.earlier')


def _refuse_a_folder(path: Path):
    """
    Raise IsADirectoryError when a folder stands where a file output goes.

    Said before the run, not when the file is put in place at its end.
    """
    if path.is_dir():
        raise IsADirectoryError(f'{path}: is a folder, not a file this run can replace')


@contextlib.contextmanager
def atomic_path(path):
    """Yield a temporary path beside ``path``; rename it to ``path`` only if the block succeeds."""
    path = Path(path)
    _refuse_a_folder(path)
    temporary = temporary_file(path)
    try:
        yield temporary
        os.replace(temporary, path)
    finally:
        if temporary.exists():
            temporary.unlink()


@contextlib.contextmanager
def atomic_folder(path):
    """
    Yield a temporary folder beside ``path``.

    Only if the block succeeds does it replace ``path``, with whatever an earlier run left there
    (a shorter rerun leaves no stale files, a failed one leaves the earlier run's folder as it
    was).
    """
    path = Path(path)
    if path.is_symlink():  # replacing it would move the link, not the folder it points to
        raise InputError(f'{path}: is a link; pick another output folder')
    if path.exists() and not path.is_dir():  # before the run, not at its end
        raise NotADirectoryError(f'{path}: is a file, not a folder this run can replace')
    if path.is_dir() and not holds_only_our_images(path):
        raise InputError(f'{path}: holds files that are not syba_ros output; pick another '
                         f'output folder')
    temporary, earlier = folder_leftovers(path)
    for leftover in (temporary, earlier):  # left by a run that was killed
        shutil.rmtree(leftover, ignore_errors=True)
    temporary.mkdir(parents=True)
    try:
        yield temporary
        if path.exists():
            os.replace(path, earlier)
            os.replace(temporary, path)
            # the new folder is in place: a removal that fails (NFS, permissions) must not fail
            # the run; its leftovers go at the next run
            shutil.rmtree(earlier, ignore_errors=True)
        else:
            os.replace(temporary, path)
    finally:
        shutil.rmtree(temporary, ignore_errors=True)


def remove_stale(*paths):
    """
    Remove outputs an earlier run wrote that this one, with other options, did not.

    Such as a frames/ folder after ``--frames none``: once a run succeeds, its folder holds only
    its own outputs. Called only on success, so a failed run leaves the earlier run's files. A
    folder is removed only when it holds nothing but our ``pair_*.png`` images, so a folder of
    the user's own that happens to have the name stays.
    """
    for path in map(Path, paths):
        for leftover in (*folder_leftovers(path), temporary_file(path)):  # interrupted runs
            if leftover.is_dir() and not leftover.is_symlink():
                shutil.rmtree(leftover, ignore_errors=True)
            elif leftover.exists() or leftover.is_symlink():
                leftover.unlink()
        if path.is_symlink():
            continue  # not ours: our outputs are plain files and folders
        if path.is_dir():
            if any(path.iterdir()) and holds_only_our_images(path):
                shutil.rmtree(path)
        elif path.exists():
            path.unlink()


# what file managers leave in any folder they show (macOS, KDE, Windows): not the user's
FILE_MANAGER_FILES = ('.DS_Store', '.directory', 'Thumbs.db', 'desktop.ini')


def holds_only_our_images(folder: Path) -> bool:
    """
    Return whether a folder holds nothing but ``pair_*.png`` files (and file managers' metadata).

    As a run's image folders do: only such a folder is replaced or removed, so one of the user's
    that has the name stays.
    """
    return all(p.is_file() and not p.is_symlink()
               and (p.match('pair_*.png') or p.name in FILE_MANAGER_FILES
                    or p.name.startswith('._'))  # macOS's resource forks
               for p in folder.iterdir())


def check_apart(input_path, outputs):
    """
    Raise ValueError when the input is one of the outputs or inside one.

    ``field out/frames -o out`` would replace or remove the frames it reads.
    """
    source = Path(input_path).resolve()
    for output in map(Path, outputs):
        if source == output.resolve() or output.resolve() in source.parents:
            raise ValueError(f'{input_path}: the input is the output {output}; pick another '
                             f'output folder')


@contextlib.contextmanager
def atomic_csv(path, columns):
    """Return a csv.writer whose file appears under ``path`` only when the block completes."""
    with atomic_path(path) as temporary:
        with open(temporary, 'w', newline='') as handle:
            writer = csv.writer(handle)
            writer.writerow(columns)
            yield writer


def write_png(path, image):
    """
    Write a PNG atomically; raise OSError if OpenCV cannot encode it.

    Encoded by OpenCV, written by Python, so any folder name works.
    """
    ok, data = cv2.imencode('.png', image)
    if not ok:
        raise OSError(f'{path}: cannot encode the image as PNG')
    with atomic_path(path) as temporary:
        np.asarray(data).tofile(temporary)


class AtomicVideo:
    """
    An mp4 video written under a temporary name and renamed on close().

    It plays at ``fps`` kept within VIDEO_FPS_RANGE. A path OpenCV cannot take is refused here,
    before the run.
    """

    def __init__(self, path, fps):
        self.path = Path(path)
        _refuse_a_folder(self.path)
        self.fps = min(max(fps, VIDEO_FPS_RANGE[0]), VIDEO_FPS_RANGE[1])
        self.temporary = temporary_file(self.path)
        opencv_path(self.temporary)
        self.writer, self.size, self.frames = None, None, 0

    def write(self, image):
        """
        Append a frame; one of another size than the first is scaled to it.

        A video has one size, and OpenCV would drop the frame without a word.
        """
        if self.writer is not None and image.shape[1::-1] != self.size:
            image = cv2.resize(image, self.size, interpolation=cv2.INTER_AREA)
        if self.writer is None:
            height, width = image.shape[:2]
            self.size = (width, height)
            self.writer = cv2.VideoWriter(opencv_path(self.temporary),
                                          cv2.VideoWriter_fourcc(*'mp4v'),
                                          self.fps, (width, height))
            if not self.writer.isOpened():
                self.writer = None
                raise OSError(f'{self.path}: cannot write a {width}x{height} video at '
                              f'{self.fps:g} fps')
        self.writer.write(image if image.ndim == 3 else cv2.cvtColor(image, cv2.COLOR_GRAY2BGR))
        self.frames += 1

    def close(self, keep=True):
        """
        Release the writer and, with keep, put the video in place.

        Only once it reads back with every frame: OpenCV's writer says nothing when the disk
        fills up.
        """
        try:
            if self.writer is not None:
                self.writer.release()
                self.writer = None  # closing again (after a failure) only tidies up
                if keep:
                    written = _frame_count(self.temporary)
                    if written != self.frames:
                        raise OSError(f'{self.path}: the video holds {written} of its '
                                      f'{self.frames} frames (disk full?)')
                    os.replace(self.temporary, self.path)
        finally:
            if self.temporary.exists():
                self.temporary.unlink()


def _frame_count(path) -> int:
    capture = cv2.VideoCapture(opencv_path(path))
    try:
        return int(capture.get(cv2.CAP_PROP_FRAME_COUNT)) if capture.isOpened() else 0
    finally:
        capture.release()


def make_output_folder(path: Path):
    """Create a run's output folder (and its parents), or InputError saying why not."""
    try:
        Path(path).mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise InputError(f'{path}: cannot be the output folder ({error.strerror or error})') \
            from None


@contextlib.contextmanager
def removed_if_left_empty(path):
    """
    Remove the output folder (and parents) a run creates when it fails and leaves them empty.

    Around a run: when it fails or is interrupted, the folders it created and left empty go, so
    a failed run leaves nothing behind; a folder that was there before stays.
    """
    if path is None:
        yield
        return
    path = Path(path).absolute()
    missing = [folder for folder in (path, *path.parents) if not folder.exists()]
    try:
        yield
    except BaseException:
        for folder in missing:  # deepest first; one that holds something stops the climb
            try:
                folder.rmdir()
            except OSError:
                break
        raise
