"""The documentation site builds with -W, offline, and works in a browser.

One session-scoped build (``sphinx -W`` from scratch into a temporary folder)
serves every test here.  The lessons are executed before it through the
store the notebook tests share (``tests/conftest.py``, ``docs/_ext/nbstore.py``),
so a run of the suite executes each lesson once and the build only renders.
Set ``MANIPCTL_DOCS_BUILD`` to an existing HTML folder (e.g.
``docs/_build/html`` after ``docs/build.sh``) to test that build instead.

The browser tests drive Debian's chromium (``/usr/bin/chromium``) with
Playwright over a local HTTP server.  Without chromium or Playwright they are
skipped with the reason -- except under CI (``CI=true``), where they fail:
CI must never silently skip them.
"""

from __future__ import annotations

import functools
import html.parser
import http.server
import inspect
import json
import os
import re
import subprocess
import sys
import threading
from collections import Counter
from pathlib import Path
from urllib.parse import unquote, urldefrag, urlparse

import pytest

ROOT = Path(__file__).resolve().parent.parent
DOCS = ROOT / "docs"
CHROMIUM = Path(os.environ.get("MANIPCTL_CHROMIUM", "/usr/bin/chromium"))
IN_CI = os.environ.get("CI", "").lower() == "true"
CHROMIUM_ARGS = ["--no-sandbox", "--disable-background-networking",
                 "--disable-gpu", "--disable-component-update",
                 "--disable-sync", "--no-first-run"]
LESSONS = sorted((ROOT / "notebooks").glob("[0-9][0-9]-*.md"))


def _repository_url():
    """``[project.urls]`` Repository/Source/Homepage of pyproject, or None."""
    try:
        import tomllib
    except ModuleNotFoundError:      # Python 3.10
        import tomli as tomllib
    urls = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8")).get(
        "project", {}).get("urls", {})
    by_key = {k.lower(): v for k, v in urls.items()}
    return next((by_key[k] for k in ("repository", "source", "homepage") if k in by_key), None)


REPOSITORY_URL = _repository_url()

pytest.importorskip("sphinx")
pytest.importorskip("myst_nb")

# Everything that reads the built site is marked slow: the site fixture
# builds it (minutes of Sphinx, plus the lessons when they are not in the
# store).  The suite's per-test timeout would count that build against
# whichever test comes first; a loaded machine is slow, not wrong, so the
# bound here is only a backstop against a build that never ends.
pytestmark = pytest.mark.timeout(3600)


def _build_env():
    env = dict(os.environ)
    env.pop("MPLBACKEND", None)     # would silently drop every notebook plot
    env.pop("MANIPCTL_DOCS_ONLINE", None)
    env["PYTHONPATH"] = os.pathsep.join(
        [str(ROOT)] + [p for p in env.get("PYTHONPATH", "").split(os.pathsep) if p])
    return env


@pytest.fixture(scope="session")
def site(request, tmp_path_factory):
    """Path of a built HTML site (built here with -W unless given)."""
    given = os.environ.get("MANIPCTL_DOCS_BUILD")
    if given:
        path = Path(given)
        assert (path / "index.html").is_file(), f"no built site in {path}"
        return path
    # The lessons first, through the store the notebook tests share: the
    # build then only renders them, and a failing lesson is named here
    # rather than buried in a Sphinx traceback.
    executed = request.getfixturevalue("executed_notebooks")
    failed = {p.name: err for p, (_, err) in executed.items() if err}
    assert not failed, "lessons failed to execute:\n" + "\n".join(
        f"--- {name}\n{err[-3000:]}" for name, err in failed.items())
    base = tmp_path_factory.mktemp("docs")
    out = base / "html"
    cmd = [sys.executable, "-m", "sphinx", "-W", "--keep-going", "-b", "html",
           "-d", str(base / "doctrees"), str(DOCS), str(out)]
    proc = subprocess.run(cmd, cwd=ROOT, env=_build_env(), capture_output=True,
                          text=True)
    log = proc.stdout[-4000:] + "\n" + proc.stderr[-8000:]
    assert proc.returncode == 0, f"sphinx -W failed:\n{log}"
    return out


