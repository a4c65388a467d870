"""The report from small real-format run folders: files, tables, headless-Chromium rendering, errors."""

import csv
import re

import matplotlib
import numpy as np
import pytest

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from tests.analysis._analysis_fixtures import config, metric_rows, synthetic_rollout, write_run  # noqa: E402
from tests.analysis._cdp import Browser, chromium_binary, open_page, page_errors  # noqa: E402
from ampbench.analysis.report import build_report  # noqa: E402
from ampbench.commands.cli import main as cli_main  # noqa: E402
from ampbench.core.errors import UserError  # noqa: E402


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    """Two algos x 2 seeds (one seed of each with an eval rollout) and a sweep folder."""
    root = tmp_path_factory.mktemp("report")
    rng = np.random.default_rng(1)
    cmd = np.r_[np.full(150, 0.5), np.full(150, 1.5)]  # walk speed, then trot speed
    for algo in ("sac_amp", "ppo_amp"):
        for seed in (0, 1):
            n = 20 + 4 * seed
            steps = np.arange(n) * 50.0
            rows = metric_rows(
                steps,
                task_reward=np.linspace(0, 1, n) + rng.normal(0, 0.02, n),
                disc_reward=np.linspace(0.2, 0.9, n),
            )
            ev = synthetic_rollout(period=20, cycles=15, command=cmd) if seed == 0 else None
            write_run(root / "exp", f"{algo}_s{seed}", config(algo, seed=seed), rows, eval_npz=ev)
    sweep = root / "sweeps" / "sac_sensitivity"
    sweep.mkdir(parents=True)
    (sweep / "sensitivity.md").write_text(
        "# Sensitivity\n\n| param | importance |\n|---|---|\n| lr | 0.7 |\n"
    )
    fig, ax = plt.subplots()
    ax.bar(["lr", "tau"], [0.7, 0.3])
    fig.savefig(sweep / "importances.png")
    plt.close(fig)
    html = build_report([root / "exp", sweep], root / "out", snapshots=True)
    return root, html


def test_report_files_and_tables(report):
    root, html = report
    out = html.parent
    assert (out / "report.md").is_file() and (out / "curves.csv").is_file()
    rows = list(csv.DictReader((out / "curves.csv").open()))
    assert {r["metric"] for r in rows} == {"task_reward", "disc_reward"}
    assert {r["group"] for r in rows} == {"sac_amp", "ppo_amp"}
    text = html.read_text()
    # Self-contained: every image is an inline PNG, one per figure file written (+ the sweep's PNG).
    srcs = re.findall(r'<img src="([^"]*)"', text)
    figures = sorted((out / "figures").glob("*.png"))
    assert len(srcs) == len([f for f in figures if not f.name.startswith("sweep_")]) + 1
    assert all(s.startswith("data:image/png;base64,") for s in srcs)
    for name in (
        "curve_task_reward_step.png",
        "curve_disc_reward_step.png",
        "gait_sac_amp_gait_cycle.png",
        "gait_sac_amp_rom_walk.png",
        "gait_sac_amp_rom_trot.png",
        "gait_sac_amp_base_velocity.png",
    ):
        assert (out / "figures" / name).is_file(), name
    assert "Probability of improvement" in text and "Sweep sensitivity" in text
    assert "<td>lr</td>" in text  # sensitivity.md table rendered as HTML
    assert "algo.name" in text  # the config key that differs between groups
    # The synthetic rollout's ROM is known: FL_hip swings +-0.05 rad -> 0.100 +- 0.000.
    assert "ROM FL_hip (rad)</td><td>0.100 ± 0.000" in text
    md = (out / "report.md").read_text()
    for link in re.findall(r"!\[[^\]]*\]\(([^)]+)\)", md):
        assert (out / link).is_file(), link
    if "snapshots missing" not in text:
        assert (out / "figures" / "gait_sac_amp_snapshots.png").is_file()


