"""BVH motion capture: read and write files, and turn joints into bone tracks for a Skeleton.

A BVH file has a HIERARCHY of joints (ROOT / JOINT / End Site, each with an OFFSET from its
parent and the CHANNELS that the motion drives, in any order) and a MOTION section (Frames,
Frame Time, then one row of channel values per frame)::

    motion = read_bvh("scenes/walk.bvh")
    motion.frames, motion.frame_time, [j.name for j in motion.joints]
    motion.local_rotations(0)      # (F, 3, 3): the channel rotations in the listed order

Rotation channels apply in the order listed: ``Zrotation Xrotation Yrotation`` means
R = Rz(z) @ Rx(x) @ Ry(y) on column vectors. Position channels are, by default, the joint's
position in its parent's frame: each one replaces that coordinate of the OFFSET (Blender's
reading; files with 6 channels on every joint, or a root with both an OFFSET and absolute
positions, need it). ``positions="additive"`` adds them to the OFFSET instead (three.js's
reading). A joint's matrix in its parent's frame is T(position) @ R.

Real files Blender reads are read too: a UTF-8 byte order mark, joint names with spaces
(the words are joined with ``_``), a name after ``End Site``, and more MOTION rows than
``Frames:`` says (all rows are read; ``Motion.notes`` says so). Fewer rows are an error.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ecs_anim import math3d
from ecs_anim.files import file_problem
from ecs_anim.schema import MAX_MAGNITUDE

POSITIONS = ("absolute", "additive")
"""Readings of BVH position channels: the joint's position (Blender) or a shift of its OFFSET (three.js)."""

CHANNELS = ("Xposition", "Yposition", "Zposition", "Xrotation", "Yrotation", "Zrotation")
_CANONICAL = {c.lower(): c for c in CHANNELS}
_AXIS_ROTATION = {"X": math3d.rotation_x, "Y": math3d.rotation_y, "Z": math3d.rotation_z}


class BvhError(ValueError):
    """A BVH file that cannot be read; the message starts with file:line."""


@dataclass(slots=True)
class Joint:
    """One joint of a BVH hierarchy.

    offset        : (3,) float64, file units, from the parent joint in the parent's frame
    channels      : channel names in file order (e.g. "Zrotation", "Xrotation", "Yrotation")
    channel_start : column of the first channel in Motion.values
    end_sites     : offsets (3,) of the joint's End Site children
    """

    name: str
    parent: int = -1
    offset: np.ndarray = field(default_factory=lambda: np.zeros(3))
    channels: tuple[str, ...] = ()
    channel_start: int = 0
    children: list[int] = field(default_factory=list)
    end_sites: list[np.ndarray] = field(default_factory=list)
    line: int = 0


@dataclass(slots=True)
class Motion:
    """A parsed BVH file: joints (parents before children) and per-frame channel values.

    values     : (F, C) float64, one row per frame, columns in channel order of the file
    frame_time : seconds between frames
    positions  : how position channels read, one of POSITIONS
    notes      : what was read that the file did not say (rows beyond ``Frames:``)
    """

    joints: list[Joint]
    frame_time: float
    values: np.ndarray
    positions: str = "absolute"
    notes: list[str] = field(default_factory=list)

    @property
    def frames(self) -> int:
        return len(self.values)

    @property
    def channel_count(self) -> int:
        return sum(len(j.channels) for j in self.joints)

    def joint(self, name: str) -> int:
        return next(i for i, j in enumerate(self.joints) if j.name == name)

    def channel(self, joint: int, name: str) -> np.ndarray | None:
        """Values (F,) of one channel of a joint, or None when the joint lacks it."""
        j = self.joints[joint]
        if name not in j.channels:
            return None
        return self.values[:, j.channel_start + j.channels.index(name)]

    def local_rotations(self, joint: int) -> np.ndarray:
        """(F, 3, 3): the product of the joint's rotation channels in the listed order."""
        r = np.broadcast_to(np.eye(3), (self.frames, 3, 3)).copy()
        j = self.joints[joint]
        for k, name in enumerate(j.channels):
            if name.endswith("rotation"):
                r = r @ _AXIS_ROTATION[name[0]](self.values[:, j.channel_start + k])[:, :3, :3]
        return r

    def local_translations(self, joint: int) -> np.ndarray:
        """(F, 3), file units: the joint's position in its parent's frame. Each position channel
        replaces that coordinate of the OFFSET (``positions == "absolute"``) or adds to it
        ("additive"); coordinates without a channel are the OFFSET's."""
        t = np.broadcast_to(self.joints[joint].offset, (self.frames, 3)).copy()
        for axis, name in enumerate(("Xposition", "Yposition", "Zposition")):
            values = self.channel(joint, name)
            if values is not None:
                t[:, axis] = values if self.positions == "absolute" else t[:, axis] + values
        return t


    def world_matrices(self) -> np.ndarray:
        """(F, J, 4, 4): each joint's frame in the file's world space, by forward kinematics."""
        out = np.empty((self.frames, len(self.joints), 4, 4))
        for i, joint in enumerate(self.joints):
            local = math3d.identity((self.frames,))
            local[:, :3, :3] = self.local_rotations(i)
            local[:, :3, 3] = self.local_translations(i)
            out[:, i] = local if joint.parent < 0 else out[:, joint.parent] @ local
        return out


