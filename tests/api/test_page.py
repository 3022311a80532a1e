"""The dashboard at ``/``: one offline page (checked over the TestClient), and what a
researcher sees and does with it in headless Chromium against a real uvicorn server over
a database that holds a finished run."""

from __future__ import annotations

import json
import os
import re
import socket
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING, Any
from urllib.parse import unquote

import httpx
import mujoco
import pytest
import uvicorn
from fastapi.testclient import TestClient

from robofarm import db, robot
from robofarm.api import create_app
from robofarm.api.media import MediaStore
from robofarm.api.routes.page import ASSETS
from robofarm.worker.render import RenderError, View
from tests.api.conftest import drive_all, launch, series_drawn
from tests.conftest import TINY

if TYPE_CHECKING:
    from playwright.sync_api import BrowserContext, ConsoleMessage, Page, Request, Route

CHROMIUM = Path(os.environ.get("ROBOFARM_CHROMIUM", "/usr/bin/chromium"))
"""Debian's Chromium (``apt-get install chromium``), or ``$ROBOFARM_CHROMIUM``. Playwright's
own browser download (``playwright install``) is never used: it needs the internet."""

CHROMIUM_ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    # Without these Chromium keeps calling home, and on a closed network its connections,
    # the page's included, are refused.
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]

BEST_LIMIT = 5  # the number of best robots the page asks for (BEST_LIMIT in dashboard.js)


# ---- the page as files --------------------------------------------------------------


@pytest.fixture
def page_client(sqlite_url: str) -> Iterator[TestClient]:
    with TestClient(create_app(database_url=sqlite_url)) as client:
        yield client


def _served(client: TestClient) -> dict[str, str]:
    """The text of the page and of every asset it loads, by URL path."""
    texts = {"/": client.get("/").text}
    for name in ASSETS:
        texts[f"/static/{name}"] = client.get(f"/static/{name}").text
    return texts


def test_the_dashboard_is_one_html_page_with_its_assets(page_client: TestClient) -> None:
    page = page_client.get("/")
    assert page.status_code == 200
    assert page.headers["content-type"] == "text/html; charset=utf-8"
    assert "default-src 'none'" in page.headers["content-security-policy"]
    assert '<script type="module" src="static/dashboard.js">' in page.text
    assert '<link rel="stylesheet" href="static/dashboard.css">' in page.text
    for name, media_type in ASSETS.items():
        asset = page_client.get(f"/static/{name}")
        assert asset.status_code == 200, name
        assert asset.headers["content-type"] == media_type, name
        assert asset.text == (resources.files("api") / "static" / name).read_text("utf-8")
    shipped = {p.name for p in (resources.files("api") / "static").iterdir()}
    assert shipped == {"dashboard.html", *ASSETS}  # a new file must be listed to be served
    for missing in ("/static/nothing.js", "/static/dashboard.html", "/static/..%2Fapp.py"):
        response = page_client.get(missing)
        assert response.status_code == 404, missing
    assert page_client.get("/static/nothing.js").json() == {
        "detail": "static/nothing.js: no such file"
    }


def test_the_page_references_only_its_own_server(page_client: TestClient) -> None:
    for path, text in _served(page_client).items():
        assert "://" not in text, f"{path} names another host: the page must work offline"
        assert "@import" not in text and "url(" not in text, path
    html = _served(page_client)["/"]
    for ref in re.findall(r'(?:src|href)="([^"]*)"', html):
        assert ref.startswith(("static/", "data:")), ref
    scripts = {path: text for path, text in _served(page_client).items() if path.endswith(".js")}
    script = "\n".join(scripts.values())
    assert re.findall(r"\bfetch\(\s*([^,)]+)", script) == ["path"]  # only through api()
    assert "fetch(" in scripts["/static/util.js"]
    for url in re.findall(r"\bapi\(\s*[`\"]([^`\"]*)", script):
        # Relative: the server that served it.
        assert url.startswith(("runs", "studies", "jobs")), url
    for url in re.findall(r"\bhref: *[`\"]([^`\"]*)", script):
        assert url.startswith(("runs/", "data:", "#run=")), url  # links too (a run on this page)
    for name in re.findall(r"^import .* from \"\./([^\"]+)\";$", script, flags=re.M):
        assert name in ASSETS, name  # every module the page imports is served


# ---- a real server and a real browser -----------------------------------------------


@dataclass
class Live:
    """A uvicorn server in a thread, over a database holding one finished TINY run."""

    base: str
    run_id: int
    sessions: db.SessionFactory
    url: str = ""

    def get(self, path: str, **params: Any) -> Any:
        response = httpx.get(f"{self.base}{path}", params=params, timeout=10)
        response.raise_for_status()
        return response.json()

    def post(self, path: str, body: dict[str, Any] | None = None) -> httpx.Response:
        return httpx.post(f"{self.base}{path}", json=body, timeout=10)

    def text(self, path: str) -> str:
        response = httpx.get(f"{self.base}{path}", timeout=60)  # a chart is drawn on asking
        response.raise_for_status()
        return response.text


@pytest.fixture(scope="module")
def live(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Live]:
    url = f"sqlite:///{tmp_path_factory.mktemp('dashboard') / 'robofarm.sqlite'}"
    engine = db.make_engine(url)
    sessions = db.session_factory(engine)
    with TestClient(create_app(database_url=url)) as client:
        run_id = launch(client)["id"]
    assert drive_all(sessions) == 1

    listener = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    listener.bind(("127.0.0.1", 0))  # a free port, held from here on: no race for it
    port = listener.getsockname()[1]
    server = uvicorn.Server(
        uvicorn.Config(create_app(database_url=url), log_level="warning", lifespan="on")
    )
    thread = threading.Thread(target=server.run, kwargs={"sockets": [listener]}, daemon=True)
    thread.start()
    deadline = time.monotonic() + 30
    while not server.started:
        assert thread.is_alive() and time.monotonic() < deadline, "uvicorn did not start"
        time.sleep(0.05)
    try:
        yield Live(base=f"http://127.0.0.1:{port}", run_id=run_id, sessions=sessions, url=url)
    finally:
        server.should_exit = True
        thread.join(15)
        listener.close()
        engine.dispose()


