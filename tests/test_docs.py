"""The docs: one home page (the README), figures that agree with their data, and today's figures only."""

import re
import shutil
from pathlib import Path

import pytest

from pursuit_physics.analysis import docs

ROOT = Path(__file__).resolve().parent.parent


def _hooks():
    import importlib.util

    spec = importlib.util.spec_from_file_location("mkdocs_hooks", ROOT / "mkdocs_hooks.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_sites_home_page_is_the_readme():
    index = (ROOT / "docs" / "index.md").read_text(encoding="utf-8")
    assert index == '--8<-- "README.md"\n'  # no second copy to drift
    home = _hooks().included(index, ROOT)
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    assert home == readme.replace("](docs/", "](").replace("](CHANGELOG.md", "](changelog.md")
    for link in re.findall(r"\]\(([^)#]+)", home):  # every link works on the site
        if not link.startswith("http"):
            assert (ROOT / "docs" / link).is_file(), link


def test_every_marked_figure_agrees_with_its_data():
    assert docs.check(ROOT) == []
    assert sum(len(docs.figures(p)) for p in docs.pages(ROOT)) >= 7


@pytest.fixture
def copy(tmp_path):
    shutil.copy(ROOT / "README.md", tmp_path / "README.md")
    shutil.copytree(ROOT / "docs", tmp_path / "docs", ignore=shutil.ignore_patterns("*.png", "*.gif"))
    return tmp_path


def test_a_changed_number_in_a_data_file_fails_naming_the_page_and_the_table(copy, capsys):
    data = copy / "docs" / "data" / "quickstart" / "eval.json"
    data.write_text(data.read_text().replace('"median_steps": 15.0', '"median_steps": 14.0', 1))
    assert docs.main(["--check", "--root", str(copy)]) == 1
    err = capsys.readouterr().err
    assert "README.md:" in err and "eval-table quickstart: differs from its data" in err
    assert "eval quickstart learned random median_steps: differs" in err
    assert docs.main(["--write", "--root", str(copy)]) == 0  # the pages follow the data
    assert "README.md" in capsys.readouterr().out
    assert docs.check(copy) == []
    assert "| learned | random | 200 | 100% | 14 (15-16) |" in (copy / "README.md").read_text()
    assert (
        "a median <!-- data: eval quickstart learned random median_steps -->14<!-- /data --> steps"
        in (copy / "README.md").read_text()
    )


def test_a_missing_data_file_or_generator_is_named(copy):
    readme = copy / "README.md"
    readme.write_text(
        readme.read_text() + "\n<!-- data: eval nowhere learned random median_steps -->1<!-- /data -->\n"
        "<!-- data: no-such-generator -->x<!-- /data -->\n"
    )
    problems = docs.check(copy)
    assert any("docs/data/nowhere/eval.json: no such data file" in p for p in problems), problems
    assert any("no data generator 'no-such-generator'" in p for p in problems), problems


def test_pages_state_todays_figures_on_named_machines():
    history_only = ["18 min 44 s", "physics worker"]
    for page in docs.pages(ROOT):
        text = page.read_text(encoding="utf-8")
        for phrase in history_only:
            assert phrase not in text, f"{page.name}: {phrase!r} belongs in CHANGELOG.md"
        assert "this machine" not in text.lower(), f"{page.name}: name the machine"
        if page.name != "physics.md":
            assert "gear" not in text.lower(), f"{page.name}: the gear drive is history (physics.md, CHANGELOG.md)"


def test_the_arms_table_is_made_from_per_trial_figures(copy):
    import json

    trial = {"median_steps_late": 70.0, "capture_rate_late": 0.99, "late_stretches": 0}
    data = {"limit": 999.0, "paper": True, "arms": {"tracker": [trial, {**trial, "median_steps_late": 76.0}]}}
    (copy / "docs" / "data" / "arms.json").write_text(json.dumps(data))
    page = copy / "docs" / "arms.md"
    page.write_text("# Arms\n\n<!-- data: arms-table arms.json -->\n| stale |\n<!-- /data -->\n")
    assert any("docs/arms.md:3: arms-table arms.json: differs" in p for p in docs.check(copy))
    docs.write(copy)
    text = page.read_text()
    assert "| median steps, training episodes 40-100% | 85 | 73.0 (34.9 to 111.1) |" in text
    assert "| captured, training episodes 40-100% | 96% | 99.0% (99.0 to 99.0) |" in text
    assert docs.check(copy) == []


def test_the_paper_table_is_made_from_a_sweeps_summary_and_the_grid_runs(copy):
    import json

    def row(metric, mean, low, high, **more):
        return {"metric": metric, "mean": mean, "ci": [low, high], **more}

    training = [
        row("median_steps_early", 492.2, 479.3, 505.1),
        row("median_steps_late", 182.8, 168.4, 197.2),
        row("capture_rate_early", 0.686, 0.680, 0.693),
        row("capture_rate_late", 0.883, 0.845, 0.922),
    ]
    metrics = [row("capture_rate", 0.302, 0.157, 0.447, pursuer="learned", evader="learned")]
    summary = {"settings": [{"seeds": [0, 1, 2], "training": training, "metrics": metrics}]}
    folder = copy / "docs" / "data" / "seeds-test"
    folder.mkdir(parents=True)
    (folder / "summary.json").write_text(json.dumps(summary))
    for seed, late in enumerate((100.0, 112.0)):
        grid = {"median_steps_early": 420.0, "median_steps_late": late, "capture_early": 0.72, "capture_late": 0.93}
        (folder / f"grid-{seed}.json").write_text("training...\n" + json.dumps(grid) + "\n")
    page = copy / "docs" / "seeds.md"
    page.write_text("# Seeds\n\n<!-- data: paper-table seeds-test -->\n| stale |\n<!-- /data -->\n")
    assert any("docs/seeds.md:3: paper-table seeds-test: differs" in p for p in docs.check(copy))
    docs.write(copy)
    text = page.read_text()
    assert "| | paper's logged run | plain grid, no physics (2 seeds) | ours, physics (3 seeds) |" in text
    assert "| median steps, episodes 40k-100k | 85 | 106.0 (29.8 to 182.2) | 182.8 (168.4 to 197.2) |" in text
    assert "| eval, learned pursuer vs learned evader: captured | | | 30.2% (15.7 to 44.7) |" in text
    assert docs.check(copy) == []
    (folder / "grid-1.json").write_text("not json")
    assert any("grid-1.json: not an output of grid_paper_run" in p for p in docs.check(copy))


def test_the_trackers_cost_table_follows_the_benchmarks_data(copy):
    import json

    data = copy / "docs" / "data" / "bench" / "bench.json"
    figures = json.loads(data.read_text())
    histogram = next(r for r in figures["tracking"]["trackers"] if r["tracker"] == "histogram")
    histogram["trainer_k64_over_no_tracker"] = 0.91
    data.write_text(json.dumps(figures))
    assert any("docs/tracking.md" in p and "tracking-cost bench: differs" in p for p in docs.check(copy))
    docs.write(copy)
    assert "env-steps/s | 0.91 |" in (copy / "docs" / "tracking.md").read_text()
    del figures["tracking"]
    data.write_text(json.dumps(figures))
    assert any("bench.json: no tracking figures" in p for p in docs.check(copy))


def _arms_data(copy):
    import json

    trial = {"median_steps_late": 70.0, "capture_rate_late": 0.99, "late_stretches": 0, "pair_deadlocks": 0.1}
    trial["tenth_medians"] = [300.0, 250.0, 200.0, 150.0, 120.0, 100.0, 80.0, 70.0, 66.0, 60.0]
    other = {**trial, "tenth_medians": [310.0, 240.0, 210.0, 140.0, 110.0, 90.0, 85.0, 75.0, 57.0, 64.0]}
    two = [trial, {**other, "median_steps_late": 76.0, "late_stretches": 2}]
    grid = {"median_steps_early": 420.0, "median_steps_late": 100.0, "capture_rate_late": 0.93}
    data = {
        "limit": 999.0,
        "paper": True,
        "arms": {"paper-tracker, tracker-histogram": two},
        "grid": {"paper": [grid, {**grid, "median_steps_late": 112.0}]},
    }
    (copy / "docs" / "data" / "arms.json").write_text(json.dumps(data))


def test_the_arms_summary_puts_each_arm_on_a_row_beside_the_paper_and_the_goals(copy):
    _arms_data(copy)
    page = copy / "docs" / "arms.md"
    page.write_text(
        "# Arms\n\n<!-- data: arms-summary arms.json paper-tracker-tracker-histogram grid-paper -->\n| stale |\n"
        "<!-- /data -->\n\nlate median <!-- data: arms-figure arms.json paper-tracker-tracker-histogram "
        "median_steps_late -->0<!-- /data -->, seeds <!-- data: arms-figure arms.json paper-tracker-tracker-histogram "
        "late_stretches seeds -->0<!-- /data -->, <!-- data: arms-figure arms.json grid-paper median_steps_late mean "
        "paper-tracker-tracker-histogram -->0<!-- /data --> steps more\n"
    )
    docs.write(copy)
    text = page.read_text()
    assert "| the paper's logged run (one run) | 85 | 96% | 295 |  |  |" in text
    assert "| physics, histogram tracker on both sides (2 seeds) | 73.0 (34.9 to 111.1) | 99.0% | |" not in text
    assert "| physics, histogram tracker on both sides (2 seeds) | 73.0 (34.9 to 111.1) | 99.0% |  | 10.0% |" in text
    assert "| plain grid (no physics), the paper's state (2 seeds) | 106.0 (29.8 to 182.2) | 93.0% | 420.0 |" in text
    goals = "| at most 70 | at least 98% |  | at most 20% | none |"
    assert f"| goal, a reproduction that beats the logged run {goals}" in text
    assert "paper-tracker-tracker-histogram median_steps_late -->73.0<" in text
    assert "late_stretches seeds -->0, 2<" in text
    assert "paper-tracker-tracker-histogram -->33<!-- /data --> steps" in text
    assert docs.check(copy) == []
    page.write_text("<!-- data: arms-summary arms.json no-such-arm -->x<!-- /data -->\n")
    problems = docs.check(copy)
    assert any("docs/data/arms.json: no arm 'no-such-arm'" in p and "docs/arms.md:1" in p for p in problems), problems


def test_an_eval_table_is_fenced_a_pages_table_or_its_learned_rows(copy):
    page = copy / "docs" / "evals.md"
    forms = ["fenced", "markdown", "learned"]
    page.write_text("".join(f"<!-- data: eval-table quickstart {form} -->\nx\n<!-- /data -->\n" for form in forms))
    docs.write(copy)
    fenced, markdown, learned = (f.text for f in docs.figures(page))
    assert fenced.strip().startswith("```") and not markdown.strip().startswith("```")
    assert markdown.strip() == fenced.strip().strip("`").strip()
    rows = [r for r in learned.splitlines()[3:] if r]
    assert rows and all("learned" in r.split("|")[1] + r.split("|")[2] for r in rows)
    assert len(rows) < len(markdown.strip().splitlines()) - 2
    page.write_text("<!-- data: eval-table quickstart sideways -->x<!-- /data -->\n")
    assert any("eval-table form 'sideways'" in p for p in docs.check(copy))


def test_an_arms_figure_picks_a_seed_and_the_tenths_give_their_range_over_seeds(copy):
    _arms_data(copy)
    page = copy / "docs" / "arms.md"
    arm = "arms.json paper-tracker-tracker-histogram"
    page.write_text(
        f"<!-- data: arms-figure {arm} median_steps_late seed-1 -->0<!-- /data -->, "
        f"<!-- data: arms-tenths {arm} 5 -->0<!-- /data -->, <!-- data: arms-tenths {arm} 7 9 -->0<!-- /data -->\n"
    )
    docs.write(copy)
    assert page.read_text().count("-->76.0<") == 1
    assert "-->90-100<" in page.read_text() and "-->57-75<" in page.read_text()
    page.write_text(f"<!-- data: arms-figure {arm} median_steps_late seed-7 -->0<!-- /data -->\n")
    assert any("has 2 trials, no seed-7" in p for p in docs.check(copy))


def test_no_line_starts_with_an_inline_figure():
    """Markdown takes a line that starts with an HTML comment for an HTML block: an inline figure
    there would end its paragraph (or list item) on the site. Its marker goes mid-line."""
    for page in docs.pages(ROOT):
        for number, line in enumerate(page.read_text(encoding="utf-8").splitlines(), 1):
            stripped = line.lstrip()
            inline = stripped.startswith("<!-- data:") and "<!-- /data -->" in stripped
            assert not inline, f"{page.name}:{number} starts with an inline figure"


def test_a_trials_training_windows_sit_beside_the_papers_logged_run(copy):
    import json

    _arms_data(copy)
    path = copy / "docs" / "data" / "arms.json"
    data = json.loads(path.read_text())
    first = data["arms"]["paper-tracker, tracker-histogram"][0]
    first |= {"episodes": 1000.0, "median_steps_early": 477.0, "capture_rate_early": 0.69}
    first |= {"median_pursuer_return_early": -344.0, "median_evader_return_early": 353.0}
    first |= {"median_pursuer_return_late": -59.0, "median_evader_return_late": 76.5, "late_stretches": 46.0}
    path.write_text(json.dumps(data))
    page = copy / "docs" / "arms.md"
    arm = "arms.json paper-tracker-tracker-histogram"
    page.write_text(
        f"<!-- data: arms-windows {arm} seed-0 -->\n<!-- /data -->\n"
        f"<!-- data: arms-tenths {arm} 8 seed-0 -->0<!-- /data -->, "
        f"<!-- data: arms-tenths {arm} 8 9 seed-1 -->0<!-- /data -->, "
        f"<!-- data: arms-figure {arm} late_stretches seed-0 -->0<!-- /data -->\n"
    )
    docs.write(copy)
    text = page.read_text()
    assert "| | episodes 0-400 | episodes 400-1,000 |" in text
    assert "| median steps, this run | 477 | 70 |" in text
    assert "| median steps, the paper's logged run | 295 | 85 |" in text
    assert "| captured within 999 steps, this run | 69% | 99% |" in text
    assert "| median returns (pursuer / evader), this run | -344 / +353 | -59 / +76.5 |" in text
    assert "-->66<" in text and "-->57-64<" in text
    assert "-->46<" in text  # a trial's count is a whole number
    page.write_text(f"<!-- data: arms-windows {arm} seed-1 -->\n<!-- /data -->\n")
    assert any("seed-1 lacks a window figure" in p for p in docs.check(copy))
    page.write_text(f"<!-- data: arms-windows {arm} one -->\n<!-- /data -->\n")
    assert any("expected a trial as seed-N, got 'one'" in p for p in docs.check(copy))


def test_a_benchmarks_table_and_figures_come_from_its_json(copy):
    import json

    from pursuit_physics.analysis import bench_tables

    margins = {"forward": 0.0, "turn_deg": 0.0, "arc": 0.0078, "wall": -0.019, "passed": 0, "robots": -0.183}
    rows = [
        {"iterations": 20, "substeps": 10, "us_per_game_action": 20.0, **margins},
        {"iterations": 5, "substeps": 10, "us_per_game_action": 11.8, **margins, "wall": -0.0496},
    ]
    (copy / "docs" / "data" / "physics.json").write_text(json.dumps({"settings": rows, "measured": {}}))
    page = copy / "docs" / "physics.md"
    page.write_text(
        "<!-- data: physics-table physics.json -->\n<!-- /data -->\n\n"
        "cost <!-- data: figure physics.json settings.1.us_per_game_action .2f settings.0.us_per_game_action -->"
        "0<!-- /data --> of the first, wall <!-- data: figure physics.json settings.1.wall +.4f -->0<!-- /data -->\n"
    )
    docs.write(copy)
    text = page.read_text()
    assert bench_tables.physics_table(rows) in text
    assert "| 5 x 10 | 11.8 us | 0.59 | 0.0000 | 0.000 | 0.0078 | -0.050 | 0 | -0.183 |" in text
    assert "-->0.59<" in text and "-->-0.0496<" in text
    page.write_text("<!-- data: figure physics.json settings.7.wall .1f -->0<!-- /data -->\n")
    assert any("no number at 'settings.7.wall'" in p for p in docs.check(copy))
    page.write_text("<!-- data: render-table physics.json -->\n<!-- /data -->\n")
    assert any("not benchmarks.bench_render --json's output" in p for p in docs.check(copy))


def test_an_exploit_table_is_made_from_a_runs_best_response_files(copy):
    import json

    folder = copy / "docs" / "data" / "run"
    folder.mkdir()
    row = {"capture_rate": 0.24, "median_steps": 999.0, "pursuer_return_mean": -734.5, "evader_return_mean": 726.7}
    best = {"capture_rate": 0.95, "median_steps": 40.5, "pursuer_return_mean": 45.0, "evader_return_mean": -40.0}
    result = {"episodes": 100000, "learned": row, "best_response": best}
    result["gain"] = {"return_mean": 779.5, "ci": [734.8, 824.2]}
    (folder / "exploit_evader.json").write_text(json.dumps(result))
    page = copy / "docs" / "run.md"
    page.write_text("<!-- data: exploit-table run -->\n<!-- /data -->\n")
    docs.write(copy)
    rows = page.read_text().splitlines()[3:-1]
    assert rows == ["| evaders | pursuer | 100,000 | 24%, 999, -734.5 | 95%, 40.5, +45.0 | +779.5 (+734.8 to +824.2) |"]
    del result["gain"]
    (folder / "exploit_pursuer.json").write_text(json.dumps({**result, "against": "pursuer"}))
    assert any("exploit_pursuer.json: not an exploit result (KeyError" in p for p in docs.check(copy))
    (folder / "exploit_evader.json").unlink()
    (folder / "exploit_pursuer.json").unlink()
    assert any("no exploit_evader.json or exploit_pursuer.json" in p for p in docs.check(copy))


def _summary(copy, name, settings):
    """A sweep's summary.json of these settings under the copy's docs/data/NAME/."""
    import json

    folder = copy / "docs" / "data" / name
    folder.mkdir()
    (folder / "summary.json").write_text(json.dumps({"settings": settings}))
    return folder


def test_a_sweep_figure_picks_a_setting_of_a_sweep_of_several(copy):

    def setting(folder, steps):
        metric = {"pursuer": "random", "evader": "random", "metric": "median_steps", "mean": steps}
        return {"folder": folder, "seeds": [0, 1], "metrics": [{**metric, "ci": [steps - 10, steps + 10]}]}

    _summary(copy, "rooms", [setting("tracker-none", 583.7), setting("tracker-oracle", 580.0)])
    page = copy / "docs" / "rooms.md"
    page.write_text(
        "needs <!-- data: sweep-figure rooms:tracker-none random random median_steps -->0<!-- /data -->"
        " (<!-- data: sweep-figure rooms:tracker-oracle random random median_steps high -->0<!-- /data -->)\n"
    )
    docs.write(copy)
    assert "-->583.7<" in page.read_text() and "-->590.0<" in page.read_text()
    page.write_text("<!-- data: sweep-figure rooms:tracker-kalman random random median_steps -->0<!-- /data -->\n")
    (problem,) = docs.check(copy)
    wanted = "docs/data/rooms/summary.json: no setting 'tracker-kalman' (it has tracker-none, tracker-oracle)"
    assert problem.endswith(wanted)
    assert "not a one-setting" not in problem  # the generator's own message, not wrapped in another
    page.write_text("<!-- data: sweep-figure rooms random random median_steps -->0<!-- /data -->\n")
    assert any("not a one-setting sweep's summary" in p for p in docs.check(copy))


def test_a_sweep_figure_gives_the_seeds_own_figures_where_the_summary_keeps_them(copy):
    import json

    row = {"pursuer": "learned", "evader": "random", "metric": "median_steps", "mean": 160.2, "ci": [12.0, 308.0]}
    rate = {**row, "metric": "capture_rate", "mean": 0.9, "ci": [0.8, 1.0], "values": [0.85, 0.95]}
    settings = [{"folder": "default", "seeds": [0, 1, 2], "metrics": [row, rate]}]
    folder = _summary(copy, "seeds", settings)
    page = copy / "docs" / "seeds.md"
    marks = "".join(
        f"<!-- data: sweep-figure seeds learned random {metric} {stat} -->0<!-- /data -->; "
        for metric, stat in (("median_steps", "seeds"), ("median_steps", "max"), ("capture_rate", "min"))
    )
    page.write_text(f"seeds {marks}\n")
    assert any("keeps no seed's own median_steps" in p for p in docs.check(copy))
    row["values"] = [63.0, 46.5, 301.0]
    (folder / "summary.json").write_text(json.dumps({"settings": settings}))
    docs.write(copy)
    text = page.read_text()
    assert "-->63, 46.5, 301<" in text and "-->301<" in text and "-->85.0%<" in text
    # the deadlock rate, one less the capture rate: its interval turned over, its seeds' too
    marks = "".join(
        f"<!-- data: sweep-figure seeds learned random deadlock_rate {stat} -->0<!-- /data -->; "
        for stat in ("mean", "low", "high", "seeds", "max")
    )
    page.write_text(f"deadlocks {marks}\n")
    docs.write(copy)
    text = page.read_text()
    for shown in ("10.0%", "0.0%", "20.0%", "15.0%, 5.0%", "15.0%"):
        assert f"-->{shown}<" in text, (shown, text)


def test_a_tracking_exploit_figure_is_the_mean_of_the_seeds_best_responses(copy):
    import json

    settings = [{"setting": {"tracker": "none"}, "folder": "tracker-none", "seeds": [0, 1, 2], "metrics": []}]
    folder = _summary(copy, "both", settings)
    page = copy / "docs" / "both.md"
    marks = "".join(
        f"<!-- data: tracking-exploit both:tracker-none {stat} -->0<!-- /data -->; " for stat in ("mean", "low", "high")
    )
    page.write_text(f"caught {marks}\n")
    assert any("both/tracker-none: no seed's exploit_pursuer.json" in p for p in docs.check(copy))
    for seed, rate in enumerate((0.40, 0.50, 0.45)):  # mean 0.45, t interval 0.45 -+ 0.124
        (folder / "tracker-none" / f"seed-{seed}").mkdir(parents=True)
        result = {"best_response": {"capture_rate": rate}}
        (folder / "tracker-none" / f"seed-{seed}" / "exploit_pursuer.json").write_text(json.dumps(result))
    docs.write(copy)
    assert "-->45.0%<" in page.read_text() and "-->32.6%<" in page.read_text() and "-->57.4%<" in page.read_text()
    (folder / "tracker-none" / "seed-1" / "exploit_pursuer.json").write_text("{not json")
    assert any("both: not a tracker sweep's results (JSONDecodeError" in p for p in docs.check(copy))
    page.write_text("<!-- data: tracking-exploit both:tracker-oracle -->0<!-- /data -->\n")
    assert any("no setting 'tracker-oracle' (it has tracker-none)" in p for p in docs.check(copy))


def test_a_figure_range_spans_the_files_it_names(copy):
    folder = copy / "docs" / "data" / "runs"
    folder.mkdir()
    for seed, seconds in enumerate((144, 288, 183)):
        (folder / f"grid-{seed}.json").write_text(f'{{"seed": {seed}, "wall_s": {seconds}}}')
    page = copy / "docs" / "range.md"
    page.write_text(
        "took <!-- data: figure-range runs/grid-*.json wall_s .1f 60 -->0<!-- /data --> minutes, "
        "<!-- data: figure-range runs/grid-0.json wall_s .0f -->0<!-- /data --> s\n"
    )
    docs.write(copy)
    assert "-->2.4-4.8<" in page.read_text() and "-->144<" in page.read_text()  # one file: one value
    (folder / "grid-1.json").write_text('{"seed": 1}')
    assert any("docs/data/runs/grid-1.json: no number at 'wall_s'" in p for p in docs.check(copy))
    page.write_text("<!-- data: figure-range runs/none-*.json wall_s .1f -->0<!-- /data -->\n")
    assert any("runs/none-*.json: no data file matches" in p for p in docs.check(copy))


def test_a_tracking_table_keeps_the_trackers_it_is_told(copy):

    def setting(tracker, rate, steps):
        rows = [("capture_rate", rate, [rate - 0.05, rate + 0.05]), ("median_steps", steps, [steps - 9, steps + 9])]
        metrics = [{"pursuer": "learned", "evader": "random", "metric": m, "mean": v, "ci": ci} for m, v, ci in rows]
        return {"setting": {"tracker": tracker}, "folder": f"tracker-{tracker}", "seeds": [0, 1], "metrics": metrics}

    _summary(
        copy, "track", [setting("none", 0.8, 160.0), setting("histogram", 0.9, 64.0), setting("kalman", 0.8, 180.0)]
    )
    page = copy / "docs" / "track.md"
    page.write_text(
        "<!-- data: tracking-table track readme none,kalman -->\n<!-- /data -->\n\n"
        "<!-- data: tracking-table track page -->\n<!-- /data -->\n"
    )
    docs.write(copy)
    readme, full = page.read_text().split("\n\n")
    assert "| none (the paper's state) | 80.0% (75.0-85.0) | 160.0 (151.0-169.0) | 1.00 |" in readme
    assert "| kalman | 80.0% (75.0-85.0) | 180.0 (171.0-189.0) | 1.12 |" in readme
    assert "histogram" not in readme and "| histogram | 2 | 90.0% (85.0-95.0) | 64.0 (55.0-73.0) | 0.40 |" in full
    page.write_text("<!-- data: tracking-table track readme none,oracle -->\n<!-- /data -->\n")
    assert any("no tracker oracle (it has none, histogram, kalman)" in p for p in docs.check(copy))