# ---- reading ------------------------------------------------------------------------------
class _Tokens:
    def __init__(self, text: str, filename: str):
        self.items = [(word, n) for n, line in enumerate(text.splitlines(), 1) for word in line.split()]
        self.pos = 0
        self.filename = filename

    def error(self, message: str, line: int | None = None) -> BvhError:
        if line is None:
            line = self.items[min(self.pos, len(self.items) - 1)][1] if self.items else 1
        return BvhError(f"{self.filename}:{line}: {message}")

    def peek(self) -> str | None:
        return self.items[self.pos][0] if self.pos < len(self.items) else None

    def line(self) -> int:
        return self.items[min(self.pos, len(self.items) - 1)][1] if self.items else 1

    def next(self, what: str) -> tuple[str, int]:
        if self.pos >= len(self.items):
            last = self.items[-1][1] if self.items else 1
            raise BvhError(f"{self.filename}:{last}: file ends where {what} was expected")
        item = self.items[self.pos]
        self.pos += 1
        return item

    def expect(self, word: str) -> int:
        got, line = self.next(repr(word))
        if got != word:
            raise BvhError(f"{self.filename}:{line}: expected {word!r}, got {got!r}")
        return line

    def number(self, what: str) -> float:
        got, line = self.next(what)
        try:
            value = float(got)
        except ValueError:
            raise BvhError(f"{self.filename}:{line}: expected {what} (a number), got {got!r}") from None
        if not np.isfinite(value):
            raise BvhError(f"{self.filename}:{line}: expected {what} (a finite number), got {got!r}")
        if abs(value) > MAX_MAGNITUDE:
            raise BvhError(f"{self.filename}:{line}: {what} must be between -{MAX_MAGNITUDE:g} and {MAX_MAGNITUDE:g} "
                           f"(the range the simulation computes in), got {got!r}")
        return value

    def integer(self, what: str) -> int:
        got, line = self.next(what)
        try:
            return int(got)
        except ValueError:
            raise BvhError(f"{self.filename}:{line}: expected {what} (a whole number), got {got!r}") from None