@pytest.mark.skipif(chromium_binary() is None, reason="chromium not installed (apt-get install chromium)")
def test_report_renders_in_headless_chromium(report):
    _, html = report
    browser = Browser(chromium_binary())
    try:
        session = open_page(browser, html.as_uri())
        res = browser.send(
            "Runtime.evaluate",
            {
                "returnByValue": True,
                "expression": """
            Array.from(document.images).map(i => {const r = i.getBoundingClientRect();
              const s = getComputedStyle(i);
              return {ok: i.complete && i.naturalWidth > 0 && i.naturalHeight > 0,
                      w: r.width, h: r.height, shown: s.display !== 'none' && s.visibility !== 'hidden',
                      alt: i.alt};})""",
            },
            session=session,
        )
        images = res["result"]["value"]
        errors = page_errors(browser)
    finally:
        browser.close()
    assert len(images) >= 9
    broken = [i["alt"] for i in images if not i["ok"]]
    assert not broken, f"broken images: {broken}"
    hidden = [i["alt"] for i in images if not (i["shown"] and i["w"] > 50 and i["h"] > 50)]
    assert not hidden, f"images not visible: {hidden}"
    assert errors == []


def test_bad_input_errors_name_the_run(tmp_path):
    with pytest.raises(UserError, match="no runs"):
        build_report([tmp_path], tmp_path / "out")
    exp = tmp_path / "exp"
    write_run(exp, "good", config("sac_amp"), metric_rows(np.arange(3) * 10.0, task_reward=np.ones(3)))
    with pytest.raises(UserError, match=r"run exp/good: metric 'loss_actor'"):
        build_report([exp], tmp_path / "out", metrics=["loss_actor"])
    bad = write_run(
        exp, "bad", config("sac_amp", seed=1), metric_rows(np.arange(3) * 10.0, task_reward=np.ones(3))
    )
    (bad / "metrics.csv").write_text("step,task_reward\n0,1.0\n10,abc\n")
    with pytest.raises(UserError, match=r"run exp/bad: corrupt metrics.csv .*'task_reward'"):
        build_report([exp], tmp_path / "out")
    (bad / "metrics.csv").write_text('step,task_reward\n0,1.0\n10,2.0,3.0,4.0\n"unterminated\n')
    with pytest.raises(UserError, match=r"run exp/bad: corrupt metrics.csv"):
        build_report([exp], tmp_path / "out")
    (bad / "metrics.csv").write_text("")
    with pytest.raises(UserError, match=r"run exp/bad: metrics.csv is empty"):
        build_report([exp], tmp_path / "out")


def test_cli_reports_user_errors(tmp_path, capsys):
    assert cli_main(["report", str(tmp_path / "missing")]) == 2
    assert "not a folder" in capsys.readouterr().err
    exp = tmp_path / "exp"
    write_run(exp, "r0", config("sac_amp"), metric_rows(np.arange(5) * 100.0, task_reward=np.arange(5.0)))
    assert (
        cli_main(
            [
                "report",
                str(exp),
                "--out",
                str(tmp_path / "o"),
                "--no-snapshots",
                "--metric",
                "task_reward",
                "--threshold",
                "task_reward=2.5",
            ]
        )
        == 0
    )
    text = (tmp_path / "o" / "report.md").read_text()
    # One run, values 0..4 at steps 0..400: final = mean of the last 5 = 2; crosses 2.5 at step 250 (2.5 s).
    assert "| all runs | 1 | 2 | – (1 run) | 1/1 | 250 | 2.5 |" in text


def test_sweep_folder_alone(tmp_path):
    sweep = tmp_path / "sweeps" / "s"
    sweep.mkdir(parents=True)
    (sweep / "sensitivity.md").write_text("## Best trials\n\n| trial | value |\n|---|---|\n| 3 | 0.9 |\n")
    html = build_report([sweep], tmp_path / "out")
    text = html.read_text()
    assert "Sweep sensitivity" in text and "<td>0.9</td>" in text and "<img" not in text
    assert "| 3 | 0.9 |" in (tmp_path / "out" / "report.md").read_text()


def test_unfinished_runs_are_named(tmp_path):
    exp = tmp_path / "exp"
    rows = metric_rows(np.arange(4) * 100.0, task_reward=np.arange(4.0))
    write_run(exp, "done", config("sac_amp"), rows)
    write_run(exp, "crashed", config("sac_amp", seed=1), rows, status="failed")
    md = (build_report([exp], tmp_path / "out", snapshots=False).parent / "report.md").read_text()
    assert "not completed" in md and "exp/crashed (failed)" in md and "exp/done (" not in md


