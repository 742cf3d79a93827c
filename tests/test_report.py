"""The comparison report: renders in headless Chromium, and its numbers equal the JSON's."""

import json
import math
import re
import shutil
import subprocess
from html.parser import HTMLParser

import numpy as np
import pytest

from motioncue import scenarios
from motioncue.compare import COLUMNS, compare, findings, format_cell
from motioncue.report import write_comparison
from motioncue.tables import format_number

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser") or shutil.which("google-chrome")
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync"]


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    out = tmp_path_factory.mktemp("report")
    scenario = scenarios.get("step").slice(0.0, 6.0)
    comp = compare(scenario, mcas=("null", "direct", "classical"), known=False)
    paths = write_comparison(comp, out)
    return comp, paths


class Cells(HTMLParser):
    def __init__(self):
        super().__init__()
        self.cells, self._open, self.imgs = [], None, 0

    def handle_starttag(self, tag, attrs):
        attrs = dict(attrs)
        if tag == "img" and "figure" in attrs.get("class", ""):
            self.imgs += 1
        if tag == "td" and "data-key" in attrs and "data-channel" in attrs:
            self._open = dict(attrs, text="")
            self.cells.append(self._open)

    def handle_data(self, data):
        if self._open is not None:
            self._open["text"] += data

    def handle_endtag(self, tag):
        if tag == "td":
            self._open = None


def test_every_number_in_the_table_equals_the_json(written):
    comp, paths = written
    data = json.loads(paths["json"].read_text())
    parser = Cells()
    parser.feed(paths["report"].read_text())
    assert len(parser.cells) == 6 * 3 * len(COLUMNS)
    kinds = {key: kind for key, _, kind in COLUMNS}
    for cell in parser.cells:
        value = data["indicators"]["mcas"][cell["data-mca"]]["tracking"][cell["data-channel"]][cell["data-key"]]
        if isinstance(value, dict):
            value = value["seconds"]
        shown = float(cell["data-value"])
        if value is None:
            assert math.isnan(shown) and cell["text"] == "n/a"
        else:
            assert shown == value  # exact: the page carries the JSON's float
            track = data["indicators"]["mcas"][cell["data-mca"]]["tracking"][cell["data-channel"]]
            assert cell["text"] == format_cell(track, cell["data-key"], kinds[cell["data-key"]],
                                               cell["data-channel"])
            if cell["data-key"] == "rmse" and cell["data-channel"] in ("roll", "pitch", "yaw"):
                # shown in deg/s like the figures; the attribute keeps the JSON's rad/s
                assert cell["text"] == format_number(math.degrees(value), kinds["rmse"])