@pytest.fixture(scope="module")
def browser(tmp_path_factory: pytest.TempPathFactory) -> Iterator[BrowserContext]:
    """Headless Chromium with a fresh profile. Missing, it fails the tests (CI installs
    it), rather than skipping them unseen."""
    if not CHROMIUM.is_file():
        pytest.fail(
            f"{CHROMIUM} is missing: install Debian's Chromium with "
            "`apt-get install -y chromium` (tests/run does), or set ROBOFARM_CHROMIUM"
        )
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        pytest.fail("playwright is missing: pip install -e '.[dev]' (never `playwright install`)")
    with sync_playwright() as playwright:
        context = playwright.chromium.launch_persistent_context(
            str(tmp_path_factory.mktemp("chromium-profile")),
            executable_path=str(CHROMIUM),
            headless=True,
            args=CHROMIUM_ARGS,
            viewport={"width": 1400, "height": 1000},
            accept_downloads=True,
        )
        yield context
        context.close()


@dataclass
class Watched:
    """A page, with every request it made and every error it logged."""

    page: Page
    base: str
    requests: list[str] = field(default_factory=list)
    errors: list[str] = field(default_factory=list)

    def check(self, *, expected_statuses: tuple[int, ...] = ()) -> None:
        """No script error, no refused resource (a CSP violation is logged as an error),
        and every request to the server that served the page."""
        allowed = [f"status of {code} " for code in expected_statuses]
        errors = [e for e in self.errors if not any(a in e for a in allowed)]
        assert errors == [], errors
        own = (f"{self.base}/", f"blob:{self.base}/", "data:")  # blob: the media it fetched
        foreign = [u for u in self.requests if not u.startswith(own)]
        assert foreign == [], foreign


@pytest.fixture
def watched(browser: BrowserContext, live: Live) -> Iterator[Watched]:
    page = browser.new_page()
    watch = Watched(page=page, base=live.base)

    def on_console(message: ConsoleMessage) -> None:
        if message.type == "error":
            watch.errors.append(message.text)

    def on_request(request: Request) -> None:
        watch.requests.append(request.url)

    page.on("console", on_console)
    page.on("pageerror", lambda error: watch.errors.append(str(error)))
    page.on("request", on_request)
    yield watch
    page.close()


def _row(page: Page, run_id: int) -> Any:
    return page.locator(f'[data-testid="run-row"][data-run-id="{run_id}"]')


_SVG_URL = "data:image/svg+xml;charset=utf-8,"


def _chart(page: Page, chart: str, *, drawing: str | None = None) -> str:
    """The SVG text of the server's chart shown in ``<img data-testid=chart>`` once it has
    arrived (from the URL ending in ``drawing``, when given); the page draws none itself."""
    from playwright.sync_api import expect

    img = page.get_by_test_id(chart)
    # The server draws it on asking (the first chart also imports matplotlib): time given.
    expect(img).to_have_attribute("data-state", "drawn", timeout=60_000)
    if drawing is not None:
        expect(img).to_have_attribute(
            "data-chart", re.compile(re.escape(drawing) + "$"), timeout=60_000
        )
    page.wait_for_function(
        "(id) => { const img = document.querySelector(`[data-testid=${id}]`);"
        " return img.complete && img.naturalWidth > 0; }",
        arg=chart,
    )
    src = img.get_attribute("src")
    assert src is not None and src.startswith(_SVG_URL), (chart, src and src[:40])
    return unquote(src[len(_SVG_URL) :])


def _select(page: Page, run_id: int) -> None:
    _row(page, run_id).click()
    page.wait_for_selector(f'[data-testid="detail"][data-generations]:has-text("Run {run_id}")')


