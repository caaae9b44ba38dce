import os
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from pursuit_physics.cli import main
from pursuit_physics.constants import WALL_RADIUS
from pursuit_physics.maps import (
    MAX_CELLS,
    MAX_FILE_BYTES,
    Map,
    MapError,
    MapWarning,
    bundled_maps,
    load_map,
    maps_dir,
    wall_distance,
)

BAD = Path(__file__).parent / "data" / "bad_maps"

# file -> the place its error must name (line:column for ASCII, key path for YAML)
BAD_MAPS = {
    "unknown_char.txt": ":3:7: unknown cell character 'x'",
    "ragged_row.txt": ":2:5: ragged row",
    "blank_line_inside.txt": ":2:3: ragged row",
    "empty.txt": ": empty map file",
    "binary.txt": ": binary content",
    "latin1.txt": ": not UTF-8",
    "too_few_free.txt": ": only 1 free cell",
    "unreachable_spawn.txt": ": spawn: pursuer cells",
    "unknown_key.yaml": ": bloks: unknown key; did you mean 'blocks'?",
    "negative_size.yaml": ": size[1]: expected a positive whole number",
    "nonnumeric_size.yaml": ": size[0]: expected a number",
    "block_outside.yaml": ": blocks[1]: block [8, 8, 5, 1] lies outside",
    "block_not_number.yaml": ": blocks[0][3]: expected a number",
    "syntax_error.yaml": ":4:8: YAML syntax error",
    "missing_size.yaml": ": size: required key is missing",
    "spawn_unknown_agent.yaml": ": spawn.persuer: unknown key; did you mean 'pursuer'?",
    "top_level_list.yaml": ": expected a mapping",
    "polyline_one_point.yaml": ": walls[0]: a polyline needs at least 2 points",
    "unreachable_spawn.yaml": ": spawn: pursuer cells",
    "ros_missing_image.yaml": ": image: no such image file",
    "ros_thresholds.yaml": ": free_thresh/occupied_thresh",
    "ros_negative_resolution.yaml": ": resolution: must be positive",
    "ros_corrupt_image.yaml": ": image:",
    "ros_unknown_key.yaml": ": negat: unknown key; did you mean 'negate'?",
    "corrupt.pgm": ": unknown map format '.pgm'",
    "truncated.png": ": unknown map format '.png'",
    "huge_header.png": ": unknown map format '.png'",
    "bom_only.txt": ": empty map file",
    "yaml_tag.yaml": ":1:7: YAML tags such as 'tag:yaml.org,2002:int' are not allowed",
    "yaml_timestamp_tag.yaml": ":2:7: YAML tags such as 'tag:yaml.org,2002:timestamp' are not allowed",
    "huge_integer.yaml": ": size[0]: number too large (401 digits)",
    "integer_too_long.yaml": ": unreadable YAML value",
    "huge_float.yaml": ": walls[0][1][1]: expected a finite number of moderate size",
    "deep_nesting.yaml": ": YAML nested deeper than 16 levels",
    "alias_bomb.yaml": ": YAML aliases expand to more than",
    "recursive_alias.yaml": ": a YAML alias refers to a collection that contains it",
    "name_newline.yaml": ": name: expected one line of printable text",
    "ros_truncated_png.yaml": ": image: ",
    "ros_pixel_bomb.yaml": ": image: ",
}


def test_corpus_is_complete():
    assert set(BAD_MAPS) == {p.name for p in BAD.iterdir()}
    assert len(BAD_MAPS) >= 15


@pytest.mark.parametrize("name", sorted(BAD_MAPS))
def test_bad_map_raises_map_error_naming_file_and_place(name):
    path = BAD / name
    with pytest.raises(MapError) as info:
        load_map(path)
    message = str(info.value)
    assert message.startswith(str(path)), message
    assert BAD_MAPS[name] in message, message
    assert "\n" not in message