def _html(site, page):
    return (site / page).read_text(encoding="utf-8")


class _Page(html.parser.HTMLParser):
    """The ids and the local links (href/src) of one HTML page."""

    def __init__(self):
        super().__init__(convert_charrefs=True)
        self.ids = set()
        self.links = []

    def handle_starttag(self, tag, attrs):
        attrs = dict(attrs)
        for key in ("id", "name"):
            if attrs.get(key) and (key == "id" or tag == "a"):
                self.ids.add(attrs[key])
        for key in ("href", "src"):
            value = attrs.get(key)
            if value:
                self.links.append((tag, key, value))


def _parse(path):
    parser = _Page()
    parser.feed(path.read_text(encoding="utf-8"))
    return parser


# ---------------------------------------------------------------------------
# Static checks of the built pages
# ---------------------------------------------------------------------------

@pytest.mark.slow
def test_build_passes_with_warnings_as_errors(site):
    assert (site / "index.html").is_file()
    for page in ("install.html", "getting-started.html", "gallery.html",
                 "errata.html", "cite.html", "changelog.html", "cli.html",
                 "bad-input.html", "notebooks.html", "develop/index.html",
                 "develop/docs-build.html", "api/index.html",
                 "api/generated/mc.html", "guide/model.html",
                 "guide/controllers.html", "guide/linear.html",
                 "guide/design.html", "guide/reproduce.html",
                 "guide/speed.html"):
        assert (site / page).is_file(), page


@pytest.mark.slow
def test_landing_page_cards_logo_and_repository(site):
    html = _html(site, "index.html")
    assert "block-diagram.svg" in html
    assert (site / "_static" / "block-diagram.svg").is_file()
    titles = re.findall(r'class="sd-card-title[^"]*">\s*(.*?)\s*</div>', html, re.S)
    titles = [re.sub(r"<[^>]+>", "", t).strip() for t in titles]
    for want in ("What it is", "Install", "A first simulation", "The lessons"):
        assert want in titles, titles
    for page in ("index.html", "cite.html", "api/index.html"):
        text = _html(site, page)
        assert re.search(r'<img[^>]+src="[^"]*_static/logo\.svg"', text), page
        assert re.search(r'<link[^>]+rel="icon"[^>]+href="[^"]*favicon\.svg"', text), page
        # the address pyproject's [project.urls] names, never a made-up one
        link = re.search(r'<a[^>]+href="(https?://[^"]+)"[^>]*(title|aria-label)="Source repository"',
                         text)
        if REPOSITORY_URL:
            assert link and link.group(1) == REPOSITORY_URL, page
        else:
            assert link is None and "github.com/manipctl" not in text, page
    assert (site / "_static" / "logo.svg").is_file()


def _navbar(site, page):
    html = _html(site, page)
    start = re.search(r'class="[^"]*navbar-header-items__center"', html).start()
    end = re.search(r'class="[^"]*navbar-header-items__end"', html[start:]).start()
    return html[start:start + end]


@pytest.mark.slow
def test_errata_in_the_top_bar_bad_input_under_developer_notes(site):
    bar = _navbar(site, "index.html")
    visible = bar.split("dropdown")[0]   # before the theme's "More" menu
    assert 'href="errata.html"' in visible
    assert 'href="api/index.html"' in visible and 'href="gallery.html"' in visible
    assert "bad-input" not in bar
    dev = _html(site, "develop/index.html")
    assert "../bad-input.html" in dev and "../changelog.html" in dev


@pytest.mark.slow
def test_cite_page_has_the_full_reference(site):
    html = re.sub(r"\s+", " ", re.sub(r"<[^>]+>", "", _html(site, "cite.html")))
    paper = (ROOT.parent / "shared" / "seed" / "paper.md")
    title = ("Evaluation of Three Nonlinear Control Methods to Reject the "
             "Constant Bounded Disturbance for Robotic Manipulators")
    if paper.is_file():
        assert title in paper.read_text(encoding="utf-8")
    assert title in html
    for author in ("A. Aminzadeh Ghavifekr", "S. Pezeshki", "A. Arjmandi"):
        assert author in html, author
    assert "University of Tabriz" in html
    assert "@article{" in html.replace(" ", "") and "@software{" in html.replace(" ", "")