@pytest.mark.browser
def test_a_finished_run_shows_its_curves_and_best_genomes(
    live: Live, watched: Watched, tmp_path: Path
) -> None:
    from playwright.sync_api import expect

    page = watched.page
    page.goto(f"{live.base}/?refresh=0")
    progress = live.get(f"/runs/{live.run_id}")
    row = _row(page, live.run_id)
    expect(row).to_have_attribute("data-status", "finished")
    expect(row.locator('[data-col="status"]')).to_have_text("finished")
    expect(row.locator('[data-col="generation"]')).to_have_text("2 / 2")
    evaluations = f"{progress['live_evaluations']:,} / {progress['max_evaluations']:,}"
    expect(row.locator('[data-col="evaluations"]')).to_have_text(evaluations)
    expect(row.locator('[data-col="best"]')).to_have_text(f"{progress['best_so_far']:.3f}")
    expect(row.locator('[data-col="progress"]')).to_have_attribute("data-fraction", "1")
    expect(page.get_by_test_id("detail")).to_be_hidden()

    _select(page, live.run_id)
    expect(row).to_have_attribute("aria-selected", "true")
    generations = live.get(f"/runs/{live.run_id}/generations")
    with live.sessions() as session:
        assert len(generations) == len(db.generation_stats(session, live.run_id)) == 3
    # Drawn by the server (matplotlib): each series a group named after it, text kept text.
    for chart, x_label in (
        ("chart-fitness-generations", "generation"),
        ("chart-fitness-evaluations", "function evaluations"),
    ):
        svg = _chart(page, chart)
        assert {"best", "mean", "best_so_far"} <= series_drawn(svg), chart
        assert svg == live.text(f"/runs/{live.run_id}/charts/{chart[len('chart-') :]}.svg")
        for text in (x_label, "fitness (m forward)", "best", "mean (± std shaded)", "best so far"):
            assert f">{text}<" in svg, (chart, text)
    svg = _chart(page, "chart-diversity")
    assert {"diversity", "diversity_paper"} <= series_drawn(svg)  # both measures, one line each
    assert len([g for g in generations if g["diversity_paper"] is not None]) == 3
    for text in ("generation", "mean pairwise TED", "tree edit distance (zss)"):
        assert f">{text}<" in svg, text
    assert "top-down TED" in svg
    assert page.locator("polyline, [data-series]").count() == 0  # nothing drawn by hand
    progress = live.get(f"/runs/{live.run_id}")
    expect(page.locator('[data-fact="diversity"]')).to_have_text(
        f"zss {progress['diversity']:.2f}, paper {progress['diversity_paper']:.2f} (gen 2)"
    )
    expect(page.get_by_test_id("cancel-run")).to_be_hidden()  # a finished run has ended

    best_robots = live.get(f"/runs/{live.run_id}/best", limit=BEST_LIMIT)
    expect(page.get_by_test_id("best-row")).to_have_count(len(best_robots))
    links = page.get_by_test_id("download-genome")
    for index in (0, len(best_robots) - 1):
        with page.expect_download() as info:
            links.nth(index).click()
        download = info.value
        robot_id = best_robots[index]["robot_id"]
        assert download.suggested_filename == f"run-{live.run_id}-robot-{robot_id}.json"
        text = Path(download.path()).read_text(encoding="utf-8")
        assert json.loads(text) == best_robots[index]["genome"]
        robot.loads(text)  # a genome the CLI takes (`robofarm mjcf` it)
    learned = page.get_by_test_id("download-learned")
    expect(learned).to_have_count(len(best_robots))
    with page.expect_download() as info:
        learned.nth(0).click()
    assert info.value.suggested_filename == (
        f"run-{live.run_id}-robot-{best_robots[0]['robot_id']}-learned.json"
    )
    text = Path(info.value.path()).read_text(encoding="utf-8")
    assert json.loads(text) == best_robots[0]["learned_genome"]
    assert list(robot.parameters(robot.loads(text))) == best_robots[0]["learned_params"]

    expect(page.get_by_test_id("robot-panel")).to_be_hidden()  # a link saves, opens nothing

    shot = page.screenshot(path=str(tmp_path / "dashboard.png"), full_page=True)
    assert shot[:8] == b"\x89PNG\r\n\x1a\n" and len(shot) > 10_000
    assert (tmp_path / "dashboard.png").read_bytes() == shot
    assert int.from_bytes(shot[16:20], "big") == 1400  # IHDR width: the viewport's
    Path("/tmp/dashboard.png").write_bytes(shot)
    watched.check()


def _panel(page: Page, robot_id: int) -> Any:
    """The robot panel once it has drawn ``robot_id``."""
    panel = page.locator(f'[data-testid="robot-panel"][data-robot-id="{robot_id}"]')
    panel.wait_for()
    return panel


@pytest.mark.browser
def test_a_best_robot_opens_its_lineage_learning_curve_and_mjcf(
    live: Live, watched: Watched
) -> None:
    from playwright.sync_api import expect

    page = watched.page
    page.goto(f"{live.base}/?refresh=0")
    _select(page, live.run_id)
    best = live.get(f"/runs/{live.run_id}/best", limit=BEST_LIMIT)
    details = [live.get(f"/runs/{live.run_id}/robots/{r['robot_id']}") for r in best]
    # The shown robot with the longest lineage, so that there are ancestors to draw.
    index = max(range(len(details)), key=lambda i: (len(details[i]["lineage"]), -i))
    chosen = details[index]
    robot_id = chosen["robot_id"]
    assert chosen["lineage"], "no best robot has an ancestor: the run is too small"
    samples = live.get(f"/runs/{live.run_id}/robots/{robot_id}/samples")
    expect(page.get_by_test_id("robot-panel")).to_be_hidden()

    page.get_by_test_id("best-row").nth(index).click()
    panel = _panel(page, robot_id)
    title = f"Robot {robot_id} of run {live.run_id}"
    expect(page.get_by_test_id("robot-title")).to_have_text(title)
    row = page.locator(f'[data-testid="best-row"][data-robot-id="{robot_id}"]')
    expect(row).to_have_attribute("aria-selected", "true")

    base = f"runs/{live.run_id}/robots/{robot_id}/charts"
    lineage = _chart(page, "chart-lineage", drawing=f"{base}/lineage.svg")
    assert {"lineage", "robot"} <= series_drawn(lineage)  # the ancestors, and it marked
    assert ">generation born<" in lineage and f">robot {robot_id}<" in lineage
    ancestors = [str(a["robot_id"]) for a in chosen["lineage"]]
    links = page.get_by_test_id("lineage-link")
    expect(links).to_have_count(len(ancestors))
    assert [links.nth(i).get_attribute("data-robot-id") for i in range(len(ancestors))] == ancestors

    learning = _chart(page, "chart-learning", drawing=f"{base}/learning.svg")
    assert {"sample", "best_so_far"} <= series_drawn(learning)
    assert ">sample<" in learning
    assert len(samples) == chosen["evaluations"]

    survived = page.get_by_test_id("robot-survived")
    expect(survived).to_have_attribute(
        "data-generations", ",".join(str(g) for g in chosen["survived"])
    )
    expect(panel.locator('[data-fact="fitness"]')).to_have_text(f"{chosen['fitness']:.3f} m")

    expect(page.get_by_test_id("robot-downloads")).to_contain_text(
        f"python -m mujoco.viewer --mjcf run-{live.run_id}-robot-{robot_id}.xml"
    )
    with page.expect_download() as info:
        page.get_by_test_id("robot-download-mjcf").click()
    assert info.value.suggested_filename == f"run-{live.run_id}-robot-{robot_id}.xml"
    xml = Path(info.value.path()).read_text(encoding="utf-8")
    model = mujoco.MjModel.from_xml_string(xml)
    assert model.nu == robot.develop(robot.loads(json.dumps(chosen["genome"]))).hinge_count > 0
    for testid, key, suffix in (
        ("robot-download-genome", "genome", ""),
        ("robot-download-learned", "learned_genome", "-learned"),
    ):
        with page.expect_download() as info:
            page.get_by_test_id(testid).click()
        assert info.value.suggested_filename == f"run-{live.run_id}-robot-{robot_id}{suffix}.json"
        assert json.loads(Path(info.value.path()).read_text(encoding="utf-8")) == chosen[key]

    shot = panel.screenshot()
    assert shot[:8] == b"\x89PNG\r\n\x1a\n" and len(shot) > 10_000
    Path("/tmp/robot_panel.png").write_bytes(shot)

    page.reload()  # the robot is in the URL with its run: a reload shows it again
    _panel(page, robot_id)
    expect(page.get_by_test_id("detail-title")).to_have_text(f"Run {live.run_id}")

    parent = chosen["lineage"][0]["robot_id"]  # an ancestor's link opens its own panel
    page.get_by_test_id("lineage-link").first.click()
    _panel(page, parent)
    parent_detail = live.get(f"/runs/{live.run_id}/robots/{parent}")
    parent_base = f"runs/{live.run_id}/robots/{parent}/charts"
    svg = _chart(page, "chart-lineage", drawing=f"{parent_base}/lineage.svg")
    assert f">robot {parent}<" in svg and "lineage" in series_drawn(svg)
    assert parent_detail["lineage"] == chosen["lineage"][1:]
    expect(row).to_have_attribute("aria-selected", "false")

    page.get_by_test_id("robot-close").click()
    expect(page.get_by_test_id("robot-panel")).to_be_hidden()
    assert page.evaluate("() => location.hash") == f"#run={live.run_id}"
    watched.check()