@pytest.mark.parametrize("name", sorted(BAD_MAPS))
def test_map_check_exits_1_with_one_line(name, capsys):
    assert main(["map", "check", str(BAD / name)]) == 1
    out = capsys.readouterr()
    assert out.out == ""
    lines = out.err.strip().splitlines()
    assert len(lines) == 1, out.err
    assert str(BAD / name) in lines[0]
    assert "Traceback" not in out.err


@pytest.mark.slow
def test_map_check_subprocess_no_traceback():
    proc = subprocess.run(
        [sys.executable, "-m", "pursuit_physics.cli", "map", "check", str(BAD / "ros_corrupt_image.yaml")],
        capture_output=True,
        text=True,
        check=False,
    )
    assert proc.returncode == 1
    assert proc.stderr.count("\n") == 1 and "Traceback" not in proc.stderr


def test_map_check_prints_summary(capsys):
    assert main(["map", "check", "paper"]) == 0
    out = capsys.readouterr().out.strip()
    assert out == "paper: 20x20 cells, 300 free, 16 wall segments, spawn cells: 300 pursuer / 300 evader"


def test_bundled_maps_listed_and_load():
    names = bundled_maps()
    assert {"paper", "open", "rooms", "maze", "floorplan"} <= set(names)
    for name in names:
        game_map = load_map(name)
        assert isinstance(game_map, Map)
        assert game_map.occupancy.shape == (game_map.width, game_map.height)
        assert game_map.walls.shape[1:] == (2, 2)
        for agent in ("pursuer", "evader"):
            assert game_map.spawn[agent]
            assert not any(game_map.occupancy[c] for c in game_map.spawn[agent])


def test_paper_txt_and_yaml_agree():
    a = load_map(maps_dir() / "paper.txt")
    b = load_map(maps_dir() / "paper.yaml")
    assert (a.occupancy == b.occupancy).all()
    expected = np.zeros((20, 20), dtype=bool)
    for x0 in (0, 10):
        for y0 in (0, 10):
            expected[x0 : x0 + 5, y0 : y0 + 5] = True
    assert (a.occupancy == expected).all()
    assert sorted(map(tuple, a.walls.reshape(-1, 4).tolist())) == sorted(map(tuple, b.walls.reshape(-1, 4).tolist()))


def test_ascii_rows_top_first_and_segments_merge(tmp_path):
    path = tmp_path / "m.txt"
    path.write_text("P..\n.##\nE##\n")
    m = load_map(path)
    assert m.width == 3 and m.height == 3
    assert m.occupancy[1, 0] and m.occupancy[2, 1] and not m.occupancy[0, 0]
    assert m.spawn["pursuer"] == [(0, 2)] and m.spawn["evader"] == [(0, 0)]
    # The 2x2 block touches the border on two sides: two inner edges, each one merged segment.
    assert len(m.walls) == 4 + 2
    inner = {tuple(np.round(s.ravel(), 6)) for s in m.walls[4:]}
    assert inner == {(1.0, 2.0, 3.0, 2.0), (1.0, 0.0, 1.0, 2.0)}


def test_no_internal_edges_between_adjacent_wall_cells(tmp_path):
    path = tmp_path / "m.txt"
    path.write_text("......\n.####.\n.####.\n......\n")
    m = load_map(path)
    assert len(m.walls) == 4 + 4  # a 4x2 block: four merged sides


def test_yaml_walls_and_spawn(tmp_path):
    path = tmp_path / "m.yaml"
    path.write_text(
        "size: [10, 8]\nwalls:\n  - [[2, 2], [8, 6]]\nspawn:\n  pursuer: [[0, 0, 2, 2]]\n  evader: [[8, 6, 2, 2]]\n"
    )
    m = load_map(path)
    assert (m.width, m.height) == (10, 8)
    assert len(m.walls) == 5
    assert sorted(m.spawn["pursuer"]) == [(0, 0), (0, 1), (1, 0), (1, 1)]
    # the diagonal wall passes through cell (5, 4)'s centre region: not free for a robot there
    assert m.occupancy[5, 4] and not m.occupancy[0, 7]


