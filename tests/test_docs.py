"""The documentation site builds with -W, offline, and works in a browser.

One session-scoped build (``sphinx -W`` from scratch into a temporary folder,
notebooks executed) serves every test here; set ``MANIPCTL_DOCS_BUILD`` to an
existing HTML folder (e.g. ``docs/_build/html`` after ``docs/build.sh``) to
test that build instead.

The browser test drives Debian's chromium (``/usr/bin/chromium``) with
Playwright over a local HTTP server.  Without chromium or Playwright it is
skipped with the reason -- except under CI (``CI=true``), where it fails:
CI must never silently skip it.
"""

from __future__ import annotations

import functools
import http.server
import inspect
import os
import re
import subprocess
import sys
import threading
from pathlib import Path
from urllib.parse import urlparse

import pytest

ROOT = Path(__file__).resolve().parent.parent
DOCS = ROOT / "docs"
CHROMIUM = Path(os.environ.get("MANIPCTL_CHROMIUM", "/usr/bin/chromium"))
IN_CI = os.environ.get("CI", "").lower() == "true"
CHROMIUM_ARGS = ["--no-sandbox", "--disable-background-networking",
                 "--disable-gpu", "--disable-component-update",
                 "--disable-sync", "--no-first-run"]

pytest.importorskip("sphinx")
pytest.importorskip("myst_nb")


# The first test pays for the whole build (notebooks executed): allow it more
# than the suite's per-test timeout.
pytestmark = pytest.mark.timeout(1200)


def _build_env():
    env = dict(os.environ)
    env.pop("MPLBACKEND", None)     # would silently drop every notebook plot
    env.pop("MANIPCTL_DOCS_ONLINE", None)
    env["PYTHONPATH"] = os.pathsep.join(
        [str(ROOT)] + [p for p in env.get("PYTHONPATH", "").split(os.pathsep) if p])
    return env


@pytest.fixture(scope="session")
def site(tmp_path_factory):
    """Path of a built HTML site (built here with -W unless given)."""
    given = os.environ.get("MANIPCTL_DOCS_BUILD")
    if given:
        path = Path(given)
        assert (path / "index.html").is_file(), f"no built site in {path}"
        return path
    base = tmp_path_factory.mktemp("docs")
    out = base / "html"
    cmd = [sys.executable, "-m", "sphinx", "-W", "--keep-going", "-b", "html",
           "-d", str(base / "doctrees"), str(DOCS), str(out)]
    proc = subprocess.run(cmd, cwd=ROOT, env=_build_env(), capture_output=True,
                          text=True, timeout=900)
    log = proc.stdout[-4000:] + "\n" + proc.stderr[-8000:]
    assert proc.returncode == 0, f"sphinx -W failed:\n{log}"
    return out


def _html(site, page):
    return (site / page).read_text(encoding="utf-8")


# ---------------------------------------------------------------------------
# Static checks of the built pages
# ---------------------------------------------------------------------------

def test_build_passes_with_warnings_as_errors(site):
    assert (site / "index.html").is_file()
    for page in ("getting-started.html", "errata.html", "changelog.html",
                 "cli.html", "bad-input.html", "notebooks.html",
                 "api/index.html", "guide/model.html", "guide/controllers.html",
                 "guide/linear.html", "guide/design.html",
                 "guide/reproduce.html", "guide/speed.html"):
        assert (site / page).is_file(), page


def test_landing_page_shows_the_block_diagram(site):
    html = _html(site, "index.html")
    assert "block-diagram.svg" in html
    assert (site / "_static" / "block-diagram.svg").is_file()


def test_every_notebook_is_rendered_with_its_figures(site):
    sources = sorted((ROOT / "notebooks").glob("[0-9][0-9]-*.md"))
    assert len(sources) >= 7
    for src in sources:
        page = site / "notebooks" / (src.stem + ".html")
        assert page.is_file(), f"{src.name} not rendered"
        html = page.read_text(encoding="utf-8")
        images = re.findall(r'<img[^>]+src="([^"]+\.png)"', html)
        assert images, f"{page.name}: no figure (MPLBACKEND leaked into the kernel?)"
        for img in images:
            assert (page.parent / img).resolve().is_file(), f"{page.name}: {img} missing"
        assert "&lt;Figure size" not in html, f"{page.name}: a figure rendered as text"
        assert "Traceback" not in html, f"{page.name}: an error was rendered"