@pytest.mark.browser
def test_the_launch_form_shows_the_apis_422_then_queues_a_run(live: Live, watched: Watched) -> None:
    from playwright.sync_api import expect

    page = watched.page
    page.goto(f"{live.base}/?refresh=0")
    expect(_row(page, live.run_id)).to_be_visible()
    before = live.get("/runs")

    overrides = {"population_size": -1, "mutation.sigma": 3}
    refused = live.post("/runs", {"preset": "quick", "overrides": overrides})
    assert refused.status_code == 422
    problems = refused.json()["detail"]
    assert [p["loc"][-1] for p in problems] == ["population_size", "mutation.sigma"]
    page.fill("#launch-overrides", json.dumps(overrides))
    page.click("#launch-submit")
    shown = page.get_by_test_id("launch-errors").locator("li")
    expect(shown).to_have_text([p["msg"] for p in problems])  # the API's words, each field
    expect(shown.first).to_contain_text("population_size")
    expect(page.locator("#launch-overrides")).to_have_attribute("aria-invalid", "true")
    assert live.get("/runs") == before  # nothing written
    with live.sessions() as session:
        assert len(db.list_runs(session)) == len(before)

    page.fill("#launch-overrides", "")
    page.fill("#launch-seed", "seven")
    page.click("#launch-submit")
    expect(shown).to_have_count(1)
    expect(shown).to_contain_text("seed: ")
    expect(page.locator("#launch-seed")).to_have_attribute("aria-invalid", "true")
    expect(page.locator("#launch-overrides")).not_to_have_attribute("aria-invalid", "true")
    expect(page.get_by_test_id("run-row")).to_have_count(len(before))

    page.fill("#launch-overrides", "{not json")
    page.click("#launch-submit")
    expect(page.get_by_test_id("launch-errors")).to_contain_text("overrides: not valid JSON")

    page.select_option("#launch-preset", "quick")
    page.fill("#launch-seed", "11")
    page.fill("#launch-name", "from the page")
    page.fill("#launch-overrides", json.dumps({"generations": 1, "population_size": 4}))
    page.click("#launch-submit")
    expect(page.get_by_test_id("launch-errors").locator("li")).to_have_count(0)
    expect(page.locator("#launch-overrides")).not_to_have_attribute("aria-invalid", "true")
    after = live.get("/runs")
    assert len(after) == len(before) + 1
    new = after[-1]
    assert new["status"] == "queued" and new["name"] == "from the page" and new["seed"] == 11
    config = live.get(f"/runs/{new['id']}")["config"]
    assert config["generations"] == 1 and config["population_size"] == 4
    expect(page.get_by_test_id("launch-status")).to_have_text(f"Run {new['id']} queued.")
    row = _row(page, new["id"])
    expect(row).to_have_attribute("data-status", "queued")
    expect(row).to_have_attribute("aria-selected", "true")  # the new run is the one watched
    expect(page.get_by_test_id("detail-title")).to_have_text(f"Run {new['id']}: from the page")

    page.once("dialog", lambda dialog: dialog.accept())
    page.get_by_test_id("cancel-run").click()
    expect(row).to_have_attribute("data-status", "cancelled")
    assert live.get(f"/runs/{new['id']}")["status"] == "cancelled"
    expect(page.get_by_test_id("cancel-run")).to_be_hidden()
    watched.check(expected_statuses=(422,))