@pytest.mark.skipif(CHROMIUM is None, reason="chromium is not installed (.ci/run installs it)")
def test_report_renders_in_headless_chromium_with_every_figure_loaded(written, tmp_path):
    _, paths = written
    url = paths["report"].resolve().as_uri()
    common = FLAGS + [f"--user-data-dir={tmp_path / 'profile'}", "--virtual-time-budget=5000"]
    dom = subprocess.run([CHROMIUM, *common, "--dump-dom", url], capture_output=True, text=True, timeout=120)
    assert dom.returncode == 0, dom.stderr[-2000:]
    parser = Cells()
    parser.feed(dom.stdout)
    match = re.search(r'data-figures-loaded="(\d+)/(\d+)"', dom.stdout)
    assert match, "the page's load script did not run"
    loaded, total = int(match.group(1)), int(match.group(2))
    assert total == parser.imgs >= 4
    assert loaded == total
    shot = tmp_path / "report.png"
    res = subprocess.run([CHROMIUM, *common, "--window-size=1280,2400", f"--screenshot={shot}", url],
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr[-2000:]
    import matplotlib.image as mpimg

    img = mpimg.imread(shot)
    assert img.shape[0] == 2400 and img.shape[1] == 1280
    assert np.std(img) > 0.01  # not a blank page


def _ind(rmse, cc, ed, iqr):
    track = {ch: {"rmse": rmse, "cc": cc, "ed": ed, "rmse_above": rmse, "cc_above": cc}
             for ch in ("surge", "sway", "heave", "roll", "pitch", "yaw")}
    return {"tracking": track, "workspace": {"iqr_mean": iqr}}


def test_findings_hold_when_the_numbers_say_so():
    ind = {"classical": _ind(0.5, 0.6, 0.05, 0.02), "lmpc": _ind(0.3, 0.8, 0.2, 0.04),
           "nmpc": _ind(0.1, 0.95, 0.15, 0.08)}
    known = {"lmpc": _ind(0.3, 0.8, 0.1, 0.04), "nmpc": _ind(0.1, 0.95, 0.05, 0.08)}
    result = {f["finding"]: f["holds"] for f in findings(ind, known)}
    assert all(result.values()), result


def test_findings_fail_when_the_numbers_disagree():
    ind = {"classical": _ind(0.1, 0.95, 0.3, 0.09), "nmpc": _ind(0.5, 0.6, 0.05, 0.02)}
    known = {"nmpc": _ind(0.5, 0.6, 0.2, 0.02)}
    result = [f["holds"] for f in findings(ind, known)]
    assert result == [False, False, False, False]


def test_findings_are_only_about_the_mcas_that_ran():
    # one MCA: nothing to compare, no finding at all
    assert findings({"classical": _ind(0.1, 0.9, 0.1, 0.1)}) == []
    # classical and lmpc without nmpc: no finding names the NMPC
    ind = {"classical": _ind(0.1, 0.9, 0.1, 0.1), "lmpc": _ind(0.2, 0.8, 0.3, 0.05)}
    out = findings(ind)
    assert [f["finding"] for f in out] == ["the classical washout has the lowest delay (ED)"]
    assert not any("nmpc" in (f["finding"] + f["evidence"]).lower() for f in out)
    assert out[0]["holds"] is True


def test_the_oracle_is_the_bar_not_a_competitor():
    # the oracle has the best numbers everywhere, yet the NMPC's finding is judged among the
    # other MCAs, and a separate finding compares the NMPC with the oracle (surge, sway <= 1.3x)
    ind = {"classical": _ind(0.5, 0.6, 0.05, 0.02), "nmpc": _ind(0.12, 0.95, 0.15, 0.08),
           "oracle": _ind(0.1, 0.99, 0.0, 0.1)}
    out = {f["finding"]: f for f in findings(ind)}
    assert out["NMPC has the lowest RMSE and the highest CC"]["holds"] is True
    assert out["NMPC uses the most workspace (highest mean leg IQR)"]["holds"] is True
    close = out["NMPC's surge and sway RMSE are within 1.3x of the oracle's"]
    assert close["holds"] is True and "1.20" in close["evidence"]   # 0.12 / 0.1
    ind["nmpc"] = _ind(0.14, 0.95, 0.15, 0.08)                      # 1.4x: fails
    out = {f["finding"]: f for f in findings(ind)}
    assert out["NMPC's surge and sway RMSE are within 1.3x of the oracle's"]["holds"] is False
    # with the oracle's information (the known prediction) the NMPC is judged again, apart
    known = {"nmpc": _ind(0.11, 0.97, 0.1, 0.08)}                   # 1.1x: holds
    out = {f["finding"]: f for f in findings(ind, known)}
    same = out["with the known prediction, NMPC's surge and sway RMSE are within 1.3x of the oracle's"]
    assert same["holds"] is True and "1.10" in same["evidence"]     # 0.11 / 0.1
    assert out["NMPC's surge and sway RMSE are within 1.3x of the oracle's"]["holds"] is False


def test_the_report_says_what_was_fitted(written):
    comp, paths = written
    page = paths["report"].read_text()
    data = json.loads(paths["json"].read_text())
    # the fixture compares with the default fit: every MCA on its presets
    assert data["config"]["fit"] == "none" and data["config"]["fits"] == {}
    assert data["config"]["fitted"]["classical"] == "presets, not fitted to the drive"
    assert data["config"]["fitted"]["null"] == "nothing to fit"
    assert 'data-fit="none"' in page and "No MCA was fitted to this drive" in page
    assert "spurious [s]" in page
    # no oracle ran: no ratio column
    assert "oracle_ratio" not in data["indicators"] and "RMSE / oracle" not in page