def test_no_page_loads_anything_from_the_network(site):
    pattern = re.compile(r'<(?:script|link|img)[^>]+(?:src|href)="(https?:)?//[^"]+"')
    offenders = {}
    for page in site.rglob("*.html"):
        found = pattern.findall(page.read_text(encoding="utf-8"))
        if found:
            offenders[str(page.relative_to(site))] = found
    assert not offenders, offenders
    assert (site / "_static" / "mathjax" / "tex-chtml.js").is_file()


def test_api_page_of_simulate_lists_every_parameter(site):
    from manipctl.sim.engine import simulate
    html = _html(site, "api/generated/manipctl.sim.engine.html")
    start = html.index('id="manipctl.sim.engine.simulate"')
    section = html[start:start + 60000]
    for name in inspect.signature(simulate).parameters:
        # numpydoc renders "rtol, atol : float" as one <strong> term
        assert re.search(rf"<strong>[^<]*\b{name}\b[^<]*</strong>", section), name


def test_every_public_module_has_an_api_page(site):
    sys.path.insert(0, str(DOCS))
    try:
        from conf import public_modules  # noqa: PLC0415
    finally:
        sys.path.remove(str(DOCS))
    for name in public_modules():
        if name != "manipctl":
            assert (site / "api" / "generated" / f"{name}.html").is_file(), name


def test_cli_reference_covers_every_subcommand(site):
    sys.path.insert(0, str(DOCS / "_ext"))
    try:
        from cli_help import subcommands  # noqa: PLC0415
    finally:
        sys.path.remove(str(DOCS / "_ext"))
    from manipctl.cli import build_parser
    html = _html(site, "cli.html")
    subs = subcommands(build_parser())
    assert subs
    for name, sub, _help in subs:
        assert f"manipctl {name}" in html, name
        for action in sub._actions:
            for opt in action.option_strings:
                if opt.startswith("--"):
                    assert opt in html, f"{name} {opt}"


def test_getting_started_first_simulation_runs(tmp_path):
    text = (DOCS / "getting-started.md").read_text(encoding="utf-8")
    blocks = re.findall(r"```python\n(.*?)```", text, re.S)
    assert blocks, "getting started has a Python example"
    code = blocks[0]
    assert len([ln for ln in code.splitlines() if ln.strip()]) <= 10
    env = _build_env()
    env["MPLBACKEND"] = "Agg"
    proc = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, env=env,
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert (tmp_path / "lyapunov.png").is_file()


# ---------------------------------------------------------------------------
# The browser test
# ---------------------------------------------------------------------------

def _browser_or_skip():
    reason = None
    if not CHROMIUM.exists():
        reason = (f"{CHROMIUM} not found (Debian: apt-get install -y chromium); "
                  "the browser test needs it")
    else:
        try:
            import playwright.sync_api  # noqa: F401
        except ImportError:
            reason = "the playwright Python package is not installed"
    if reason:
        if IN_CI:
            pytest.fail(f"CI=true and the browser test cannot run: {reason}")
        pytest.skip(reason)


class _QuietHandler(http.server.SimpleHTTPRequestHandler):
    def log_message(self, *args):
        pass


@pytest.fixture(scope="module")
def server(site):
    handler = functools.partial(_QuietHandler, directory=str(site))
    httpd = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    thread = threading.Thread(target=httpd.serve_forever, daemon=True)
    thread.start()
    try:
        yield f"http://127.0.0.1:{httpd.server_address[1]}"
    finally:
        httpd.shutdown()
        httpd.server_close()


@pytest.fixture(scope="module")
def browser_page(server):
    _browser_or_skip()
    from playwright.sync_api import sync_playwright

    problems = []
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=str(CHROMIUM),
                                    args=CHROMIUM_ARGS, headless=True)
        context = browser.new_context(viewport={"width": 1280, "height": 900})
        local = urlparse(server).netloc

        def route(route_):
            url = route_.request.url
            if urlparse(url).netloc == local or url.startswith(("data:", "blob:")):
                route_.continue_()
            else:
                problems.append(f"external request: {url}")
                route_.abort()

        context.route("**/*", route)
        page = context.new_page()
        page.on("requestfailed",
                lambda r: problems.append(f"failed: {r.url} ({r.failure})"))
        page.on("response", lambda r: r.status >= 400 and problems.append(
            f"HTTP {r.status}: {r.url}"))
        page.on("pageerror", lambda e: problems.append(f"page error: {e}"))
        page.set_default_timeout(30000)
        yield page, server, problems
        context.close()
        browser.close()