@pytest.mark.browser
def test_it_refreshes_itself_and_keeps_the_selection(live: Live, watched: Watched) -> None:
    from playwright.sync_api import expect

    page = watched.page
    page.goto(f"{live.base}/?refresh=1")
    expect(page.get_by_test_id("refresh-status")).to_contain_text("refreshing every 1 s")
    _select(page, live.run_id)
    created = live.post("/runs", {"preset": "quick", "name": "from outside"})
    assert created.status_code == 201
    other = created.json()["id"]
    try:
        expect(_row(page, other)).to_have_attribute("data-status", "queued", timeout=10_000)
        refreshes = page.locator("body").get_attribute("data-refreshes")
        expect(page.locator("body")).not_to_have_attribute("data-refreshes", refreshes or "")
        expect(_row(page, live.run_id)).to_have_attribute("aria-selected", "true")
        expect(_row(page, other)).to_have_attribute("aria-selected", "false")
        expect(page.get_by_test_id("detail-title")).to_have_text(f"Run {live.run_id}")
        assert {"diversity", "diversity_paper"} <= series_drawn(_chart(page, "chart-diversity"))

        page.reload()  # the selection is in the URL: a reload keeps it too
        expect(page.get_by_test_id("detail-title")).to_have_text(f"Run {live.run_id}")
        expect(_row(page, live.run_id)).to_have_attribute("aria-selected", "true")
    finally:
        assert live.post(f"/runs/{other}/cancel").status_code == 200

    page.clock.install()
    page.goto(f"{live.base}/?refresh=0")
    expect(page.get_by_test_id("refresh-status")).to_contain_text("auto-refresh off")
    expect(page.locator("body")).to_have_attribute("data-refreshes", "1")
    page.clock.fast_forward("01:00")  # a minute on the page's clock: no timer was set
    page.evaluate("() => new Promise((done) => setTimeout(done, 0))")
    expect(page.locator("body")).to_have_attribute("data-refreshes", "1")
    watched.check()


@pytest.mark.browser
def test_the_best_robots_show_their_bodies_and_the_panel_plays_the_gait(
    live: Live, watched: Watched
) -> None:
    """Real pictures from the server: the thumbnails load (320 pixels wide, the app's
    default still), the strip has one robot per generation, and the robot panel's video
    element plays the real MP4 after the 202s."""
    from playwright.sync_api import expect

    page = watched.page
    page.goto(f"{live.base}/?refresh=0")
    _select(page, live.run_id)
    best = live.get(f"/runs/{live.run_id}/best", limit=BEST_LIMIT)
    thumbs = page.get_by_test_id("best-thumb")
    expect(thumbs).to_have_count(len(best))
    page.wait_for_function(
        "() => [...document.querySelectorAll('[data-testid=best-thumb]')]"
        ".every((img) => img.complete && img.naturalWidth === 320)",
        timeout=120_000,
    )
    robots = live.get(f"/runs/{live.run_id}/robots", limit=1000)
    generations = sorted({r["generation"] for r in robots if r["status"] == "done"})
    strip = page.get_by_test_id("strip-item")
    expect(strip).to_have_count(len(generations))
    assert [strip.nth(i).get_attribute("data-generation") for i in range(len(generations))] == [
        str(g) for g in generations
    ]
    expect(page.get_by_test_id("media-message")).to_have_count(0)

    page.get_by_test_id("best-row").first.click()
    _panel(page, best[0]["robot_id"])
    page.wait_for_function(
        "() => { const v = document.querySelector('[data-testid=robot-video]');"
        " return v.dataset.ready === 'true' && v.readyState >= 2 && !v.paused"
        " && v.currentTime > 0 && v.videoWidth === 320; }",
        timeout=180_000,
    )
    expect(page.get_by_test_id("robot-video")).to_be_visible()
    assert any(u.endswith(f"/robots/{best[0]['robot_id']}/video.mp4") for u in watched.requests)
    watched.check()


class _NoGL(MediaStore):
    """A server that cannot draw: what a host without OpenGL answers."""

    REASON = "cannot render: MUJOCO_GL='bogus' is not a backend MuJoCo knows"

    def still(self, name: str, trial: Any) -> Path:
        raise RenderError(self.REASON)

    def video(self, name: str, trial: Any) -> Any:
        raise RenderError(self.REASON)


@pytest.fixture
def no_gl(live: Live, tmp_path: Path) -> Iterator[str]:
    """A second server over the same database whose media store cannot draw."""
    store = _NoGL(directory=tmp_path / "media", still=View(), video=View())
    listener = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    listener.bind(("127.0.0.1", 0))
    port = listener.getsockname()[1]
    app = create_app(database_url=live.url, media=store)
    server = uvicorn.Server(uvicorn.Config(app, log_level="warning", lifespan="on"))
    thread = threading.Thread(target=server.run, kwargs={"sockets": [listener]}, daemon=True)
    thread.start()
    deadline = time.monotonic() + 30
    while not server.started:
        assert thread.is_alive() and time.monotonic() < deadline, "uvicorn did not start"
        time.sleep(0.05)
    try:
        yield f"http://127.0.0.1:{port}"
    finally:
        server.should_exit = True
        thread.join(15)
        listener.close()


@pytest.mark.browser
def test_a_server_that_cannot_draw_shows_why_in_the_pictures_place(
    live: Live, no_gl: str, browser: BrowserContext
) -> None:
    from playwright.sync_api import expect

    page = browser.new_page()
    errors: list[str] = []
    page.on("pageerror", lambda error: errors.append(str(error)))
    try:
        page.goto(f"{no_gl}/?refresh=0")
        _select(page, live.run_id)
        best = live.get(f"/runs/{live.run_id}/best", limit=BEST_LIMIT)
        messages = page.locator('[data-testid="best-table"] [data-testid="media-message"]')
        expect(messages).to_have_count(len(best))
        expect(messages.first).to_have_text(_NoGL.REASON)
        expect(page.get_by_test_id("best-thumb")).to_have_count(0)
        page.get_by_test_id("best-row").first.click()
        status = page.get_by_test_id("robot-video-status")
        expect(status).to_have_text(f"No video: {_NoGL.REASON}")
        expect(status).to_have_attribute("data-failed", "true")
        expect(page.get_by_test_id("robot-video")).to_be_hidden()
        assert errors == []  # a 503 is a message, never a script error
    finally:
        page.close()