@pytest.mark.slow
def test_every_notebook_is_rendered_with_its_figures(site):
    assert len(LESSONS) >= 7
    for src in LESSONS:
        page = site / "notebooks" / (src.stem + ".html")
        assert page.is_file(), f"{src.name} not rendered"
        html = page.read_text(encoding="utf-8")
        images = re.findall(r'<img[^>]+src="([^"]+\.(?:png|svg))"', html)
        images = [i for i in images if "_static/" not in i]
        assert images, f"{page.name}: no figure (MPLBACKEND leaked into the kernel?)"
        for img in images:
            assert (page.parent / img).resolve().is_file(), f"{page.name}: {img} missing"
        assert "&lt;Figure size" not in html, f"{page.name}: a figure rendered as text"
        assert "Traceback" not in html, f"{page.name}: an error was rendered"
        assert "application/vnd.jupyter.widget-state+json" not in html, \
            f"{page.name}: widget state embedded"


@pytest.mark.slow
def test_every_lesson_offers_student_and_teacher_downloads(site):
    import nbformat

    for src in LESSONS:
        page = site / "notebooks" / (src.stem + ".html")
        html = page.read_text(encoding="utf-8")
        block = re.search(r'<div class="lesson-downloads[^"]*">(.*?)</div>', html, re.S)
        assert block, f"{page.name}: no download buttons"
        links = re.findall(r'<a[^>]+class="[^"]*download[^"]*"[^>]+href="([^"]+)"',
                           block.group(1))
        links += re.findall(r'<a[^>]+href="([^"]+)"[^>]+class="[^"]*download',
                            block.group(1))
        links = sorted(set(links))
        student = [x for x in links if x.endswith(f"{src.stem}-student.ipynb")]
        teacher = [x for x in links if x.endswith(f"{src.stem}-teacher.ipynb")]
        assert student and teacher, (page.name, links)
        s_nb = nbformat.read(page.parent / unquote(student[0]), as_version=4)
        t_nb = nbformat.read(page.parent / unquote(teacher[0]), as_version=4)
        tags = lambda nb: [t for c in nb.cells for t in c.metadata.get("tags", [])]  # noqa: E731
        n = tags(t_nb).count("solution")
        assert n >= 1, f"{src.name}: the teacher edition has the solutions"
        assert tags(s_nb).count("solution") == 0
        assert tags(s_nb).count("exercise") == n
        # Editions are handed out: outputs empty, no widget state.
        for nb in (s_nb, t_nb):
            assert not any(c.get("outputs") for c in nb.cells if c.cell_type == "code")
            assert "widgets" not in nb.metadata


@pytest.mark.slow
def test_solution_cells_are_marked_for_the_toggle(site):
    # sphinx-togglebutton folds what its selector finds; the cells must carry
    # the class it looks for, and its script must be on the page.
    page = _html(site, "notebooks/02-error-dynamics.html")
    n_page = len(re.findall(r'class="cell [^"]*tag_solution', page))
    n_src = (ROOT / "notebooks" / "02-error-dynamics.md").read_text(
        encoding="utf-8").count(":tags: [solution]")
    assert n_page == n_src >= 1
    assert "togglebutton.js" in page
    assert ".cell.tag_solution" in page   # the selector, configured inline


@pytest.mark.slow
def test_gallery_has_a_thumbnail_card_for_every_lesson(site):
    html = _html(site, "gallery.html")
    for src in LESSONS:
        assert f'href="notebooks/{src.stem}.html"' in html, src.stem
    thumbs = re.findall(r'<img[^>]+class="[^"]*sd-card-img-top[^"]*"[^>]*src="([^"]+)"', html)
    thumbs += re.findall(r'<img[^>]+src="([^"]+)"[^>]*class="[^"]*sd-card-img-top', html)
    thumbs = sorted(set(thumbs))
    assert len(thumbs) == len(LESSONS), thumbs
    for t in thumbs:
        assert (site / unquote(t)).is_file(), t