def test_wave_runs_get_a_level_curve_in_levels(tmp_path):
    """A wave run's terrain_level_mean is plotted by default, in levels (not min-max normalised)."""
    exp = tmp_path / "exp"
    steps = np.arange(8) * 100.0
    for seed in (0, 1):
        rows = metric_rows(steps, task_reward=np.arange(8.0), terrain_level_mean=np.linspace(0, 2.5, 8))
        write_run(exp, f"wave_s{seed}", config("sac_amp", terrain="wave", seed=seed), rows)
    out = build_report([exp], tmp_path / "out", snapshots=False).parent
    assert (out / "figures" / "curve_terrain_level_mean_step.png").is_file()
    with (out / "curves.csv").open() as fh:
        level = [float(r["mean"]) for r in csv.DictReader(fh) if r["metric"] == "terrain_level_mean"]
    assert level and max(level) == pytest.approx(2.5)


def _html_headings(text):
    return [
        (int(lv), ident, re.sub(r"<[^>]+>", "", inner))
        for lv, ident, inner in re.findall(r'<h([1-6])(?: id="([^"]*)")?>(.*?)</h\1>', text, re.S)
    ]


def test_toc_lists_every_section_with_working_anchors(report):
    root, html = report
    text = html.read_text()
    heads = _html_headings(text)
    sections = [(lv, i) for lv, i, t in heads if lv >= 2 and t != "Contents"]
    assert {"Learning curves", "Gait analysis", "Runs"} <= {t for lv, _, t in heads if lv == 2}
    assert all(i for _, i in sections) and len({i for _, i in sections}) == len(sections)
    nav = re.search(r'<nav id="contents">(.*?)</nav>', text, re.S).group(1)
    assert re.findall(r'href="#([^"]+)"', nav) == [i for _, i in sections]  # every section, in order
    assert text.index('<nav id="contents">') < text.index('id="learning-curves"')
    md = (html.parent / "report.md").read_text()
    toc = md[md.index("## Contents") : md.index('<a id="')]
    links = re.findall(r"\]\(#([^)]+)\)", toc)
    anchors = re.findall(r'<a id="([^"]+)"></a>\n#{2,6} ', md)
    assert links == anchors and len(links) == len(set(links)) >= 8
    assert "Sweep sensitivity" in toc and "Sensitivity" in toc.split("Sweep sensitivity")[1]


def test_heading_levels_never_skip(report):
    _, html = report
    levels = [lv for lv, _, _ in _html_headings(html.read_text())]
    md = (html.parent / "report.md").read_text()
    md_levels = [len(m) for m in re.findall(r"^(#{1,6}) ", md, re.M)]
    for ls in (levels, md_levels):
        assert ls[0] == 1
        assert all(b <= a + 1 for a, b in zip(ls, ls[1:])), ls
    # sensitivity.md's "# Sensitivity" sits one level under its "Sweep sensitivity" h2
    assert re.search(
        r'<h2 id="[^"]*">Sweep sensitivity[^<]*</h2>\s*'
        r'(<figure>.*?</figure>\s*)*<h3 id="[^"]*">Sensitivity</h3>',
        html.read_text(),
        re.S,
    )
    assert "\n### Sensitivity\n" in md


def test_captions_say_what_seeds_and_terrain(report):
    _, html = report
    caps = re.findall(r"<figcaption>(.*?)</figcaption>", html.read_text(), re.S)
    assert len(caps) >= 6
    for c in caps:
        assert "terrain" in c and "seed" in c, c
    curve = [c for c in caps if c.startswith("Task reward")][0]
    assert "over 2 seeds (0, 1)" in curve
    gait = [c for c in caps if "gait cycle" in c][0]
    assert "1 seed (0)" in gait  # only seed 0 of each group has an eval rollout


def test_toc_nests_sublists_inside_their_items():
    from html.parser import HTMLParser

    from ampbench.analysis.report_toc import html_with_toc

    page = html_with_toc("<h1>T</h1><h2>a</h2><h3>b</h3><h4>c</h4><h2>d &amp; e</h2><h3>b</h3><h2>f</h2>")
    nav = re.search(r"<nav.*?</nav>", page).group(0)

    class Check(HTMLParser):
        stack, bad = [], []

        def handle_starttag(self, tag, attrs):
            if tag == "ul" and self.stack[-1] not in ("li", "nav"):
                self.bad.append(self.stack[-1])
            self.stack.append(tag)

        def handle_endtag(self, tag):
            assert self.stack.pop() == tag

    c = Check()
    c.feed(nav)
    assert c.stack == [] and c.bad == []
    # the two "b" headings get distinct ids; "d & e" a clean one
    assert re.findall(r'href="#([^"]+)"', nav) == ["a", "b", "c", "d-e", "b-2", "f"]
    assert '<h3 id="b-2">b</h3>' in page