@pytest.mark.browser
def test_the_charts_are_drawn_again_when_a_generation_is_written(
    live: Live, watched: Watched
) -> None:
    """The page asks the server for a run's charts again when its poll sees new
    generations: a queued run's chart says it has no data, the same chart after the run
    was driven draws its series."""
    from playwright.sync_api import expect

    created = live.post(
        "/runs",
        {"preset": "quick", "overrides": {**TINY, "generations": 1}, "seed": 5, "name": "growing"},
    )
    assert created.status_code == 201, created.text
    run_id = created.json()["id"]
    page = watched.page
    page.goto(f"{live.base}/?refresh=1")
    _select(page, run_id)
    img = page.get_by_test_id("chart-fitness-generations")
    empty = _chart(page, "chart-fitness-generations")
    assert "no data yet" in empty and not {"best", "mean"} & series_drawn(empty)
    before = img.get_attribute("src") or ""
    assert drive_all(live.sessions) == 1
    expect(img).not_to_have_attribute("src", before, timeout=60_000)
    expect(page.get_by_test_id("detail")).to_have_attribute("data-generations", "2")
    # A poll may have caught the run between its generations and fetched that chart first:
    # wait for the chart of the finished run, which the API gives now.
    final = live.text(f"/runs/{run_id}/charts/fitness-generations.svg")
    deadline = time.monotonic() + 60
    while (svg := _chart(page, "chart-fitness-generations")) != final:
        assert time.monotonic() < deadline, "the page never showed the finished run's chart"
        page.wait_for_timeout(250)
    assert {"best", "mean", "best_so_far"} <= series_drawn(svg)
    assert {"diversity", "diversity_paper"} <= series_drawn(_chart(page, "chart-diversity"))
    watched.check()


@pytest.mark.browser
def test_a_studys_runs_show_their_condition_and_seed(live: Live, watched: Watched) -> None:
    from playwright.sync_api import expect

    design = {
        "name": "tiny",
        "preset": "quick",
        "seeds": [4, 5],
        "factors": {"learning_budget": [2, 1]},
    }
    created = live.post("/studies", {"design": design})
    assert created.status_code == 201, created.text
    study = created.json()
    runs = [run["id"] for condition in study["conditions"] for run in condition["runs"]]
    try:
        page = watched.page
        page.goto(f"{live.base}/?refresh=0")
        last = _row(page, runs[-1])
        expect(last.locator('[data-col="condition"]')).to_have_text("1")
        expect(last.locator('[data-col="condition"]')).to_have_attribute(
            "title", "learning_budget=1"
        )
        expect(last.locator('[data-col="seed"]')).to_have_text("5")
        expect(_row(page, live.run_id).locator('[data-col="condition"]')).to_have_text("–")
        watched.check()
    finally:
        assert live.post(f"/studies/{study['id']}/cancel").status_code == 200


@pytest.mark.browser
def test_a_studys_view_draws_each_conditions_mean_and_spread(live: Live, watched: Watched) -> None:
    from playwright.sync_api import expect

    design = {
        "name": "live",
        "preset": "quick",
        "seeds": [1, 2],
        "base": {k: v for k, v in TINY.items() if k != "learning_budget"},
        "factors": {"learning_budget": [2, 1]},
    }
    created = live.post("/studies", {"design": design})
    assert created.status_code == 201, created.text
    study = created.json()
    assert drive_all(live.sessions) == 4
    page = watched.page
    page.set_viewport_size({"width": 1024, "height": 900})
    page.goto(f"{live.base}/?refresh=0")
    page.locator(f'[data-testid="study-button"][data-study-id="{study["id"]}"]').click()
    view = page.get_by_test_id("study")
    expect(view).to_have_attribute("data-study-id", str(study["id"]))
    base = f"studies/{study['id']}/charts"
    for name in (
        "fitness-generation",
        "fitness-evaluations",
        "diversity-generation",
        "diversity-evaluations",
    ):
        svg = _chart(page, f"study-{name}", drawing=f"{base}/{name}.svg?band=std")
        assert {"series-0", "series-1"} <= series_drawn(svg), name  # each condition's line
        assert ">learning_budget=2<" in svg and ">learning_budget=1<" in svg, name
    expect(page.get_by_test_id("study-condition")).to_have_count(2)
    expect(page.get_by_test_id("study-test")).to_have_count(1)
    std = _chart(page, "study-fitness-generation")
    page.get_by_test_id("study-band").select_option("ci")
    expect(view).to_have_attribute("data-band", "ci")
    ci = _chart(page, "study-fitness-generation", drawing=f"{base}/fitness-generation.svg?band=ci")
    assert ci != std and "95 % CI" in ci  # the spread drawn again, as a confidence interval
    run_id = study["conditions"][1]["runs"][0]["id"]
    page.locator(f'[data-testid="study-run"][data-run-id="{run_id}"]').click()
    expect(page.get_by_test_id("detail-title")).to_contain_text(f"Run {run_id}")
    width = page.evaluate("() => document.documentElement.scrollWidth")
    assert width <= 1024  # no horizontal scrolling at 1024 px
    watched.check()


@pytest.mark.browser
def test_the_run_panel_shows_the_physics_stack_and_why_a_run_waits(
    live: Live, watched: Watched
) -> None:
    """A run recorded with a stack shows its fingerprint and the stack's line (as
    ``worker.stack.describe`` writes it) and, while it waits, why; one recorded without a
    stack (before runs stored theirs) shows unknown and no waiting note."""
    from playwright.sync_api import expect

    from robofarm.coordinator.config import build_config
    from robofarm.worker import stack

    recorded = stack.current(native_filter=False).as_dict()
    note = "no node of the farm has physics 0123456789abcdef (mujoco 4.0.1)"
    config = build_config(preset="quick", overrides={**TINY, "seed": 9}).model_dump(mode="json")
    with live.sessions() as session:
        stacked = db.create_run(session, config=config, seed=9, name="stacked", stack=recorded)
        db.set_run_waiting(session, stacked, note)
        old = db.create_run(session, config=config, seed=9, name="recorded before stacks")
        session.commit()
    try:
        page = watched.page
        page.goto(f"{live.base}/?refresh=0")
        _select(page, stacked)
        expect(page.locator('[data-fact="fingerprint"]')).to_have_text(recorded["fingerprint"])
        expect(page.get_by_test_id("detail-stack")).to_have_text(stack.describe(recorded))
        expect(page.get_by_test_id("detail-stack")).to_contain_text(
            f"mujoco {recorded['packages']['mujoco']}, numpy {recorded['packages']['numpy']}"
        )
        expect(page.get_by_test_id("detail-waiting")).to_be_visible()
        expect(page.get_by_test_id("detail-waiting")).to_have_text(f"Waiting: {note}")

        _select(page, old)
        assert live.get(f"/runs/{old}")["fingerprint"] == "unknown"
        expect(page.locator('[data-fact="fingerprint"]')).to_have_text("unknown")
        expect(page.get_by_test_id("detail-stack")).to_have_text("unknown")
        expect(page.get_by_test_id("detail-waiting")).to_be_hidden()
        width = page.evaluate("() => document.documentElement.scrollWidth")
        assert width <= 1400  # the long stack line wraps: no horizontal scrolling
        watched.check()
    finally:
        for run_id in (stacked, old):
            assert live.post(f"/runs/{run_id}/cancel").status_code == 200