def parse_bvh(text: str, filename: str = "<bvh>", positions: str = "absolute") -> Motion:
    """Parse BVH text; a problem raises BvhError naming the line and what was expected.
    ``positions`` says how position channels read (one of POSITIONS)."""
    if positions not in POSITIONS:
        raise ValueError(f"positions must be one of {', '.join(POSITIONS)}, got {positions!r}")
    tokens = _Tokens(text.removeprefix("\ufeff"), filename)
    tokens.expect("HIERARCHY")
    joints: list[Joint] = []
    names: dict[str, int] = {}
    if tokens.peek() != "ROOT":
        raise tokens.error(f"expected 'ROOT' after HIERARCHY, got {tokens.peek()!r}")
    while tokens.peek() == "ROOT":
        tokens.next("ROOT")
        _parse_joint(tokens, joints, names, -1)
    if tokens.peek() != "MOTION":
        raise tokens.error(f"expected 'JOINT', 'End Site', '}}' or 'MOTION', got {tokens.peek()!r}")
    tokens.expect("MOTION")
    tokens.expect("Frames:")
    frames = tokens.integer("the number of frames")
    if frames < 1:
        raise tokens.error(f"Frames must be at least 1, got {frames}", tokens.items[tokens.pos - 1][1])
    tokens.expect("Frame")
    tokens.expect("Time:")
    frame_time = tokens.number("the frame time in seconds")
    if frame_time <= 0:
        raise tokens.error(f"Frame Time must be positive, got {frame_time:g}", tokens.items[tokens.pos - 1][1])
    columns = sum(len(j.channels) for j in joints)
    rest = tokens.items[tokens.pos:]
    notes = []
    if columns and len(rest) > frames * columns and len(rest) % columns == 0:
        # Blender reads every row there is; say so rather than drop or refuse them
        notes.append(f"{filename}: Frames: says {frames} but the MOTION section has {len(rest) // columns} rows; "
                     f"all {len(rest) // columns} are read")
        frames = len(rest) // columns
    if len(rest) != frames * columns:
        line = rest[-1][1] if rest else tokens.line()
        raise BvhError(f"{filename}:{line}: {frames} frames of {columns} channels need {frames * columns} values, "
                       f"got {len(rest)}")
    try:
        values = np.array([float(w) for w, _ in rest], dtype=np.float64).reshape(frames, columns)
    except ValueError:
        bad = next((w, n) for w, n in rest if not _is_number(w))
        raise BvhError(f"{filename}:{bad[1]}: expected a channel value (a number), got {bad[0]!r}") from None
    if not np.all(np.isfinite(values)):
        bad = int(np.argwhere(~np.isfinite(values.reshape(-1)))[0, 0])
        raise BvhError(f"{filename}:{rest[bad][1]}: channel values must be finite, got {rest[bad][0]!r}")
    if np.abs(values).max(initial=0) > MAX_MAGNITUDE:
        bad = int(np.argmax(np.abs(values).reshape(-1)))
        raise BvhError(f"{filename}:{rest[bad][1]}: channel values must be between -{MAX_MAGNITUDE:g} and "
                       f"{MAX_MAGNITUDE:g} (the range the simulation computes in), got {rest[bad][0]!r}")
    return Motion(joints, frame_time, values, positions, notes)


def _is_number(word: str) -> bool:
    try:
        float(word)
        return True
    except ValueError:
        return False


MAX_DEPTH = 200
"""Deepest joint nesting read (a human skeleton is about 10; deeper would exhaust the stack)."""


def _rest_of_line(tokens: _Tokens, line: int) -> list[str]:
    """The words after the keyword on its ``line``, up to a '{' (a name, or End Site's label)."""
    words = []
    while tokens.pos < len(tokens.items) and tokens.items[tokens.pos][1] == line and tokens.peek() != "{":
        words.append(tokens.next("a name")[0])
    return words


def _parse_joint(tokens: _Tokens, joints: list[Joint], names: dict[str, int], parent: int, depth: int = 1) -> None:
    keyword_line = tokens.items[tokens.pos - 1][1]
    words = _rest_of_line(tokens, keyword_line)
    if words:  # a name with spaces is one name, its words joined by '_' as Blender does
        name, line = "_".join(words), keyword_line
    else:
        name, line = tokens.next("a joint name")
    if depth > MAX_DEPTH:
        raise tokens.error(f"joints nest more than {MAX_DEPTH} levels deep at {name!r}", line)
    if name == "{":
        raise tokens.error("expected a joint name before '{'", line)
    if name in names:
        raise tokens.error(f"joint name {name!r} is used twice (first on line {joints[names[name]].line})", line)
    index = len(joints)
    joint = Joint(name=name, parent=parent, line=line, channel_start=sum(len(j.channels) for j in joints))
    joints.append(joint)
    names[name] = index
    if parent >= 0:
        joints[parent].children.append(index)
    tokens.expect("{")
    tokens.expect("OFFSET")
    joint.offset = np.array([tokens.number("an OFFSET coordinate") for _ in range(3)])
    if tokens.peek() == "CHANNELS":
        tokens.next("CHANNELS")
        count_line = tokens.items[tokens.pos][1] if tokens.pos < len(tokens.items) else tokens.line()
        count = tokens.integer("the number of channels")
        if not 0 <= count <= 6:
            raise tokens.error(f"a joint has 0 to 6 channels, got {count}", count_line)
        channels = []
        for _ in range(count):
            word, wline = tokens.next("a channel name")
            canonical = _CANONICAL.get(word.lower())
            if canonical is None:
                raise tokens.error(f"unknown channel {word!r}; expected one of {', '.join(CHANNELS)}", wline)
            if canonical in channels:
                raise tokens.error(f"channel {canonical} is listed twice for joint {name!r}", wline)
            channels.append(canonical)
        joint.channels = tuple(channels)
    while True:
        word = tokens.peek()
        if word == "JOINT":
            tokens.next("JOINT")
            _parse_joint(tokens, joints, names, index, depth + 1)
        elif word == "End":
            tokens.next("End")
            _rest_of_line(tokens, tokens.expect("Site"))  # some exporters name the end site: ignored
            tokens.expect("{")
            tokens.expect("OFFSET")
            joint.end_sites.append(np.array([tokens.number("an OFFSET coordinate") for _ in range(3)]))
            tokens.expect("}")
        elif word == "}":
            tokens.next("}")
            return
        elif word is None:
            raise tokens.error(f"file ends inside joint {name!r} (missing '}}')")
        else:
            raise tokens.error(f"expected 'JOINT', 'End Site' or '}}' in joint {name!r}, got {word!r}")


