"""BVH parser into a :class:`Motion`.

Rotation channels apply in file order as intrinsic rotations (``Zrotation Yrotation Xrotation``
gives ``Rz @ Ry @ Rx``). BVH has no unit field: lengths are scaled by ``mm_per_unit``, which by
default is guessed from the rest skeleton's leg length (CMU cgspeed files use the ASF unit of
25.4 / 0.45 mm; files in centimetres or millimetres are recognised too).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from gpdmgraph.errors import MocapFormatError
from gpdmgraph.motion.motion import Motion, checked_motion
from gpdmgraph.motion.rotations import continuous_quats, euler_to_matrix, matrix_to_quat
from gpdmgraph.motion.skeleton import Skeleton
from gpdmgraph.motion.text import exact_floats, exact_int, name_token, parse_floats, read_head

_ROT = {"xrotation": "x", "yrotation": "y", "zrotation": "z"}
_POS = ("xposition", "yposition", "zposition")
CMU_UNIT_MM = 25.4 / 0.45
FRAME_TIME_RANGE = (1e-4, 10.0)
"""Accepted ``Frame Time`` in seconds (10000 to 0.1 fps)."""
MAX_FRAMES = 10_000_000


def _guess_mm_per_unit(offsets: np.ndarray, parents: list[int], path: Path,
                       line: int) -> float:
    """Scale that makes the skeleton's height plausible for an adult (about 1.5-2 m)."""
    positions = np.zeros_like(offsets)
    for j in range(1, len(parents)):
        positions[j] = positions[parents[j]] + offsets[j]
    height = float(np.ptp(positions[:, 1]))
    if not height > 1e-6 * max(1.0, float(np.abs(positions).max())):
        raise MocapFormatError("the rest skeleton has no height (OFFSETs along Y); cannot guess "
                               "its units", path, line)
    for scale in (CMU_UNIT_MM, 10.0, 1.0, 25.4, 1000.0):
        if 1200.0 <= height * scale <= 2300.0:
            return scale
    return 1700.0 / height


def _joint(name: str) -> str:
    """A joint as a message names it (``LeftKnee_end`` is the End Site of ``LeftKnee``)."""
    return f"the End Site of {name[:-4]}" if name.endswith("_end") else f"the joint {name}"


def _open_path(names: list[str], stack: list[int]) -> str:
    return " > ".join(names[j] if not names[j].endswith("_end") else "End Site" for j in stack)


def _ends_early(names: list[str], stack: list[int], pending: str | None, pending_key: str,
                seen_hierarchy: bool, last: int) -> str:
    """What a file that ends before MOTION was in the middle of (it said "no HIERARCHY with
    a ROOT" or "no MOTION section" for a file cut inside its hierarchy)."""
    if not names and pending is None:
        if seen_hierarchy:
            return f"the file ends at line {last} after HIERARCHY, before its ROOT (truncated?)"
        return "no HIERARCHY with a ROOT: not a BVH file"
    if pending is not None:
        what = f"{pending_key} {pending}" if pending_key != "End Site" else \
            f"the End Site of {pending[:-4]}"
        return f"the file ends at line {last} after {what}, before its '{{' (truncated?)"
    if stack:
        where = f" ({_open_path(names, stack)})" if len(stack) > 1 else ""
        return (f"the file ends at line {last} inside {_joint(names[stack[-1]])}{where}, "
                "before MOTION (truncated?)")
    return f"the file ends at line {last} after the hierarchy: no MOTION section (truncated?)"