@pytest.mark.slow
def test_no_page_loads_anything_from_the_network(site):
    pattern = re.compile(r'<(?:script|link|img)[^>]+(?:src|href)="(https?:)?//[^"]+"')
    offenders = {}
    for page in site.rglob("*.html"):
        found = pattern.findall(page.read_text(encoding="utf-8"))
        if found:
            offenders[str(page.relative_to(site))] = found
    assert not offenders, offenders
    assert (site / "_static" / "mathjax" / "tex-chtml.js").is_file()


@pytest.mark.slow
def test_every_local_link_and_anchor_resolves(site):
    pages = {p: _parse(p) for p in site.rglob("*.html")}
    broken = []
    for page, parsed in pages.items():
        if page.parent.name == "_static" or "_static" in page.relative_to(site).parts:
            continue   # the theme's own templates (webpack-macros.html), not pages
        for tag, attr, value in parsed.links:
            url = urlparse(value)
            if url.scheme or url.netloc or value.startswith(("mailto:", "data:", "javascript:")):
                continue
            path, fragment = url.path, url.fragment
            target = page if not path else (page.parent / unquote(path)).resolve()
            if path and target.is_dir():
                target = target / "index.html"
            if not target.exists():
                broken.append(f"{page.relative_to(site)}: {value}")
                continue
            if fragment and target.suffix == ".html":
                ids = pages[target].ids if target in pages else _parse(target).ids
                if unquote(fragment) not in ids:
                    broken.append(f"{page.relative_to(site)}: {value} (no anchor)")
    assert not broken, f"{len(broken)} broken:\n" + "\n".join(broken[:40])


def _api_ids(site):
    ids = Counter()
    for page in (site / "api").rglob("*.html"):
        ids.update(re.findall(r'<dt class="sig sig-object py" id="([^"]+)"',
                              page.read_text(encoding="utf-8")))
    return ids


@pytest.mark.slow
def test_each_api_object_is_documented_once(site):
    ids = _api_ids(site)
    twice = {k: n for k, n in ids.items() if n > 1}
    assert not twice, twice
    # the ones that used to appear twice, each at its one home
    for name in ("manipctl.sim.result.SimulationResult",
                 "manipctl.sim.result.package_result",
                 "manipctl.errors.SimulationError",
                 "manipctl.errors.ManipctlWarning"):
        assert ids[name] == 1, name


@pytest.mark.slow
def test_mc_page_links_every_top_level_name(site):
    import manipctl as mc

    html = _html(site, "api/generated/mc.html")
    ids = _api_ids(site)
    links = {}
    for href, inner in re.findall(r'<a class="reference internal" href="([^"]*)"[^>]*>(.*?)</a>',
                                  html, re.S):
        text = re.sub(r"<[^>]+>", "", inner).strip()
        if text.startswith("mc."):
            links[text[3:]] = unquote(urldefrag(href)[1])
    for name in mc.__all__:
        if inspect.ismodule(getattr(mc, name)):
            continue
        assert name in links, f"mc.{name}: no entry on the mc page"
        assert ids[links[name]] == 1, f"mc.{name} -> {links[name]}: not documented once"


@pytest.mark.slow
def test_api_reference_leaves_out_the_internals(site):
    generated = site / "api" / "generated"
    assert not list(generated.glob("manipctl.cli*.html")), "cli modules are internals"
    assert not [p for p in generated.glob("*.html")
                if any(part.startswith("_") for part in p.stem.split("."))]
    for page in generated.glob("*.html"):
        for ident in re.findall(r'<dt class="sig sig-object py" id="([^"]+)"',
                                page.read_text(encoding="utf-8")):
            assert not ident.split(".")[-1].startswith("_"), ident
    index = _html(site, "api/index.html")
    for topic in ("Arm models", "Control laws", "Simulation", "Linear analysis",
                  "Gain design"):
        assert topic in index, topic
    assert index.count('class="autosummary') >= 5