def test_pockets_dropped_with_warning(tmp_path):
    path = tmp_path / "m.txt"
    path.write_text("....#..\n....#..\n....###\n.......\n")
    with pytest.warns(MapWarning, match="pocket"):
        m = load_map(path)
    assert (5, 3) not in m.spawn["pursuer"] and (0, 0) in m.spawn["pursuer"]


def test_no_warning_without_pockets():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        load_map("paper")


def test_unknown_bundled_name_suggests():
    with pytest.raises(MapError, match="did you mean 'paper'"):
        load_map("papr")


def test_missing_file():
    with pytest.raises(MapError, match="no such map file"):
        load_map("does/not/exist.txt")


def test_ros_map_grid_and_meta():
    m = load_map("floorplan")
    assert (m.width, m.height) == (20, 16)  # 200 x 160 px, 20 cells along the longer side
    assert m.meta["resolution"] == 0.05
    assert m.occupancy[:, 0].all() and m.occupancy[0, :].all()  # the border walls
    assert m.occupancy[19, 0]  # the unknown corner counts as a wall


def test_ros_grid_override(tmp_path):
    (tmp_path / "f.yaml").write_text(
        f"image: {maps_dir() / 'floorplan.pgm'}\nresolution: 0.05\norigin: [0, 0, 0]\ngrid: [10, 8]\n"
    )
    with pytest.warns(MapWarning):  # at 10 x 8 cells the doors close off the hall's pockets
        m = load_map(tmp_path / "f.yaml")
    assert (m.width, m.height) == (10, 8)


def test_content_hash_and_clearance():
    a, b = load_map("paper"), load_map(maps_dir() / "paper.yaml")
    assert a.content_hash() == b.content_hash()
    fat = a.with_clearance(0.35)  # with the walls' half-thickness: 0.45 < 0.5
    assert fat.occupancy.sum() == a.occupancy.sum()  # cell centres are 0.5 from grid walls
    assert load_map("maze").content_hash() != a.content_hash()


# --------------------------------------------------------------------------- hostile files


def _fifo(tmp_path: Path) -> Path:
    path = tmp_path / "pipe.txt"
    os.mkfifo(path)
    return path


def test_named_pipe_is_refused_without_blocking(tmp_path):
    path = _fifo(tmp_path)
    with pytest.raises(MapError, match="is a named pipe, not a map file"):
        load_map(path)


def test_link_to_a_device_is_refused(tmp_path):
    path = tmp_path / "zero.txt"
    path.symlink_to("/dev/zero")
    with pytest.raises(MapError, match="is a character device"):
        load_map(path)


def test_oversized_file_is_refused_before_reading(tmp_path):
    path = tmp_path / "big.txt"
    with open(path, "wb") as f:
        f.truncate(MAX_FILE_BYTES + 1)  # sparse: costs no disk
    with pytest.raises(MapError, match=f"more than the map file limit of {MAX_FILE_BYTES} bytes"):
        load_map(path)


def test_map_larger_than_the_limit_is_refused(tmp_path):
    path = tmp_path / "wide.txt"
    path.write_text("." * (MAX_CELLS + 1) + "\n" + "." * (MAX_CELLS + 1) + "\n")
    with pytest.raises(MapError, match=f"exceeds {MAX_CELLS} per side"):
        load_map(path)
    (tmp_path / "wide.yaml").write_text(f"size: [{MAX_CELLS + 1}, 4]\n")
    with pytest.raises(MapError, match=r"size\[0\]: 1001 cells exceed the limit of 1000"):
        load_map(tmp_path / "wide.yaml")


def test_file_name_with_a_newline_gives_one_line(tmp_path):
    path = tmp_path / "two\nlines.txt"
    path.write_text("x.\n..\n")
    with pytest.raises(MapError) as info:
        load_map(path)
    assert "\n" not in str(info.value) and "two\\nlines" in str(info.value)
    path.write_text("..\n..\n")
    assert "\n" not in load_map(path).summary()