def parse_bvh(path: str | Path, mm_per_unit: float | None = None,
              head_bytes: int | None = None) -> Motion:
    """Read a BVH file (HIERARCHY + MOTION) into a :class:`Motion`; with ``head_bytes``, only
    the file's first ``head_bytes`` bytes and the frames whole in them (a bounded check of a
    long file: its hierarchy and first frames, not whether it has all the frames it says)."""
    path = Path(path)
    lines, cut = read_head(path, head_bytes)
    names: list[str] = []
    parents: list[int] = []
    offsets: list[list[float]] = []
    channels: list[tuple[str, ...]] = []
    stack: list[int] = []
    pending_name: str | None = None
    pending_key = ""
    motion_line = None
    number = last = 0
    seen_hierarchy = False
    for number, raw in enumerate(lines, start=1):
        tokens = raw.split()
        if not tokens:
            continue
        last = number
        key = tokens[0].upper()
        if key == "HIERARCHY":
            seen_hierarchy = True
            continue
        if key in ("ROOT", "JOINT"):
            name = name_token(tokens, tokens[0], path, number)
            if key == "ROOT" and names:
                raise MocapFormatError("more than one ROOT", path, number)
            if key == "JOINT" and not stack:
                raise MocapFormatError("JOINT outside the ROOT", path, number)
            if name in names:
                raise MocapFormatError(f"joint name {name!r} is used twice", path, number)
            pending_name, pending_key = name, tokens[0]
        elif key == "END":
            if not stack:
                raise MocapFormatError("End Site outside a joint", path, number)
            pending_name, pending_key = names[stack[-1]] + "_end", "End Site"
            if pending_name in names:
                raise MocapFormatError(f"joint {names[stack[-1]]!r} has two End Sites", path,
                                       number)
        elif key == "{":
            if pending_name is None or len(tokens) != 1:
                raise MocapFormatError("'{' without a joint", path, number)
            names.append(pending_name)
            parents.append(stack[-1] if stack else -1)
            offsets.append([0.0, 0.0, 0.0])
            channels.append(())
            stack.append(len(names) - 1)
            pending_name = None
        elif key == "}":
            if not stack:
                raise MocapFormatError("unbalanced '}'", path, number)
            stack.pop()
        elif key == "OFFSET":
            if not stack:
                raise MocapFormatError("OFFSET outside a joint", path, number)
            offsets[stack[-1]] = exact_floats(tokens[1:], 3, "OFFSET", path, number)
        elif key == "CHANNELS":
            if not stack:
                raise MocapFormatError("CHANNELS outside a joint", path, number)
            count = exact_int(tokens[1:2], "CHANNELS count", path, number, 0, 6)
            names_ch = tuple(t.lower() for t in tokens[2:])
            if len(names_ch) != count:
                raise MocapFormatError(
                    f"CHANNELS says {count} but lists {len(names_ch)}", path, number)
            bad = [c for c in names_ch if c not in _ROT and c not in _POS]
            if bad:
                raise MocapFormatError(f"unknown channel {bad[0]!r}", path, number)
            if len(set(names_ch)) != len(names_ch):
                raise MocapFormatError("a channel is listed twice", path, number)
            if stack[-1] != 0 and any(c in _POS for c in names_ch):
                raise MocapFormatError(f"joint {names[stack[-1]]!r} has position channels; only "
                                       "the root may", path, number)
            channels[stack[-1]] = names_ch
        elif key == "MOTION":
            motion_line = number
            break
        else:
            raise MocapFormatError(f"unexpected {tokens[0]!r} in HIERARCHY", path, number)
    if motion_line is None and cut:
        raise MocapFormatError(f"no MOTION in its first {head_bytes} bytes: not a BVH file",
                               path, last or number)
    if motion_line is None:
        raise MocapFormatError(_ends_early(names, stack, pending_name, pending_key,
                                           seen_hierarchy, last), path, last or number)
    if stack:
        raise MocapFormatError(f"MOTION comes while {_joint(names[stack[-1]])} is still open "
                               f"({_open_path(names, stack)}): a '}}' is missing", path,
                               motion_line)
    header = [(i, raw.split()) for i, raw in enumerate(lines[motion_line:], start=motion_line + 1)]
    header = [(i, t) for i, t in header if t]
    if not header:
        raise MocapFormatError(f"the file ends at line {motion_line} after MOTION, before "
                               "'Frames: N' (truncated?)", path, motion_line)
    if len(header) == 1 and header[0][1][0].lower() == "frames:":
        raise MocapFormatError(f"the file ends at line {header[0][0]} after 'Frames:', before "
                               "'Frame Time: s' (truncated?)", path, header[0][0])
    if len(header) < 2 or header[0][1][0].lower() != "frames:" or \
            " ".join(header[1][1][:2]).lower() != "frame time:":
        raise MocapFormatError("MOTION must be followed by 'Frames: N' and 'Frame Time: s'", path,
                               motion_line)
    n_frames = exact_int(header[0][1][1:], "Frames:", path, header[0][0], 1, MAX_FRAMES)
    frame_time = exact_floats(header[1][1][2:], 1, "Frame Time:", path, header[1][0])[0]
    low, high = FRAME_TIME_RANGE
    if not low <= frame_time <= high:
        raise MocapFormatError(f"Frame Time must be {low:g} to {high:g} s, got {frame_time:g}",
                               path, header[1][0])
    n_channels = sum(len(c) for c in channels)
    rows = header[2:]
    if cut:  # the file goes on: the frames read are all there is to check
        if not rows:
            raise MocapFormatError(f"no frame in its first {head_bytes} bytes", path,
                                   header[1][0])
        n_frames = min(n_frames, len(rows))
    if len(rows) < n_frames:
        end = rows[-1][0] if rows else header[1][0]
        raise MocapFormatError(
            f"MOTION says {n_frames} frames, the file has {len(rows)}: it ends at line {end} "
            "(truncated?)", path, end)
    data = np.empty((n_frames, n_channels))
    for t, (line, tokens) in enumerate(rows[:n_frames]):
        if len(tokens) != n_channels:
            short = " (the file ends there: cut short?)" if line == rows[-1][0] and \
                len(tokens) < n_channels and not cut else ""
            raise MocapFormatError(
                f"frame {t + 1} has {len(tokens)} values, the hierarchy has {n_channels} "
                f"channels{short}", path, line)
        data[t] = parse_floats(tokens, path, line)
    offsets_arr = np.array(offsets)
    scale = (mm_per_unit if mm_per_unit is not None
             else _guess_mm_per_unit(offsets_arr, parents, path, motion_line))
    local = np.broadcast_to(np.eye(3), (n_frames, len(names), 3, 3)).copy()
    root_position = np.zeros((n_frames, 3))
    column = 0
    for j, chans in enumerate(channels):
        values = data[:, column:column + len(chans)]
        column += len(chans)
        rot = [i for i, c in enumerate(chans) if c in _ROT]
        if rot:
            order = "".join(_ROT[chans[i]] for i in rot)
            local[:, j] = euler_to_matrix(np.deg2rad(values[:, rot]), order)
        for axis, name in enumerate(_POS):
            if name in chans:
                root_position[:, axis] = values[:, chans.index(name)]
    skeleton = Skeleton(
        names=tuple(names), parents=np.array(parents), offsets=offsets_arr * scale,
        axes=np.broadcast_to(np.eye(3), (len(names), 3, 3)).copy(),
        dofs=tuple(tuple(c[0] for c in ch if c in _ROT) for ch in channels))
    return checked_motion(Motion(
        skeleton=skeleton, root_positions=(root_position + offsets_arr[0]) * scale,
        rotations=continuous_quats(matrix_to_quat(local)), fps=round(1.0 / frame_time, 3),
        source=str(path), frame_numbers=np.arange(1, n_frames + 1)),
        [line for line, _ in rows[:n_frames]])
