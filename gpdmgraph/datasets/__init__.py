"""The bundled real motion capture (CMU and HDM05) and the evaluation protocols.

``load("07_01")`` gives a :class:`~gpdmgraph.motion.Motion` by short name; ``protocol("walking")``
gives the training motions and the test motion of ARCHITECTURE section 5 at 60 Hz. Provenance and
terms of every file are in this folder's README.md.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from gpdmgraph.errors import InputError
from gpdmgraph.motion import Motion, load_motion
from gpdmgraph.motion.level import level_floor

DATA_DIR = Path(__file__).resolve().parent

_HDM = "hdm05/HDM_tr_jogLeftCircle4StepsRstart_{}_120.amc"
FILES: dict[str, str] = {
    "07_01": "cmu/07_01.amc",
    "07_02": "cmu/07_02.amc",
    "07_05": "cmu/07_05.amc",
    "131_01": "cmu/131_01.bvh",
    "135_06": "cmu/135_06.amc",
    "jog_014": _HDM.format("014"),
    "jog_015": _HDM.format("015"),
    "jog_016": _HDM.format("016"),
    "jog_017": _HDM.format("017"),
}
"""Short name -> path inside this folder."""

ALIASES = {"walk": "07_01", "slow_walk": "07_05", "kata": "135_06", "jog": "jog_014",
           "bvh": "131_01"}

FRAME_COUNTS = {"07_01": 316, "07_02": 329, "07_05": 517, "131_01": 994, "135_06": 3261,
                "jog_014": 250, "jog_015": 262, "jog_016": 245, "jog_017": 253}
"""Frames at 120 fps, as listed in the data README."""


def names() -> list[str]:
    """Every short name (aliases included)."""
    return sorted(FILES) + sorted(ALIASES)


def path(name: str) -> Path:
    """The file of a short name."""
    key = ALIASES.get(name, name)
    if key not in FILES:
        raise InputError(f"unknown dataset {name!r}; known: {', '.join(names())}")
    return DATA_DIR / FILES[key]


def load(name: str, fps: float | None = None, level: bool = True) -> Motion:
    """A bundled motion by short name, resampled to ``fps`` when given (120 -> 60 Hz).

    ``level`` rotates the take so that its feet's floor contacts lie on a level plane
    (:func:`~gpdmgraph.motion.level.level_floor`): CMU's walking takes rise about 20 mm per
    metre, which the renders' level floor turns into feet floating 0-100 mm above it."""
    motion = load_motion(path(name))
    motion = motion if fps is None else motion.resample(fps)
    return level_floor(motion) if level else motion


@dataclass(frozen=True)
class Clip:
    """One motion of a protocol: a dataset name and 1-based inclusive frames at its rate."""

    name: str
    frames: tuple[int, int] | None = None

    def load(self, fps: float) -> Motion:
        motion = load(self.name, fps)
        return motion if self.frames is None else motion.select(*self.frames)


@dataclass(frozen=True)
class Protocol:
    """Training motions (each its own sequence) and the test motion, at ``fps``."""

    name: str
    train: tuple[Clip, ...]
    test: Clip
    fps: float = 60.0

    def training_motions(self) -> list[Motion]:
        return [clip.load(self.fps) for clip in self.train]

    def test_motion(self) -> Motion:
        return self.test.load(self.fps)


PROTOCOLS: dict[str, Protocol] = {
    "walking": Protocol("walking", (Clip("07_01"), Clip("07_02"), Clip("07_05", (1, 138))),
                        Clip("07_05", (139, 258))),
    "jogging": Protocol("jogging", (Clip("jog_014"), Clip("jog_015"), Clip("jog_016")),
                        Clip("jog_017")),
    "gesture": Protocol("gesture", (Clip("135_06", (1, 720)),), Clip("135_06", (721, 870))),
    "walking_across_takes": Protocol("walking_across_takes", (Clip("07_01"), Clip("07_02")),
                                     Clip("07_05", (1, 150))),
    "gesture_new_moves": Protocol("gesture_new_moves", (Clip("135_06", (1, 420)),),
                                  Clip("135_06", (421, 570))),
}
"""ARCHITECTURE section 5 (protocols v2): the paper's Table 2 adapted to the bundled data.

``walking``, ``jogging`` and ``gesture`` are the main protocols: as in the paper, the test is the
held-back end of a training take (or, for jogging, a clip of the same recording session), so the
test poses are ones the models have seen the like of. ``walking_across_takes`` (test on another
take, a slower walker) and ``gesture_new_moves`` (test moves that are not in the training part)
keep generalisation visible in a second table."""

MAIN_PROTOCOLS = ("walking", "jogging", "gesture")
GENERALISATION_PROTOCOLS = ("walking_across_takes", "gesture_new_moves")


def protocol(name: str) -> Protocol:
    """One of :data:`PROTOCOLS` by name ("walking", "jogging", "gesture", ...)."""
    if name not in PROTOCOLS:
        raise InputError(f"unknown protocol {name!r}; known: {', '.join(PROTOCOLS)}")
    return PROTOCOLS[name]