def read_bvh(path, positions: str = "absolute") -> Motion:
    """Read a BVH file (raises BvhError with file:line, or OSError); ``positions`` as parse_bvh."""
    path = Path(path)
    problem = file_problem(path, "BVH")  # a FIFO would block, /dev/zero never ends
    if problem:
        raise BvhError(problem)
    data = path.read_bytes()
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = data.count(b"\n", 0, exc.start) + 1
        raise BvhError(f"{path}:{line}: not UTF-8 text (byte 0x{data[exc.start]:02x} cannot be decoded); "
                       f"a BVH file is plain text") from None
    return parse_bvh(text, str(path), positions)


# ---- writing ------------------------------------------------------------------------------
def format_bvh(motion: Motion, digits: int = 4) -> str:
    """BVH text of ``motion`` (tab-indented HIERARCHY, one MOTION row per frame)."""
    lines = ["HIERARCHY"]

    def number(v: float) -> str:
        text = f"{v:.{digits}f}".rstrip("0").rstrip(".")
        return "0" if text in ("-0", "") else text

    def emit(index: int, depth: int) -> None:
        joint = motion.joints[index]
        pad = "\t" * depth
        lines.append(f"{pad}{'ROOT' if joint.parent < 0 else 'JOINT'} {joint.name}")
        lines.append(pad + "{")
        lines.append(f"{pad}\tOFFSET " + " ".join(number(v) for v in joint.offset))
        lines.append(f"{pad}\tCHANNELS {len(joint.channels)} " + " ".join(joint.channels))
        for child in joint.children:
            emit(child, depth + 1)
        for site in joint.end_sites:
            lines.extend([f"{pad}\tEnd Site", f"{pad}\t{{", f"{pad}\t\tOFFSET " + " ".join(number(v) for v in site), f"{pad}\t}}"])
        lines.append(pad + "}")

    for i, joint in enumerate(motion.joints):
        if joint.parent < 0:
            emit(i, 0)
    lines += ["MOTION", f"Frames: {motion.frames}", f"Frame Time: {motion.frame_time:.6f}"]
    lines += [" ".join(number(v) for v in row) for row in motion.values]
    return "\n".join(lines) + "\n"


def write_bvh(path, motion: Motion, digits: int = 4) -> None:
    Path(path).write_text(format_bvh(motion, digits), encoding="utf-8")


# ---- bones for a Skeleton -------------------------------------------------------------------
@dataclass(slots=True)
class JointTrack:
    """One joint as a bone entity: its Transform values per frame, in our conventions.

    translation : (F, 3) float64, metres, in the parent bone's frame
    rotation    : (F, 3) float64, degrees, our Rx Ry Rz Euler angles, continuous over frames
    length      : metres, bone length along its local +y (towards its children)
    rest_translation : (3,) float64, metres, the OFFSET in the parent bone's frame (the rest pose)
    rest_rotation    : (3,) float64, degrees, the rest rotation (no channel rotation) as our Euler angles
    """

    name: str
    parent: int
    translation: np.ndarray
    rotation: np.ndarray
    length: float
    animated_translation: bool
    animated_rotation: bool
    rest_translation: np.ndarray = field(default_factory=lambda: np.zeros(3))
    rest_rotation: np.ndarray = field(default_factory=lambda: np.zeros(3))