def test_yaml_aliases_within_bounds_are_fine(tmp_path):
    path = tmp_path / "alias.yaml"
    path.write_text("size: [10, 10]\nblocks: [&b [2, 2, 2, 2], *b, [6, 6, 1, 1]]\n")
    m = load_map(path)
    assert m.solid[2:4, 2:4].all() and m.solid[6, 6]


def test_large_random_map_loads_and_matches_brute_force(tmp_path):
    """A 300 x 300 map (a MemoryError before the loader was linear) loads, and its occupancy and
    regions equal the brute-force definitions on a smaller random map with diagonal walls."""
    rng = np.random.default_rng(3)
    grid = rng.choice(list("#."), size=(300, 300), p=[0.3, 0.7])
    (tmp_path / "big.txt").write_text("\n".join("".join(r) for r in grid) + "\n")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", MapWarning)
        big = load_map(tmp_path / "big.txt")
    assert (big.width, big.height) == (300, 300)
    assert (big.solid == (grid[::-1].T == "#")).all()

    points = rng.uniform(0, 30, size=(12, 2)).round(2).tolist()
    (tmp_path / "diag.yaml").write_text(f"size: [30, 30]\nwalls: [{points}]\nblocks: [[3.3, 4.1, 2.5, 1.7]]\n")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", MapWarning)
        m = load_map(tmp_path / "diag.yaml")
    cx, cy = np.meshgrid(np.arange(30) + 0.5, np.arange(30) + 0.5, indexing="ij")
    brute = m.solid | (wall_distance(np.stack([cx, cy], -1), m.walls) < m.clearance + WALL_RADIUS - 1e-9)
    assert (m.occupancy == brute).all()
    # every spawn cell is free and in one 4-connected region (flood fill from the first)
    free = ~m.occupancy
    seen = {m.spawn["pursuer"][0]}
    todo = list(seen)
    while todo:
        x, y = todo.pop()
        for n in ((x + 1, y), (x - 1, y), (x, y + 1), (x, y - 1)):
            if 0 <= n[0] < 30 and 0 <= n[1] < 30 and free[n] and n not in seen:
                seen.add(n)
                todo.append(n)
    assert set(m.spawn["pursuer"]) == seen


# Fragments a hostile or broken map file is made of: YAML syntax, tags, anchors, numbers, cells.
_FRAGMENTS = st.sampled_from(
    [
        "size",
        "walls",
        "blocks",
        "spawn",
        "name",
        "image",
        "resolution",
        "origin",
        "pursuer",
        "evader",
        ":",
        ": ",
        "\n",
        "  ",
        "- ",
        "[",
        "]",
        "{",
        "}",
        ",",
        "&a ",
        "*a",
        "&b ",
        "*b",
        "!!int ",
        "!!float ",
        "!!timestamp ",
        "!!bool ",
        "!!binary ",
        "!x ",
        "? ",
        "<<: ",
        "'",
        '"',
        "|",
        ">",
        "#",
        ".",
        "P",
        "E",
        "0",
        "1",
        "20",
        "-3",
        "1e400",
        "0x1F",
        "1_000",
        "12:30",
        "2001-12-14",
        ".inf",
        ".nan",
        "~",
        "null",
        "true",
        "9" * 30,
        "\ufeff",
        "\t",
        "\r",
        "\x00",
        "é",
        "\u2028",
    ]
)


@settings(max_examples=300, deadline=2000, suppress_health_check=[HealthCheck.too_slow])
@given(
    parts=st.lists(_FRAGMENTS, max_size=60),
    raw=st.binary(max_size=64),
    use_raw=st.booleans(),
    suffix=st.sampled_from([".txt", ".yaml"]),
)
def test_fuzzed_files_give_a_map_or_a_map_error(tmp_path_factory, parts, raw, use_raw, suffix):
    path = tmp_path_factory.mktemp("fuzz") / f"m{suffix}"
    path.write_bytes(raw if use_raw else "".join(parts).encode("utf-8", "surrogatepass"))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", MapWarning)
        try:
            result = load_map(path)
        except MapError as exc:
            assert "\n" not in str(exc) and str(exc).startswith(str(path))
        else:
            assert isinstance(result, Map) and "\n" not in result.summary()


