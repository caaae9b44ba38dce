import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

from pursuit_physics.cli import main
from pursuit_physics.maps import Map, MapError, MapWarning, bundled_maps, load_map, maps_dir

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