def _align_y(direction: np.ndarray) -> np.ndarray:
    """The smallest rotation (3, 3) taking +y to the unit vector ``direction``."""
    y = np.array([0.0, 1.0, 0.0])
    axis = np.cross(y, direction)
    s, c = np.linalg.norm(axis), float(np.dot(y, direction))
    if s < 1e-12:
        return np.eye(3) if c > 0 else np.diag([1.0, -1.0, -1.0])  # straight down: half turn about x
    k = axis / s
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + s * kx + (1 - c) * (kx @ kx)


def continuous_euler_xyz(rotations: np.ndarray) -> np.ndarray:
    """Our XYZ Euler angles (F, 3) in degrees for rotations (F, 3, 3), without jumps: of the two
    angle triples of each rotation, the one nearest the previous frame, unwrapped by 360."""
    principal = math3d.euler_xyz(rotations)
    out = np.empty_like(principal)
    out[0] = principal[0]
    for f in range(1, len(principal)):  # load time only; each frame depends on the last
        previous = out[f - 1]
        a, b, c = principal[f]
        best = None
        for candidate in ((a, b, c), (a + 180.0, 180.0 - b, c + 180.0)):
            cand = np.array(candidate)
            cand += 360.0 * np.round((previous - cand) / 360.0)
            cost = float(np.abs(cand - previous).sum())
            if best is None or cost < best[0]:
                best = (cost, cand)
        out[f] = best[1]
    return out


def joint_tracks(motion: Motion, scale: float = 1.0) -> list[JointTrack]:
    """Bone tracks for every joint: the bone of joint j points from j towards the mean of its
    children's offsets (End Sites included), so the skin's capsule distances follow the limbs;
    where that mean is under half the children's mean length (hips: spine up, legs down) the
    bone points at the first child instead.

    With A_j that alignment, our bone frame is the BVH joint frame times A_j, so the entity's
    local matrix is A_parent^T T(offset + position) R_j(t) A_j = T(A_p^T (o + p)) (A_p^T R_j A_j):
    world matrices match BVH forward kinematics times A_j exactly at every frame.
    """
    aligns, lengths = [], []
    for joint in motion.joints:
        tails = [motion.joints[c].offset for c in joint.children] + list(joint.end_sites)
        tail = np.mean(tails, axis=0) if tails else np.zeros(3)
        if tails and np.linalg.norm(tail) < 0.5 * np.mean([np.linalg.norm(t) for t in tails]):
            tail = tails[0]  # children that disagree (spine up, legs down): follow the first
        length = float(np.linalg.norm(tail)) * scale
        aligns.append(_align_y(tail / np.linalg.norm(tail)) if length > 0 else np.eye(3))
        lengths.append(length)
    positive = [v for v in lengths if v > 0]
    fallback = 0.25 * float(np.mean(positive)) if positive else scale
    tracks = []
    for i, joint in enumerate(motion.joints):
        a_parent = aligns[joint.parent] if joint.parent >= 0 else np.eye(3)
        translation = scale * (motion.local_translations(i) @ a_parent)  # rows: A_p^T (o + p)
        rotation = a_parent.T @ motion.local_rotations(i) @ aligns[i]
        has = set(joint.channels)
        tracks.append(JointTrack(
            name=joint.name,
            parent=joint.parent,
            translation=translation,
            rotation=continuous_euler_xyz(rotation),
            length=lengths[i] if lengths[i] > 0 else fallback,
            animated_translation=bool(has & {"Xposition", "Yposition", "Zposition"}),
            animated_rotation=bool(has & {"Xrotation", "Yrotation", "Zrotation"}),
            rest_translation=scale * (joint.offset @ a_parent),
            rest_rotation=math3d.euler_xyz(a_parent.T @ aligns[i]),
        ))
    return tracks