EXAMPLE_FORMAT = Path(__file__).resolve().parents[1] / "examples" / "custom_map_format.py"


def test_a_new_format_is_one_module_and_one_registration(tmp_path, monkeypatch):
    from pursuit_physics.maps import map_formats
    from pursuit_physics.plugins import add_plugins

    monkeypatch.setenv("PURSUIT_PHYSICS_PLUGINS", "")  # add_plugins adds to it: restored after the test
    grid = tmp_path / "corridor.csv"
    grid.write_text("0,0,0,0\n1,1,0,1\n0,0,0,0\n")
    with pytest.raises(MapError, match="unknown map format '.csv'"):
        load_map(grid)
    add_plugins([str(EXAMPLE_FORMAT)])
    assert "csv_grid" in [f.name for f in map_formats()]
    game_map = load_map(grid)
    assert (game_map.width, game_map.height) == (4, 3)
    assert game_map.solid[:, 1].tolist() == [True, True, False, True]  # the middle row, y = 1
    (tmp_path / "bad.csv").write_text("0,0\n0,2\n")
    with pytest.raises(MapError, match=r"bad.csv:2:2: expected 0 or 1, got '2'"):
        load_map(tmp_path / "bad.csv")
    from pursuit_physics import PursuitEvasionEnv

    env = PursuitEvasionEnv(map=str(grid))
    obs, _ = env.reset(seed=0)
    assert set(obs) == {"pursuer_0", "evader_0"}


def _raising_reader(source, robot_radius):
    return source.text.split()[7]  # a plugin's bug: an IndexError


def test_a_plugin_format_that_raises_or_returns_no_map_is_a_one_line_error(tmp_path, capsys):
    from pursuit_physics.maps import register_map_format

    register_map_format("raising_test", (".raises",), _raising_reader)
    register_map_format("no_map_test", (".nomap",), lambda source, robot_radius: {"walls": []})
    (tmp_path / "a.raises").write_text("x\n")
    (tmp_path / "a.nomap").write_text("x\n")
    line = _raising_reader.__code__.co_firstlineno + 1
    assert main(["map", "check", str(tmp_path / "a.raises")]) == 1
    err = capsys.readouterr().err.strip()
    assert err == (
        f"pursuit-physics: error: {tmp_path / 'a.raises'}: map format 'raising_test': read raised "
        f"IndexError: list index out of range ({__file__}:{line})"
    )
    assert main(["train", "--map", str(tmp_path / "a.nomap"), "--episodes", "2", "--out", str(tmp_path / "r")]) == 1
    err = capsys.readouterr().err.strip()
    assert err.endswith("a.nomap: map format 'no_map_test': read returned dict, not a Map") and "\n" not in err
    assert not (tmp_path / "r").exists()


def test_formats_sharing_a_suffix_are_told_apart_by_content(tmp_path):
    from pursuit_physics.maps import map_formats

    yaml_formats = [f.name for f in map_formats() if ".yaml" in f.suffixes]
    assert sorted(yaml_formats) == ["ros", "yaml"]
    assert load_map("floorplan").meta["resolution"] > 0  # a ROS file: it names an image
    assert load_map(maps_dir() / "paper.yaml").meta == {}  # a plain YAML map
    (tmp_path / "list.yaml").write_text("- 1\n- 2\n")
    with pytest.raises(MapError, match="list.yaml: expected a mapping of keys at the top level"):
        load_map(tmp_path / "list.yaml")


@pytest.mark.slow
def test_custom_map_format_example_runs():
    proc = subprocess.run([sys.executable, str(EXAMPLE_FORMAT)], capture_output=True, text=True, check=False)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith("blocks: 8x6 cells, 42 free")
