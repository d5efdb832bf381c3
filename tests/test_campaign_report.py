"""`stlagc report DIR` on a campaign directory: rank correlations (known answers), the page's
sections and numbers, and the page opened in headless Chromium."""

from __future__ import annotations

import dataclasses
import json
import re
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

pytest.importorskip("distributed")
pytest.importorskip("pyarrow")

from tests.helpers.report import ARTIFACTS, full_screenshot, open_report  # noqa: E402
from typer.testing import CliRunner  # noqa: E402

from stlagc_cli.cli import app  # noqa: E402
from stlagc_cli.report.campaign import influential, is_campaign_dir, spearman  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
SPEC = ROOT / "tests" / "data" / "sweep_example1.yaml"


def test_spearman_known_answers():
    x = np.arange(10.0)
    assert spearman(x, x ** 3) == pytest.approx(1.0)
    assert spearman(x, -np.exp(x)) == pytest.approx(-1.0)
    # ties share their mean rank: scipy's value for this small case
    assert spearman(np.array([1.0, 2, 2, 3]), np.array([1.0, 3, 2, 4])) == pytest.approx(0.9486832980505138)
    assert np.isnan(spearman(np.ones(5), x[:5]))  # a constant side correlates with nothing
    assert np.isnan(spearman(x[:2], x[:2]))


@settings(max_examples=40, deadline=None)
@given(st.lists(st.tuples(st.floats(-1e3, 1e3), st.floats(-1e3, 1e3)), min_size=3, max_size=30))
def test_spearman_agrees_with_scipy(pairs):
    from hypothesis import assume
    from scipy.stats import spearmanr

    x, y = np.array(pairs).T
    assume(np.ptp(x) > 0 and np.ptp(y) > 0)
    assert spearman(x, y) == pytest.approx(spearmanr(x, y).statistic, abs=1e-9)


def test_influential_ranks_by_absolute_correlation_and_skips_fixed_dimensions():
    rng = np.random.default_rng(0)
    a, b = rng.random(50), rng.random(50)
    cols = {"min_robustness": list(-3 * a + 0.1 * b), "a": list(a), "b": list(b), "fixed": [1.0] * 50}
    ranked = influential(cols, ["b", "fixed", "a"])
    assert [d for d, _ in ranked] == ["a", "b"] and ranked[0][1] < -0.9


@pytest.fixture(scope="module")
def campaign(tmp_path_factory):
    from stlagc_cli.campaign import prepare
    from stlagc_cli.campaign.engine import run_campaign
    from stlagc_cli.language.sweep import Falsify

    ctx = prepare(SPEC)
    ctx = dataclasses.replace(ctx, design=dataclasses.replace(ctx.design, falsify=Falsify(budget=8, population=4)))
    out = tmp_path_factory.mktemp("campaign")
    run_campaign(ctx, out, workers=1, falsify=True)
    return out


def test_report_of_a_campaign_directory(campaign, tmp_path):
    assert is_campaign_dir(campaign) and not is_campaign_dir(tmp_path)
    html_path = tmp_path / "campaign.html"
    got = CliRunner().invoke(app, ["report", str(campaign), "-o", str(html_path)])
    assert got.exit_code == 0, got.output
    html = html_path.read_text()
    summary = json.loads((campaign / "summary.json").read_text())
    for section in ("rate", "robustness", "dimensions", "worst", "falsify"):
        assert f'<section id="{section}">' in html
    lo, hi = summary["confidence_95"]
    assert f"[{100 * lo:.1f} %, {100 * hi:.1f} %]" in html
    assert f"{summary['satisfied']} of {summary['samples']} samples" in html
    assert html.count("<tr><td class=numcol>") == len(summary["worst"])
    assert "stlagc sweep" in html and "--sample" in html  # the reproducing commands
    n_scatter = len(influential(__import__("pyarrow.parquet").parquet.read_table(campaign / "runs.parquet")
                                .to_pydict(), summary["dimensions"]))
    assert 1 <= n_scatter <= 6
    assert html.count('<figure class="plot">') == 1 + n_scatter + 1  # histogram, scatters, curve
    assert not re.search(r'(src|href)="(https?:)?//', html)  # self-contained


@pytest.mark.browser
def test_browser_opens_the_campaign_report(browser, campaign, tmp_path):
    html_path = tmp_path / "campaign.html"
    assert CliRunner().invoke(app, ["report", str(campaign), "-o", str(html_path)]).exit_code == 0
    severe, requests = open_report(browser, html_path)
    assert not severe and not [r for r in requests if not r.startswith(("file:", "data:", "about:"))]
    facts = browser.execute_script("""
        return {sections: Array.from(document.querySelectorAll('main > section')).map(s => s.id),
                plots: Array.from(document.querySelectorAll('figure.plot svg'))
                         .filter(s => s.getBoundingClientRect().width > 100).length,
                worst: document.querySelectorAll('#table-worst tbody tr').length};""")
    assert facts["sections"] == ["rate", "robustness", "dimensions", "worst", "falsify"]
    assert facts["plots"] >= 3 and facts["worst"] >= 1
    full_screenshot(browser, ARTIFACTS / "report_campaign.png")