@pytest.mark.slow
def test_api_page_of_simulate_lists_every_parameter(site):
    from manipctl.sim.engine import simulate
    html = _html(site, "api/generated/manipctl.sim.engine.html")
    start = html.index('id="manipctl.sim.engine.simulate"')
    section = html[start:start + 60000]
    for name in inspect.signature(simulate).parameters:
        # numpydoc renders "rtol, atol : float" as one <strong> term
        assert re.search(rf"<strong>[^<]*\b{name}\b[^<]*</strong>", section), name


@pytest.mark.slow
def test_every_public_module_has_an_api_page(site):
    sys.path.insert(0, str(DOCS / "_ext"))
    try:
        from apiref import public_modules  # noqa: PLC0415
    finally:
        sys.path.remove(str(DOCS / "_ext"))
    for name in public_modules():
        if name != "manipctl":
            assert (site / "api" / "generated" / f"{name}.html").is_file(), name


@pytest.mark.slow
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


@pytest.mark.slow
def test_getting_started_first_simulation_runs(tmp_path):
    text = (DOCS / "getting-started.md").read_text(encoding="utf-8")
    blocks = re.findall(r"```python\n(.*?)```", text, re.S)
    assert blocks, "getting started has a Python example"
    code = blocks[0]
    assert len([ln for ln in code.splitlines() if ln.strip()]) <= 10
    env = _build_env()
    env["MPLBACKEND"] = "Agg"
    proc = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, env=env,
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert (tmp_path / "lyapunov.png").is_file()


# ---------------------------------------------------------------------------
# The browser tests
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
        context = browser.new_context(viewport={"width": 1280, "height": 900},
                                      accept_downloads=True)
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
        # ERR_ABORTED is the browser cancelling a request itself, e.g. the
        # favicon of a page it is leaving (how far it got depends on the
        # machine's load); a missing file is an HTTP 404, caught below, and
        # an external request is aborted by the route above and named there
        page.on("requestfailed", lambda r: "ERR_ABORTED" not in (r.failure or "")
                and problems.append(f"failed: {r.url} ({r.failure})"))
        page.on("response", lambda r: r.status >= 400 and problems.append(
            f"HTTP {r.status}: {r.url}"))
        page.on("pageerror", lambda e: problems.append(f"page error: {e}"))
        page.on("console", lambda m: m.type == "error" and problems.append(
            f"console error: {m.text}"))
        # A page that is slow to load on a busy machine is not an error: the
        # waits below are for events, and this only stops a page that never
        # comes.
        page.set_default_timeout(120000)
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


def _goto(page, url, problems):
    problems.clear()
    page.goto(url, wait_until="load")


@pytest.mark.slow
def test_browser_landing_page(browser_page):
    page, base, problems = browser_page
    _goto(page, f"{base}/index.html", problems)
    assert "manipctl" in page.title()
    assert page.locator("img[src*='block-diagram']").count() == 1
    assert page.locator(".sd-card").count() >= 4
    assert not _broken_images(page)
    _wait_for_mathjax(page)
    assert not _raw_math_left(page)
    assert not problems, problems