# ---- the API's docs pages, offline ------------------------------------------------


def _loopback_only(page: Page, base: str) -> list[str]:
    """Route every request of ``page``: those to ``base`` go through, any other is
    refused and listed (the list returned), so a CDN script cannot load, even by luck."""
    foreign: list[str] = []

    def route(route: Route) -> None:
        url = route.request.url
        if url.startswith((f"{base}/", "data:", "blob:")):
            route.continue_()
        else:
            foreign.append(url)
            route.abort()

    page.route("**/*", route)
    return foreign


def _operations(live: Live) -> int:
    paths: dict[str, dict[str, Any]] = live.get("/openapi.json")["paths"]
    return sum(len(operations) for operations in paths.values())


@pytest.mark.browser
def test_swagger_ui_lists_every_operation_from_this_server_alone(
    live: Live, watched: Watched
) -> None:
    """/docs: Swagger UI 5 reads the OpenAPI 3.1 schema and lists every operation, its
    files from this server; nothing is even attempted elsewhere (the validator badge
    included)."""
    from playwright.sync_api import expect

    page = watched.page
    foreign = _loopback_only(page, live.base)
    page.goto(f"{live.base}/docs")
    expect(page.locator(".swagger-ui .info .title")).to_contain_text("robofarm")
    expect(page.locator(".swagger-ui .info .title")).to_contain_text("OAS 3.1")
    expect(page.locator(".opblock")).to_have_count(_operations(live))
    expect(page.locator(".opblock-summary-path", has_text="/runs/{run_id}/best")).to_have_count(1)
    page.locator(".opblock-summary", has_text="/runs/{run_id}/best").first.click()
    expect(page.locator(".opblock-body .parameters").first).to_contain_text("limit")
    expect(page.locator(".errors-wrapper")).to_have_count(0)  # no schema error shown
    assert foreign == []
    assert any(u.endswith("/docs/static/swagger-ui-bundle.js") for u in watched.requests)
    watched.check()


@pytest.mark.browser
def test_redoc_renders_every_operation_from_this_server_alone(live: Live, watched: Watched) -> None:
    from playwright.sync_api import expect

    page = watched.page
    foreign = _loopback_only(page, live.base)
    page.goto(f"{live.base}/redoc")
    expect(page.locator("h1", has_text="robofarm")).to_be_visible(timeout=60_000)
    expect(page.locator("[id^='tag/'][id*='/operation/']")).to_have_count(_operations(live))
    expect(page.locator("h2", has_text="Launch Run")).to_have_count(1)
    expect(page.get_by_text("Something went wrong")).to_have_count(0)
    expect(page.locator("img[alt='redocly logo']")).to_have_count(0)  # left out
    assert foreign == []
    assert any(u.endswith("/docs/static/redoc.standalone.js") for u in watched.requests)
    watched.check()


# ---- a server that needs its token -------------------------------------------------

TOKEN = "dashboard-test-token"


@pytest.fixture
def guarded_base(live: Live) -> Iterator[str]:
    """A second server over the live database that needs its token for every request
    (``auth_reads``) but the page and its files."""
    listener = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    listener.bind(("127.0.0.1", 0))
    port = listener.getsockname()[1]
    app = create_app(database_url=live.url, api_token=TOKEN, auth_reads=True)
    server = uvicorn.Server(uvicorn.Config(app, log_level="warning", lifespan="on"))
    thread = threading.Thread(target=server.run, kwargs={"sockets": [listener]}, daemon=True)
    thread.start()
    deadline = time.monotonic() + 30
    while not server.started:
        assert thread.is_alive() and time.monotonic() < deadline, "uvicorn did not start"
        time.sleep(0.05)
    try:
        yield f"http://127.0.0.1:{port}"
    finally:
        server.should_exit = True
        thread.join(15)
        listener.close()


@pytest.mark.browser
def test_a_guarded_server_asks_for_its_token_once_then_shows_the_runs(
    browser: BrowserContext, live: Live, guarded_base: str
) -> None:
    from playwright.sync_api import Dialog, expect

    assert httpx.get(f"{guarded_base}/runs", timeout=10).status_code == 401
    page = browser.new_page()
    prompts: list[str] = []
    sent: list[str | None] = []

    def on_dialog(dialog: Dialog) -> None:
        prompts.append(dialog.message)
        dialog.accept(TOKEN)

    page.on("dialog", on_dialog)
    page.on(
        "request",
        lambda request: (
            sent.append(request.headers.get("authorization")) if "/runs" in request.url else None
        ),
    )
    try:
        page.goto(f"{guarded_base}/?refresh=0")
        row = _row(page, live.run_id)
        expect(row).to_have_attribute("data-status", "finished")
        _row(page, live.run_id).click()
        page.wait_for_selector(
            f'[data-testid="detail"][data-generations]:has-text("Run {live.run_id}")'
        )
        page.reload()  # the token is kept for the tab: no second question
        expect(_row(page, live.run_id)).to_have_attribute("data-status", "finished")
        assert len(prompts) == 1 and "token" in prompts[0], prompts
        assert f"Bearer {TOKEN}" in sent
        assert sent[-1] == f"Bearer {TOKEN}"
    finally:
        page.close()