def _wait_for_mathjax(page):
    page.wait_for_function(
        "window.MathJax && MathJax.startup && MathJax.startup.promise"
        " && document.querySelectorAll('mjx-container').length > 0")
    page.evaluate("MathJax.startup.promise")


def _raw_math_left(page):
    return page.evaluate(r"""() => {
        const main = document.querySelector('main') || document.body;
        const text = main.innerText;
        return ['\\(', '\\)', '\\[', '$$'].filter(s => text.includes(s));
    }""")


def _broken_images(page, selector="img"):
    return page.evaluate("""(sel) => Array.from(document.querySelectorAll(sel))
        .filter(i => !(i.complete && i.naturalWidth > 0)).map(i => i.src)""",
                         selector)


def test_browser_landing_page(browser_page):
    page, base, problems = browser_page
    page.goto(f"{base}/index.html", wait_until="load")
    assert "manipctl" in page.title()
    assert page.locator("img[src*='block-diagram']").count() == 1
    assert not _broken_images(page)
    _wait_for_mathjax(page)
    assert not _raw_math_left(page)
    assert not problems, problems


def test_browser_notebook_page_figures_and_math(browser_page):
    page, base, problems = browser_page
    page.goto(f"{base}/notebooks/05-lyapunov.html", wait_until="load")
    figures = page.locator("div.cell_output img")
    assert figures.count() >= 3
    widths = page.evaluate("""() => Array.from(
        document.querySelectorAll('div.cell_output img')).map(i => i.naturalWidth)""")
    assert all(w > 0 for w in widths), widths
    _wait_for_mathjax(page)
    assert page.locator("mjx-container").count() >= 5
    assert not _raw_math_left(page)
    assert not problems, problems


def test_browser_api_page_of_simulate(browser_page):
    from manipctl.sim.engine import simulate
    page, base, problems = browser_page
    page.goto(f"{base}/api/generated/manipctl.sim.engine.html", wait_until="load")
    entry = page.locator("dl.py.function:has(dt#manipctl\\.sim\\.engine\\.simulate)")
    assert entry.count() == 1
    text = entry.inner_text()
    for name in inspect.signature(simulate).parameters:
        assert name in text, name
    assert "Parameters" in text and "Returns" in text
    assert not problems, problems


def test_browser_every_page_loads_its_local_resources(browser_page, site):
    page, base, problems = browser_page
    pages = ["getting-started.html", "errata.html", "cli.html",
             "guide/model.html", "notebooks/01-arm-model.html"]
    for rel in pages:
        page.goto(f"{base}/{rel}", wait_until="load")
        assert not _broken_images(page), rel
    assert not problems, problems


def test_mathjax_pypi_fallback_matches_npm(tmp_path):
    # A machine without npm takes MathJax from a PyPI wheel of the same
    # release: both routes must give the same es5 tree of the same version
    # (the wheel's bundles are an equivalent re-minification, so not the
    # same bytes).
    import importlib.util
    import shutil as _shutil

    if _shutil.which("npm") is None:
        pytest.skip("npm is not installed: nothing to compare the wheel with")
    spec = importlib.util.spec_from_file_location(
        "_vendor_mathjax", DOCS / "_ext" / "vendor_mathjax.py")
    vm = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(vm)
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    npm = vm._fetch_npm(vm.MATHJAX_VERSION, tmp_path / "a")
    pypi = vm._fetch_pypi(vm.MATHJAX_VERSION, tmp_path / "b")
    files = sorted(p.relative_to(npm) for p in npm.rglob("*") if p.is_file())
    assert (npm / "tex-chtml.js").is_file() and len(files) > 50
    assert files == sorted(p.relative_to(pypi) for p in pypi.rglob("*")
                           if p.is_file())
    marker = f'VERSION="{vm.MATHJAX_VERSION}"'
    for root in (npm, pypi):
        assert marker in (root / "tex-chtml.js").read_text(encoding="utf-8")
    for rel in files:
        a, b = (npm / rel).stat().st_size, (pypi / rel).stat().st_size
        assert abs(a - b) <= 0.001 * a + 64, (rel, a, b)