@pytest.mark.slow
def test_browser_lesson_solutions_collapsed_downloads_and_typeset_tf(browser_page):
    page, base, problems = browser_page
    _goto(page, f"{base}/notebooks/02-error-dynamics.html", problems)
    page.wait_for_selector("details.toggle-details")
    state = page.evaluate("""() => Array.from(
        document.querySelectorAll('.cell.tag_solution')).map(c => ({
            wrapped: !!c.closest('details.toggle-details'),
            open: !!(c.closest('details.toggle-details') || {}).open,
            visible: c.checkVisibility(),
        }))""")
    assert state, "no solution cell on the page"
    assert all(s["wrapped"] and not s["open"] and not s["visible"] for s in state), state
    summary = page.locator("details.toggle-details summary").first
    assert "Show solution" in summary.inner_text()
    summary.click()
    assert page.evaluate("""() => document.querySelector(
        '.cell.tag_solution').checkVisibility()""")

    # The downloads are there and served.
    links = page.locator("div.lesson-downloads a.download")
    assert links.count() == 2
    hrefs = [links.nth(i).evaluate("a => a.href") for i in range(2)]
    assert any(h.endswith("-student.ipynb") for h in hrefs), hrefs
    assert any(h.endswith("-teacher.ipynb") for h in hrefs), hrefs
    for h in hrefs:
        resp = page.request.get(h)
        assert resp.ok, h
        nb = json.loads(resp.text())
        assert nb["nbformat"] == 4 and nb["cells"]

    # A transfer function typeset by MathJax in a cell's output (python-
    # control's _repr_latex_): an mjx-container inside a cell output.
    _wait_for_mathjax(page)
    typeset = page.evaluate("""() => Array.from(document.querySelectorAll(
        'div.cell_output mjx-container')).length""")
    assert typeset >= 1, "no typeset output on lesson 2"
    # The transfer functions themselves: the output of the cell that builds
    # eq. 6 for the paper's gains (python-control's LaTeX) and of the one
    # that derives it with sympy are typeset -- MathJax's element holding the
    # fraction, whose MathML carries the coefficients 12, 21, 10 -- and no
    # '$$' or '\frac' is left as text there.
    tfs = page.evaluate(r"""() => Array.from(document.querySelectorAll('div.cell'))
        .filter(c => /G = linear\.error_tf\(12, 21, 10\)|Math\(rf"\\frac/.test(
            (c.querySelector('.cell_input') || {}).innerText || ''))
        .map(c => {
            const out = c.querySelector('.cell_output');
            const mjx = out ? out.querySelector('mjx-container') : null;
            const mml = mjx ? mjx.querySelector('math') : null;
            return {typeset: !!mjx, frac: !!(mjx && mjx.querySelector('mjx-mfrac')),
                    mathml: mml ? mml.textContent : '',
                    text: out ? out.innerText : ''};
        })""")
    assert len(tfs) == 2, tfs
    for tf in tfs:
        assert tf["typeset"] and tf["frac"], tf
        assert "$$" not in tf["text"] and "\\frac" not in tf["text"], tf
    assert all(c in tfs[1]["mathml"] for c in ("12", "21", "10")), tfs[1]
    assert not _raw_math_left(page)
    assert not problems, problems


@pytest.mark.slow
def test_browser_answer_keys_of_the_graded_lessons_are_collapsed(browser_page):
    # A conceptual question's written answer key (lessons 8-11) is a dropdown
    # admonition: folded on the page, opened by a click.
    page, base, problems = browser_page
    for stem in ("08-your-own-law", "09-three-link", "10-robustness", "11-real-robot"):
        _goto(page, f"{base}/notebooks/{stem}.html", problems)
        page.wait_for_selector(".admonition.dropdown")
        keys = page.locator(".admonition.dropdown", has_text="Answer key")
        assert keys.count() >= 1, stem
        key = keys.first
        assert "toggle-hidden" in key.get_attribute("class"), stem
        assert "is wrong" not in key.inner_text(), f"{stem}: the answer key shows folded"
        key.locator(".admonition-title").click()
        page.wait_for_function("el => !el.classList.contains('toggle-hidden')",
                               arg=key.element_handle())
        assert "is wrong" in key.inner_text(), stem
        assert not problems, (stem, problems)


@pytest.mark.slow
def test_browser_notebook_page_figures_and_math(browser_page):
    page, base, problems = browser_page
    _goto(page, f"{base}/notebooks/05-lyapunov.html", problems)
    figures = page.locator("div.cell_output img")
    assert figures.count() >= 3
    widths = page.evaluate("""() => Array.from(
        document.querySelectorAll('div.cell_output img')).map(i => i.naturalWidth)""")
    assert all(w > 0 for w in widths), widths
    _wait_for_mathjax(page)
    assert page.locator("mjx-container").count() >= 5
    assert not _raw_math_left(page)
    assert not problems, problems


