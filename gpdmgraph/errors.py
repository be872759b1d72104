"""The one error family of gpdmgraph: bad input that a user can fix.

Every error raised for bad input (a corrupt mocap file, a camera file with a missing key, a
model or run file from another version, ...) is an :class:`InputError`. Its message names the
file and, where there is one, the line or field. The command line prints it in one line and
exits with status 2.
"""

from __future__ import annotations

from pathlib import Path


class InputError(ValueError):
    """Bad user input: the message says which file, line or field and what is wrong."""

    def __init__(self, message: str, path: str | Path | None = None, line: int | None = None):
        self.path = None if path is None else str(path)
        self.line = line
        where = ""
        if self.path is not None:
            where = self.path if line is None else f"{self.path}:{line}"
            where += ": "
        super().__init__(where + message)


class MocapFormatError(InputError):
    """A motion capture file (ASF, AMC or BVH) is malformed."""


class CameraError(InputError):
    """A camera file is missing a key, has a malformed value, or describes an unusable camera."""


class BundleError(InputError):
    """A capture bundle (video, background, camera, truth) is incomplete or inconsistent."""


class ModelFileError(InputError):
    """A model file is truncated, corrupt or from an incompatible version."""


class RunFileError(InputError):
    """A tracking run file is truncated, corrupt or from an incompatible version."""


class FitError(InputError):
    """Training data cannot give a model (too few frames, constant poses, NaN)."""