@pytest.mark.browser
def test_a_guarded_server_shows_the_robots_pictures_and_plays_the_gait(
    browser: BrowserContext, live: Live, guarded_base: str
) -> None:
    """With ``auth_reads`` an ``<img>`` or ``<video>`` pointed at the media would get a
    401 (a tag cannot send the token): the page fetches them with its token, shows them
    from object URLs, and revokes each once it is no longer needed."""
    from playwright.sync_api import Response as Answer
    from playwright.sync_api import expect

    best = live.get(f"/runs/{live.run_id}/best", limit=BEST_LIMIT)
    first = f"/runs/{live.run_id}/robots/{best[0]['robot_id']}"
    for name in ("image.png", "video.mp4"):
        assert httpx.get(f"{guarded_base}{first}/{name}", timeout=10).status_code == 401
    page = browser.new_page()
    page.on("dialog", lambda dialog: dialog.accept(TOKEN))
    errors: list[str] = []
    page.on("pageerror", lambda error: errors.append(str(error)))
    media: list[tuple[str, int, str | None]] = []

    def on_response(response: Answer) -> None:
        if response.url.startswith(guarded_base) and response.url.endswith((".png", ".mp4")):
            media.append(
                (response.url, response.status, response.request.headers.get("authorization"))
            )

    page.on("response", on_response)
    try:
        page.goto(f"{guarded_base}/?refresh=0")
        _select(page, live.run_id)
        expect(page.get_by_test_id("best-thumb")).to_have_count(len(best))
        page.wait_for_function(
            "() => [...document.querySelectorAll('[data-testid=best-thumb]')]"
            ".every((img) => img.complete && img.naturalWidth === 320"
            " && img.src.startsWith('blob:'))",
            timeout=120_000,
        )
        expect(page.get_by_test_id("media-message")).to_have_count(0)
        # The charts too are fetched with the token (an <img> pointed at them would get a 401).
        assert (
            httpx.get(f"{guarded_base}/runs/{live.run_id}/charts/diversity.svg").status_code == 401
        )
        assert "diversity" in series_drawn(_chart(page, "chart-diversity"))
        thumb = page.get_by_test_id("best-thumb").first.get_attribute("src")
        assert _revoked(page, thumb)  # decoded: its object URL is let go of at once

        page.get_by_test_id("best-row").first.click()
        _panel(page, best[0]["robot_id"])
        playing = (
            "() => { const v = document.querySelector('[data-testid=robot-video]');"
            " return v.dataset.ready === 'true' && v.readyState >= 2 && !v.paused"
            " && v.currentTime > 0 && v.videoWidth === 320 && v.src.startsWith('blob:'); }"
        )
        page.wait_for_function(playing, timeout=180_000)
        shown = page.get_by_test_id("robot-video").get_attribute("src")
        assert not _revoked(page, shown, "video")
        page.get_by_test_id("best-row").nth(1).click()  # another robot: the old video goes
        _panel(page, best[1]["robot_id"])
        page.wait_for_function(playing, timeout=180_000)
        assert _revoked(page, shown, "video")
        assert page.get_by_test_id("robot-video").get_attribute("src") != shown

        assert {url.rsplit("/", 1)[-1] for url, _, _ in media} == {"image.png", "video.mp4"}
        for url, status, authorization in media:
            assert status in (200, 202), (url, status)  # never a 401
            assert authorization == f"Bearer {TOKEN}", url
        assert errors == []
    finally:
        page.close()


def _revoked(page: Page, src: str | None, tag: str = "img") -> bool:
    """Whether the object URL ``src`` was revoked: a new ``tag`` element cannot load it
    (the page's policy allows blob: pictures and videos, not fetching them)."""
    assert src is not None and src.startswith("blob:"), src
    result: bool = page.evaluate(
        """([src, tag]) => new Promise((resolve) => {
             const probe = document.createElement(tag);
             probe.addEventListener(tag === "img" ? "load" : "loadedmetadata",
               () => resolve(false));
             probe.addEventListener("error", () => resolve(true));
             probe.src = src;
           })""",
        [src, tag],
    )
    return result


@pytest.mark.browser
def test_the_jobs_list_shows_each_jobs_progress(live: Live, watched: Watched) -> None:
    from playwright.sync_api import expect

    from robofarm.coordinator.dispatch import LocalDispatcher
    from robofarm.coordinator.jobs import JobCoordinator

    made = [live.post("/jobs", {"runs": [live.run_id], "samples": 2}) for _ in range(2)]
    assert [m.status_code for m in made] == [201, 201], made[0].text
    first, second = (m.json()["id"] for m in made)
    JobCoordinator(sessions=live.sessions, dispatcher=LocalDispatcher()).run(first)
    page = watched.page
    page.set_viewport_size({"width": 1024, "height": 900})
    page.goto(f"{live.base}/?refresh=0")
    done = page.locator(f'[data-testid="job-row"][data-job-id="{first}"]')
    expect(done).to_have_attribute("data-status", "finished")
    expect(done.locator('[data-col="robots"]')).to_have_text("4 / 4")
    expect(done.locator('[data-col="evaluations"]')).to_have_text("8 / 8")
    expect(done.locator('[data-col="source"]')).to_have_text(f"runs {live.run_id}")
    waiting = page.locator(f'[data-testid="job-row"][data-job-id="{second}"]')
    expect(waiting.locator('[data-col="progress"]')).to_have_attribute("data-fraction", "0")
    expect(page.get_by_test_id("jobs-table")).to_be_visible()
    assert page.evaluate("() => document.documentElement.scrollWidth") <= 1024
    assert live.post(f"/jobs/{second}/cancel").status_code == 200
    watched.check()