@pytest.mark.slow
def test_browser_api_page_of_simulate(browser_page):
    from manipctl.sim.engine import simulate
    page, base, problems = browser_page
    _goto(page, f"{base}/api/generated/manipctl.sim.engine.html", problems)
    entry = page.locator("dl.py.function:has(dt#manipctl\\.sim\\.engine\\.simulate)")
    assert entry.count() == 1
    text = entry.inner_text()
    for name in inspect.signature(simulate).parameters:
        assert name in text, name
    assert "Parameters" in text and "Returns" in text
    assert not problems, problems


@pytest.mark.slow
def test_browser_pages_load_without_errors_and_their_links_resolve(browser_page, site):
    page, base, problems = browser_page
    pages = ["getting-started.html", "install.html", "gallery.html", "cite.html",
             "errata.html", "cli.html", "api/index.html", "api/generated/mc.html",
             "develop/docs-build.html", "guide/model.html",
             "notebooks/01-arm-model.html"]
    for rel in pages:
        _goto(page, f"{base}/{rel}", problems)
        assert not _broken_images(page), rel
        # Every local link of the rendered page (after the scripts ran)
        # reaches a page, and its anchor an element of that page.
        links = page.evaluate("""() => Array.from(document.querySelectorAll('a[href]'))
            .map(a => a.href).filter(h => h.startsWith(location.origin))""")
        for href in sorted(set(links)):
            path, fragment = urldefrag(href)
            resp = page.request.get(path)
            assert resp.ok, f"{rel}: {href} -> HTTP {resp.status}"
            if fragment and path.endswith(".html"):
                body = resp.text()
                assert re.search(rf'(id|name)="{re.escape(unquote(fragment))}"', body), \
                    f"{rel}: {href}: no anchor"
        assert not problems, (rel, problems)


@pytest.mark.slow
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


def test_make_clean_removes_what_the_docs_build_generates():
    # Every place the build or the lesson store writes into the checkout
    # (docs/conf.py, docs/_ext/nbstore.py, docs/_ext/vendor_mathjax.py) is
    # removed by `make clean`.
    text = (ROOT / "Makefile").read_text(encoding="utf-8")
    recipe = re.search(r"^clean:\n((?:\t.*\n?|.*\\\n)+)", text, re.M)
    assert recipe, "Makefile has a clean target"
    removed = set(recipe.group(1).replace("\\\n", " ").split())
    for generated in ("docs/_build", "docs/notebooks", "docs/api/generated",
                      "docs/bad-input.md", "docs/_vendor", "manipctl-output",
                      "student", "$(VENV)"):
        assert generated in removed, generated
    sys.path.insert(0, str(DOCS / "_ext"))
    try:
        import nbstore  # noqa: PLC0415
    finally:
        sys.path.remove(str(DOCS / "_ext"))
    store = nbstore.default_store() if "MANIPCTL_NB_STORE" not in os.environ else None
    if store is not None:
        assert store.resolve().is_relative_to((ROOT / "docs" / "_build").resolve())


def test_api_homes_document_every_public_object_once():
    # Without a build: the plan docs/conf.py writes the reference from puts
    # every public class and function of a public module, and every mc.*
    # name, on exactly one module page, and no command-line module anywhere.
    import importlib

    import manipctl as mc

    sys.path.insert(0, str(DOCS / "_ext"))
    try:
        import apiref  # noqa: PLC0415
    finally:
        sys.path.remove(str(DOCS / "_ext"))
    modules = apiref.public_modules()
    assert not [m for m in modules if m.startswith("manipctl.cli")]
    homes = apiref.api_homes(modules)
    seen = Counter()
    for mod, members in homes.items():
        module = importlib.import_module(mod)
        for name in members:
            obj = getattr(module, name)
            if inspect.isclass(obj) or inspect.isroutine(obj):
                seen[id(obj)] += 1
    assert all(n == 1 for n in seen.values())
    for name in mc.__all__:
        obj = getattr(mc, name)
        if inspect.isclass(obj) or inspect.isroutine(obj):
            assert seen[id(obj)] == 1, f"mc.{name}"
