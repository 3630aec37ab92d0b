"""Issue 15, class 3: Ctrl-C during ``reproduce`` never leaves a broken file.

``reproduce`` runs in a subprocess; SIGINT arrives while it writes.  Every
file present afterwards must be complete (images open, PDFs end with their
trailer, JSON and CSV parse), and a rerun completes the folder.
"""

import csv
import json
import os
import signal
import subprocess
import sys
import time

import pytest

from .interruptible import manipctl_command

# every test here shares module fixtures that run `reproduce` (a minute or more)
pytestmark = pytest.mark.slow


def _complete(path):
    ext = os.path.splitext(path)[1].lower()
    data = open(path, "rb").read()
    if ext == ".png":
        import matplotlib.image as mpimg
        mpimg.imread(path)
    elif ext == ".pdf":
        assert data.startswith(b"%PDF") and b"%%EOF" in data[-1024:], path
    elif ext == ".svg":
        assert data.rstrip().endswith(b"</svg>"), path
    elif ext == ".json":
        json.loads(data.decode("utf-8"))
    elif ext == ".csv":
        rows = list(csv.reader(data.decode("utf-8").splitlines()))
        assert rows and data.endswith(b"\n"), path   # not cut off mid-row
    elif ext == ".gif":
        assert data.startswith(b"GIF8") and data.endswith(b";"), path


def _files(root):
    for folder, _, names in os.walk(root):
        for name in names:
            yield os.path.join(folder, name)


def _run(out, **kw):
    # SIGINT must interrupt it even if this test run ignores SIGINT
    return subprocess.Popen(
        manipctl_command("reproduce", "--quick", "--no-progress", "--out",
                         out),
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, **kw)


@pytest.mark.timeout(1800)
@pytest.mark.parametrize("after_files", [1, 6])
def test_sigint_while_writing_leaves_only_complete_files(tmp_path, after_files):
    out = tmp_path / "out"
    p = _run(out)
    deadline = time.monotonic() + 900
    # wait until the run is writing its outputs, then interrupt it
    while time.monotonic() < deadline and p.poll() is None:
        if out.exists() and sum(1 for _ in _files(out)) >= after_files:
            break
        time.sleep(0.05)
    if p.poll() is None:
        p.send_signal(signal.SIGINT)
    p.communicate(timeout=600)
    for path in _files(out):
        assert not os.path.basename(path).startswith(".tmp"), path
        _complete(path)
    # a rerun completes the folder: every link of index.md exists
    p = _run(out)
    _, err = p.communicate(timeout=1500)
    assert p.returncode in (0, 1), err
    for path in _files(out):
        _complete(path)
    index = (out / "index.md").read_text(encoding="utf-8")
    import re
    for link in re.findall(r"\]\(([^)#]+)\)", index):
        if "://" not in link:
            assert (out / link).exists(), link


@pytest.mark.timeout(1800)
def test_sigint_over_a_complete_folder_keeps_every_file_good(tmp_path):
    """The issue's case: Ctrl-C while a second run rewrites a good folder.
    Every file stays complete (the old one or the new one, never a cut one)
    and index.md's links all resolve, with no rerun."""
    out = tmp_path / "out"
    p = _run(out)
    _, err = p.communicate(timeout=1500)
    assert p.returncode in (0, 1), err
    before = {path for path in _files(out)}
    p = _run(out)
    deadline = time.monotonic() + 900
    # interrupt as soon as the second run is writing (a temporary file of
    # the atomic write is there); if it is too quick to catch, it completes
    while time.monotonic() < deadline and p.poll() is None:
        if any(os.path.basename(f).startswith(".tmp") for f in _files(out)):
            break
        time.sleep(0.02)
    if p.poll() is None:
        p.send_signal(signal.SIGINT)
    p.communicate(timeout=600)
    after = set(_files(out))
    assert after == before      # nothing lost, no temporary file left
    for path in after:
        _complete(path)
    import re
    index = (out / "index.md").read_text(encoding="utf-8")
    for link in re.findall(r"\]\(([^)#]+)\)", index):
        if "://" not in link:
            assert (out / link).exists(), link
