"""Acclaim ASF (skeleton) and AMC (motion) parsers, as written by VICON for CMU and HDM05.

ASF lengths are in units of ``length`` (0.45 for CMU/HDM05): one unit is 25.4 / length mm. AMC
angles are degrees; a bone with channels ``rx ry rz`` rotates by ``Rz @ Ry @ Rx`` in its DOF
frame (the ASF ``axis``), as the CMU mocap player does.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from gpdmgraph.errors import MocapFormatError
from gpdmgraph.motion.motion import Motion, checked_motion
from gpdmgraph.motion.rotations import continuous_quats, euler_to_matrix, matrix_to_quat
from gpdmgraph.motion.skeleton import Skeleton
from gpdmgraph.motion.text import exact_floats, name_token, parse_floats, read_head

DEFAULT_FPS = 120.0
_ROT = {"rx": "x", "ry": "y", "rz": "z"}
_ROOT_CHANNELS = ("tx", "ty", "tz", "rx", "ry", "rz")
MM_PER_UNIT_RANGE = (1e-3, 1e4)
"""Accepted millimetres per ASF length unit (CMU and HDM05: 25.4 / 0.45 = 56.4)."""
MAX_BONE_MM = 5000.0
"""Longest accepted bone: a longer one is a broken file, not a person."""
_FRAME_NUMBER = re.compile(r"[0-9]{1,9}")


@dataclass
class _Bone:
    name: str
    direction: np.ndarray = field(default_factory=lambda: np.zeros(3))
    length: float = 0.0
    axis: np.ndarray = field(default_factory=lambda: np.eye(3))
    dofs: tuple[str, ...] = ()
    line: int = 0


@dataclass(frozen=True)
class AsfSkeleton:
    """An ASF skeleton plus what an AMC needs to be read against it."""

    skeleton: Skeleton
    root_order: tuple[str, ...]
    bone_dofs: dict[str, tuple[str, ...]]
    mm_per_unit: float
    path: str


def _axis_matrix(tokens: list[str], path: Path, line: int) -> np.ndarray:
    if len(tokens) != 4:
        raise MocapFormatError("axis needs three angles and an order like XYZ", path, line)
    angles = np.deg2rad(exact_floats(tokens[:3], 3, "axis", path, line))
    order = tokens[3].lower()
    if sorted(order) != ["x", "y", "z"]:
        raise MocapFormatError(f"axis order {tokens[3]!r} is not a permutation of XYZ", path, line)
    # Order "XYZ" rotates about X first: R = Rz @ Ry @ Rx.
    by_axis = dict(zip("xyz", angles, strict=True))
    reversed_order = order[::-1]
    return euler_to_matrix(np.array([by_axis[a] for a in reversed_order]), reversed_order)


def parse_asf(path: str | Path, head_bytes: int | None = None) -> AsfSkeleton:
    """Read an ASF file into a :class:`Skeleton` (joints at bone starts, end sites at leaf tips);
    with ``head_bytes``, one longer than that is refused unread (a skeleton is a few kB)."""
    path = Path(path)
    lines, cut = read_head(path, head_bytes)
    if cut:
        raise MocapFormatError(f"it goes on past {head_bytes} bytes: too long for an ASF "
                               "skeleton", path)
    length_unit = 1.0
    root_order: tuple[str, ...] = ()
    root_axis = np.eye(3)
    bones: dict[str, _Bone] = {}
    hierarchy: list[tuple[str, list[str], int]] = []
    section = ""
    seen: list[str] = []
    hierarchy_closed = False
    last = 0
    bone: _Bone | None = None
    for number, raw in enumerate(lines, start=1):
        text = raw.split("#", 1)[0].strip()
        if not text:
            continue
        last = number
        tokens = text.split()
        key = tokens[0].lower()
        if key.startswith(":"):
            section = key
            seen.append(key)
            if key == ":name" or key == ":version":
                continue
            continue
        if section == ":units" and key == "length":
            length_unit = exact_floats(tokens[1:], 1, "length", path, number)[0]
            low, high = MM_PER_UNIT_RANGE
            if not length_unit > 0 or not low <= 25.4 / length_unit <= high:
                raise MocapFormatError(
                    f"units length {tokens[1]} is not a plausible unit (it must give "
                    f"{low:g} to {high:g} mm per unit; CMU files say 0.45)", path, number)
        elif section == ":root":
            if key == "order":
                root_order = tuple(t.lower() for t in tokens[1:])
                bad = [t for t in root_order if t not in _ROOT_CHANNELS]
                if bad or len(set(root_order)) != len(root_order) or not root_order:
                    raise MocapFormatError(
                        "root order must list distinct channels of TX TY TZ RX RY RZ, got "
                        f"{' '.join(tokens[1:]) or 'nothing'!r}", path, number)
            elif key == "orientation":
                root_axis = euler_to_matrix(np.deg2rad(
                    exact_floats(tokens[1:], 3, "root orientation", path, number))[::-1], "zyx")
        elif section == ":bonedata":
            if key == "begin":
                bone = _Bone(name="", line=number)
            elif key == "end":
                if bone is None or not bone.name:
                    raise MocapFormatError("bone without a name", path, number)
                if bone.name in bones or bone.name == "root":
                    raise MocapFormatError(f"bone name {bone.name!r} is used twice", path,
                                           bone.line)
                if np.linalg.norm(bone.direction) * bone.length * 25.4 / length_unit > \
                        MAX_BONE_MM:
                    raise MocapFormatError(f"bone {bone.name!r} is longer than {MAX_BONE_MM:g} "
                                           "mm: direction or length is damaged", path, bone.line)
                bones[bone.name] = bone
                bone = None
            elif bone is None:
                continue
            elif key == "name":
                bone.name = name_token(tokens, "name", path, number)
            elif key == "direction":
                bone.direction = np.array(exact_floats(tokens[1:], 3, "direction", path, number))
            elif key == "length":
                bone.length = exact_floats(tokens[1:], 1, "length", path, number)[0]
                if bone.length < 0:
                    raise MocapFormatError("bone length must be >= 0", path, number)
            elif key == "axis":
                bone.axis = _axis_matrix(tokens[1:], path, number)
            elif key == "dof":
                bone.dofs = tuple(t.lower() for t in tokens[1:])
                unknown = [d for d in bone.dofs if d not in _ROT]
                if unknown:
                    raise MocapFormatError(f"unsupported bone dof {unknown[0]!r}", path, number)
                if len(set(bone.dofs)) != len(bone.dofs):
                    raise MocapFormatError("a bone dof is listed twice", path, number)
        elif section == ":hierarchy" and key == "end":
            hierarchy_closed = True
        elif section == ":hierarchy" and key != "begin":
            hierarchy.append((tokens[0], tokens[1:], number))
    if bone is not None:
        named = f"the bone {bone.name!r}" if bone.name else "a bone"
        raise MocapFormatError(f"the file ends at line {last} inside {named} (begun at line "
                               f"{bone.line}), before its 'end' (truncated?)", path, last)
    if not bones:
        if seen and seen[-1] == ":bonedata":
            raise MocapFormatError(f"the file ends at line {last} in :bonedata, before its "
                                   "first bone (truncated?)", path, last)
        if seen and ":bonedata" not in seen:
            raise MocapFormatError(f"the file ends at line {last} in {seen[-1]}, before "
                                   ":bonedata (truncated?)", path, last)
        raise MocapFormatError("no :bonedata section with bones: not an ASF file", path,
                               last or 1)
    if not root_order:
        raise MocapFormatError(":root has no 'order' line", path, len(lines))
    mm = 25.4 / length_unit
    parent_of: dict[str, str] = {}
    for parent, children, number in hierarchy:
        if parent != "root" and parent not in bones:
            raise MocapFormatError(f"hierarchy names unknown bone {parent!r}", path, number)
        for child in children:
            if child not in bones:
                raise MocapFormatError(f"hierarchy names unknown bone {child!r}", path, number)
            if child in parent_of:
                raise MocapFormatError(f"bone {child!r} has two parents in the :hierarchy",
                                       path, number)
            parent_of[child] = parent
    orphans = [b for b in bones if b not in parent_of]
    if orphans and ":hierarchy" not in seen:
        raise MocapFormatError(f"the file ends at line {last} after :bonedata, before "
                               ":hierarchy (truncated?)", path, last)
    if orphans and not hierarchy_closed:
        raise MocapFormatError(f"the file ends at line {last} inside :hierarchy, before its "
                               f"'end' (truncated?): bone {orphans[0]!r} has no parent yet",
                               path, last)
    if orphans:
        raise MocapFormatError(f"bone {orphans[0]!r} is not in the :hierarchy", path,
                               bones[orphans[0]].line)
    # Joints: root, then bones in hierarchy (parents first), then end sites of leaves.
    names = ["root"]
    parents = [-1]
    offsets = [np.zeros(3)]
    axes = [root_axis]
    dofs: list[tuple[str, ...]] = [tuple(d for d in root_order if d in _ROT)]
    index = {"root": 0}
    pending = ["root"]
    children_of: dict[str, list[str]] = {}
    for child, parent in parent_of.items():
        children_of.setdefault(parent, []).append(child)
    while pending:
        parent = pending.pop(0)
        for child in children_of.get(parent, []):
            index[child] = len(names)
            names.append(child)
            parents.append(index[parent])
            parent_vec = np.zeros(3) if parent == "root" else _vector(bones[parent], mm)
            offsets.append(parent_vec)
            axes.append(bones[child].axis)
            dofs.append(bones[child].dofs)
            pending.append(child)
    for name in list(names[1:]):
        if name not in children_of:
            names.append(name + "_end")
            parents.append(index[name])
            offsets.append(_vector(bones[name], mm))
            axes.append(np.eye(3))
            dofs.append(())
    unreachable = [b for b in bones if b not in index]
    if unreachable:
        raise MocapFormatError(f"bone {unreachable[0]!r} is not connected to the root (a cycle "
                               "in the :hierarchy)", path, bones[unreachable[0]].line)
    skeleton = Skeleton(
        names=tuple(names), parents=np.array(parents), offsets=np.array(offsets),
        axes=np.array(axes), dofs=tuple(dofs))
    return AsfSkeleton(skeleton=skeleton, root_order=root_order,
                       bone_dofs={b.name: b.dofs for b in bones.values()}, mm_per_unit=mm,
                       path=str(path))


def _vector(bone: _Bone, mm: float) -> np.ndarray:
    return bone.direction * bone.length * mm


def _rotation_matrices(angles_deg: np.ndarray, dofs: tuple[str, ...]) -> np.ndarray:
    """(T, 3, 3) rotations for channels in file order: the first listed axis turns first."""
    order = "".join(_ROT[d] for d in dofs)[::-1]
    return euler_to_matrix(np.deg2rad(angles_deg[:, ::-1]), order)


def parse_amc(path: str | Path, asf: AsfSkeleton, fps: float = DEFAULT_FPS,
              head_bytes: int | None = None) -> Motion:
    """Read an AMC file against its ASF skeleton into a :class:`Motion` (mm, quaternions); with
    ``head_bytes``, only the file's first ``head_bytes`` bytes and the frames whole in them (a
    bounded check of a long file's start)."""
    path = Path(path)
    lines, cut = read_head(path, head_bytes)
    skeleton = asf.skeleton
    expected = {"root": len(asf.root_order)}
    expected.update({b: len(d) for b, d in asf.bone_dofs.items() if d})
    frames: list[dict[str, list[float]]] = []
    frame_numbers: list[int] = []
    frame_lines: list[int] = []
    current: dict[str, list[float]] | None = None
    header = False
    last = 0
    for number, raw in enumerate(lines, start=1):
        text = raw.strip()
        if text:
            last = number
        header = header or text.startswith(":")
        if not text or text.startswith("#") or text.startswith(":"):
            continue
        tokens = text.split()
        if len(tokens) == 1 and _FRAME_NUMBER.fullmatch(tokens[0]):
            current = {}
            frames.append(current)
            frame_numbers.append(int(tokens[0]))
            frame_lines.append(number)
            continue
        if current is None:
            raise MocapFormatError(f"data before the first frame number: {text[:40]!r}",
                                   path, number)
        name = tokens[0]
        if name not in expected:
            hint = " (it is in the ASF but has no dof)" if name in asf.bone_dofs else ""
            raise MocapFormatError(
                f"bone {name!r} is not a bone with DOFs of skeleton {asf.path}{hint}", path, number)
        values = parse_floats(tokens[1:], path, number)
        if name in current:
            raise MocapFormatError(f"bone {name!r} is given twice in one frame", path, number)
        if len(values) != expected[name]:
            short = " (the file ends there: cut short?)" if len(values) < expected[name] and \
                not cut and not any(rest.strip() for rest in lines[number:]) else ""
            raise MocapFormatError(
                f"bone {name!r} has {len(values)} values, the skeleton gives it {expected[name]}"
                f"{short}", path, number)
        current[name] = values
    if cut:  # the file goes on: its last frame read may go on too
        del frames[-1:], frame_numbers[-1:], frame_lines[-1:]
        if not frames:
            raise MocapFormatError(f"no whole frame in its first {head_bytes} bytes", path,
                                   last or 1)
    if not frames:
        if header:
            raise MocapFormatError(f"the file ends at line {last} after its header, before "
                                   "the first frame (truncated?)", path, last)
        raise MocapFormatError("no frames: not an AMC file", path, last or 1)
    for t, (frame, number, line) in enumerate(zip(frames, frame_numbers, frame_lines,
                                                  strict=True)):
        missing = [b for b in expected if b not in frame]
        if missing:
            names = f"{', '.join(missing[:3])}{', ...' if len(missing) > 3 else ''}"
            if t == len(frames) - 1:
                raise MocapFormatError(f"the file ends at line {last} inside frame {number}, "
                                       f"which is incomplete (begun at line {line}; missing "
                                       f"{names}): truncated?", path, last)
            raise MocapFormatError(
                f"frame {number} is incomplete (missing {names}): truncated file?", path, line)
    n = len(frames)
    root = np.array([f["root"] for f in frames])
    order = asf.root_order
    position = np.stack([root[:, order.index(c)] if c in order else np.zeros(n)
                         for c in ("tx", "ty", "tz")], axis=1) * asf.mm_per_unit
    local = np.broadcast_to(np.eye(3), (n, skeleton.n_joints, 3, 3)).copy()
    root_rot = [i for i, c in enumerate(order) if c in _ROT]
    local[:, 0] = _rotation_matrices(root[:, root_rot], tuple(order[i] for i in root_rot))
    for name, dofs in asf.bone_dofs.items():
        if dofs:
            angles = np.array([f[name] for f in frames])
            local[:, skeleton.index(name)] = _rotation_matrices(angles, dofs)
    return checked_motion(Motion(
        skeleton=skeleton, root_positions=position,
        rotations=continuous_quats(matrix_to_quat(local)), fps=float(fps), source=str(path),
        frame_numbers=np.array(frame_numbers, dtype=np.int64)), frame_lines)


