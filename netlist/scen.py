"""Moving AI scenario files (``.scen``): benchmark instances on grid maps.

    version 1
    0	maps/dao/arena.map	49	49	1	11	1	12	1.00000000

After the ``version 1`` line, one instance per line: bucket, map file, map width, map height,
start x, start y, goal x, goal y, optimal length. x is the column and y the row (zero-based,
row 0 at the top); the optimal length counts axis steps 1 and diagonal steps sqrt(2), without
corner cutting. Fields are tab-separated in the published files; any whitespace is accepted
here, and a map name with spaces is read when the line has no tab. Blank lines are skipped.
"""

from dataclasses import dataclass
from pathlib import Path

from .errors import MapError

VERSIONS = ("1", "1.0")


class ScenError(MapError):
    """A scenario file that cannot be read, or an instance that does not fit its map."""


@dataclass(frozen=True)
class Instance:
    """One instance of a scenario file; cells are (row, col)."""

    index: int  # zero-based position among the file's instances
    bucket: int
    map: str  # the map file as the scenario names it
    width: int
    height: int
    start: tuple
    goal: tuple
    optimal: float
    line: int = 0  # line number in the file


def parse_scen(text, source="<scen>"):
    """The instances of a scenario file's text; ScenError naming the line when malformed."""
    lines = text.splitlines()
    first = next((k for k, ln in enumerate(lines) if ln.strip()), None)
    if first is None:
        raise ScenError("empty scenario file", file=source)
    words = lines[first].split()
    if len(words) != 2 or words[0].lower() != "version" or words[1] not in VERSIONS:
        raise ScenError(f"not a Moving AI scenario file (first line {lines[first].strip()!r}, "
                        "expected 'version 1')", file=source, line=first + 1)
    out = []
    for k, ln in enumerate(lines[first + 1:], first + 2):
        if ln.strip():
            out.append(_instance(ln, len(out), source, k))
    if not out:
        raise ScenError("scenario file holds no instance", file=source)
    return out


def _instance(line, index, source, n):
    fields = [f.strip() for f in line.strip().split("\t")] if "\t" in line else line.split()
    if "\t" not in line and len(fields) > 9:  # a map name with spaces
        fields = [fields[0], " ".join(fields[1:-7]), *fields[-7:]]
    if len(fields) != 9 or not fields[1]:
        raise ScenError(f"an instance has 9 fields (bucket, map, width, height, start x, "
                        f"start y, goal x, goal y, optimal), this line has {len(fields)}",
                        file=source, line=n)
    names = ("bucket", "width", "height", "start x", "start y", "goal x", "goal y")
    vals = []
    for name, text in zip(names, fields[:1] + fields[2:8]):
        try:
            vals.append(int(text))
        except ValueError:
            raise ScenError(f"{name} {text!r} is not an integer", file=source, line=n) from None
    try:
        optimal = float(fields[8])
    except ValueError:
        raise ScenError(f"optimal length {fields[8]!r} is not a number", file=source,
                        line=n) from None
    bucket, w, h, sx, sy, gx, gy = vals
    if w < 1 or h < 1:
        raise ScenError(f"map size {w}x{h} is not positive", file=source, line=n)
    for what, x, y in (("start", sx, sy), ("goal", gx, gy)):
        if not (0 <= x < w and 0 <= y < h):
            raise ScenError(f"{what} x={x}, y={y} lies outside the {w}x{h} map", file=source,
                            line=n)
    if not optimal >= 0 or optimal == float("inf"):
        raise ScenError(f"optimal length {fields[8]} is not a non-negative number",
                        file=source, line=n)
    return Instance(index, bucket, fields[1], w, h, (sy, sx), (gy, gx), optimal, n)


def read_scen(path):
    """The instances of the scenario file at ``path``; ScenError when unreadable or malformed."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError:
        raise ScenError("not a scenario file (bytes that are not UTF-8)", file=str(path)) \
            from None
    except OSError as e:
        raise ScenError(f"cannot read scenario: {e.strerror or e}", file=str(path)) from None
    return parse_scen(text, str(path))


def check_fits(inst, mapdata, source):
    """ScenError unless the instance's size matches the map and its start and goal are free."""
    h, w = mapdata.shape
    if (inst.height, inst.width) != (h, w):
        raise ScenError(f"instance says the map {inst.map} is {inst.width}x{inst.height} "
                        f"(width x height), it is {w}x{h}", file=source, line=inst.line)
    for what, (r, c) in (("start", inst.start), ("goal", inst.goal)):
        if not mapdata.free[r, c]:
            raise ScenError(f"{what} x={c}, y={r} is an obstacle of {inst.map}", file=source,
                            line=inst.line)


def format_scen(instances):
    """Scenario file text of ``instances`` (tab-separated, optimal lengths to 8 decimals)."""
    lines = ["version 1"]
    for i in instances:
        lines.append("\t".join(str(v) for v in (i.bucket, i.map, i.width, i.height, i.start[1],
                                                i.start[0], i.goal[1], i.goal[0]))
                     + f"\t{i.optimal:.8f}")
    return "\n".join(lines) + "\n"
