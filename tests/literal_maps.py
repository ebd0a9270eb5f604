"""Tiny literal maps that tests in several folders share (ASCII: ``.`` free, ``#`` blocked)."""

# a 9 x 9 maze of rooms and corridors with one dead end: the compiler's, the mismatch and the
# sweep tests' map
ROOMLET = """\
.....#...
.##..#...
.#...#.#.
.#.###.#.
...#.....
##.#.###.
...#...#.
.#####.#.
.......#.
"""