def load_asf_amc(amc_path: str | Path, asf_path: str | Path | None = None,
                 fps: float = DEFAULT_FPS) -> Motion:
    """Load an AMC with its ASF; the ASF is found beside it by subject prefix unless given."""
    amc_path = Path(amc_path)
    if asf_path is None:
        asf_path = find_skeleton(amc_path)
    return parse_amc(amc_path, parse_asf(asf_path), fps=fps)


def skeleton_names(amc_path: Path) -> list[str]:
    """The names the ASF of an AMC may have beside it, by subject prefix: ``16_24.amc`` ->
    ``16.asf``, ``HDM_tr_x.amc`` -> ``HDM_tr.asf`` (and each in capitals, ``16.ASF``)."""
    parts = amc_path.stem.split("_")
    stems = [parts[0], "_".join(parts[:2])] if len(parts) >= 2 else [parts[0]]
    return [stem + suffix for stem in stems for suffix in (".asf", ".ASF")]


def find_skeleton(amc_path: Path) -> Path:
    """The ASF beside an AMC (the first of :func:`skeleton_names` that exists)."""
    for name in skeleton_names(amc_path):
        path = amc_path.with_name(name)
        if path.exists():
            return path
    looked = ", ".join(n for n in skeleton_names(amc_path) if n.endswith(".asf"))
    raise MocapFormatError(f"no skeleton found beside it (looked for {looked}); pass --skeleton "
                           "ASF", path=amc_path)
