"""pursuit-physics report: one self-contained HTML page, for a run and for a sweep."""

import base64
import io
import re

import pytest
from PIL import Image

from pursuit_physics.cli import main

TINY = ["--map", "small", "--envs", "8", "--max-steps", "60", "--lr", "0.1", "--quiet"]


def _embedded(page: str) -> list[Image.Image]:
    """Every embedded picture of a page, decoded (an undecodable one raises)."""
    images = []
    for mime, data in re.findall(r"src='data:(image/[a-z]+);base64,([A-Za-z0-9+/=]+)'", page):
        image = Image.open(io.BytesIO(base64.b64decode(data, validate=True)))
        image.load()
        assert image.get_format_mimetype() == mime
        images.append(image)
    return images


def _self_contained(page: str) -> None:
    assert not re.search(r"https?://|//[a-z0-9.-]+\.[a-z]{2,}/", page), "an external address"
    assert "<script" not in page and "<link" not in page and "@import" not in page and "url(" not in page
    sources = re.findall(r"src='([^']*)'", page) + re.findall(r'src="([^"]*)"', page)
    assert sources and all(s.startswith("data:") for s in sources)


@pytest.mark.slow
def test_the_report_of_a_run_is_one_self_contained_page(tmp_path, capsys):
    run = tmp_path / "run"
    assert main(["train", *TINY, "--evader-policy", "random", "--episodes", "120", "--out", str(run)]) == 0
    assert f"report: pursuit-physics report {run}" in capsys.readouterr().out  # the job says how
    assert main(["eval", str(run), "--episodes", "16"]) == 0
    printed = capsys.readouterr().out
    assert main(["eval", str(run), "--episodes", "12", "--epsilon", "0.2"]) == 0
    assert main(["report", str(run), "--quiet"]) == 0
    page = (run / "report.html").read_text(encoding="utf-8")
    # the settings by group, only those a Q-learning run reads (none of PPO's, no frozen_epsilon)
    for group in ("map and game", "learner", "run"):
        assert f"<h3>{group}</h3>" in page
    text = re.sub(r"data:[a-z/]+;base64,[A-Za-z0-9+/=]+", "", page)  # the pictures' bytes spell anything
    assert "PPO" not in text and "ppo_lr" not in text and "frozen_epsilon" not in text and "lidar_rays" not in text
    assert "<td class='name'>lr</td><td class='name'>0.1</td>" in page
    # both evaluations, labelled, with the numbers as eval printed them
    assert "<h3>episodes 16</h3>" in page and "<h3>episodes 12, epsilon 0.2</h3>" in page
    row = next(line for line in printed.splitlines() if line.startswith("| random | random |"))
    cells = [c.strip() for c in row.strip("|").split("|")]
    names = "".join(f"<td class='name'>{c}</td>" for c in cells[:2])
    assert names + "".join(f"<td>{c}</td>" for c in cells[2:]) in page
    _self_contained(page)
    images = _embedded(page)
    assert [i.format for i in images].count("PNG") == 3 and [i.format for i in images].count("GIF") == 1
    assert getattr(images[-1], "n_frames", 1) > 1  # the capture is an animation
    for heading in ("Settings", "Learning curves", "Evaluation", "An episode"):
        assert f"<h2>{heading}</h2>" in page
    assert "<td class='name'>learned</td><td class='name'>random</td>" in page


@pytest.mark.slow
def test_the_report_of_a_sweep_has_its_grid_summary_and_bands(tmp_path, capsys):
    sweep = tmp_path / "sweep"
    grid = [*TINY, "--episodes", "60", "--seeds", "0-1", "--eval-episodes", "8", "--lr", "0.05,0.2"]
    assert main(["sweep", "--out", str(sweep), *grid, "--parallel", "2"]) == 0
    assert f"report: pursuit-physics report {sweep}" in capsys.readouterr().out
    out = tmp_path / "elsewhere" / "sweep.html"
    assert main(["report", str(sweep), "--out", str(out), "--quiet"]) == 0
    page = out.read_text(encoding="utf-8")
    _self_contained(page)
    assert len(_embedded(page)) == 2  # returns and steps, with bands
    assert "<td class='name'>lr</td><td class='name'>0.05, 0.2</td>" in page
    assert page.count("<h3>") == 2 and "95% Student-t interval" in page


def test_a_bad_folder_is_a_one_line_error(tmp_path, capsys):
    assert main(["report", str(tmp_path / "nothing")]) == 2
    assert main(["report", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and "no such run or sweep folder" in err[0] and "neither a run folder" in err[1]


def test_the_paper_game_is_recognized_for_the_logged_runs_line(tmp_path):
    """A sweep's steps figure draws the paper's logged run only over trials that play the paper's game."""
    from types import SimpleNamespace

    from pursuit_physics.learning import TrainConfig, train
    from pursuit_physics.plots import _paper_game_episodes

    def trial(name, **settings):
        folder = tmp_path / name
        train(TrainConfig.make(episodes=2, envs=2, **settings), folder, progress=False)
        return SimpleNamespace(folder=folder)

    paper = [trial("a", map="paper", seed=0), trial("b", map="paper", seed=1)]
    assert _paper_game_episodes(paper) == 2
    assert _paper_game_episodes([*paper, trial("c", map="small")]) == 0
    assert _paper_game_episodes([trial("d", map="paper", max_steps=500)]) == 0
    assert _paper_game_episodes([trial("e", map="paper", evader_policy="random")]) == 0
    assert _paper_game_episodes([SimpleNamespace(folder=tmp_path / "not-yet")]) == 0  # nothing started
    # a sweep under way: its trials not yet started draw no band and do not hide the line
    assert _paper_game_episodes([*paper, SimpleNamespace(folder=tmp_path / "not-yet")]) == 2
