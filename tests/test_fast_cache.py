"""The fast engine's disk cache: complete keys, private folders, nothing run from it.

Most tests here generate and load a law's module without calling it, which
is what the cache decides (numba compiles lazily, on the first call): they
need no compile.  One slow test compiles, in fresh processes, to check that
the results follow what the law depends on.
"""

import hashlib
import os
import pickle
import subprocess
import sys
import textwrap

import numpy as np
import pytest

import manipctl as mc
from manipctl import _cachedir
from manipctl.laws.fingerprint import law_fingerprint
from manipctl.laws.registry import load_law
from manipctl.sim import fast
from manipctl.sim.fast import _codegen

needs_numba = pytest.mark.skipif(not fast.HAVE_NUMBA,
                                 reason="the disk cache is numba's")

LAW = '''
import manipctl as mc
import {helper}


@mc.control_law(name="{name}", gains={{"kp": 30.0, "kd": 8.0}})
def my_pd(t, q, dq, qd, dqd, ddqd, xc, k, arm):
    return arm.gravity(q) + {helper}.FACTOR * (k.kp * (qd - q)
                                               + k.kd * (dqd - dq))
'''


@pytest.fixture
def cache(tmp_path, monkeypatch):
    """A fresh private cache folder; the process's warnings said anew."""
    folder = tmp_path / "cache"
    monkeypatch.setenv("MANIPCTL_CACHE_DIR", str(folder))
    monkeypatch.setattr(_cachedir, "_WARNED", set())
    return folder


@pytest.fixture
def user_law(tmp_path, monkeypatch, request):
    """Write ``<stem>.py`` (a law scaled by ``<helper>.FACTOR``) and its helper."""
    # a module name of its own per test (they share one process)
    stem = "mylaws_t" + hashlib.sha256(request.node.nodeid.encode()
                                       ).hexdigest()[:10]
    helper = stem + "_helper"
    src = tmp_path / "src"
    src.mkdir()
    (src / f"{helper}.py").write_text("FACTOR = 1.0\n")
    (src / f"{stem}.py").write_text(LAW.format(helper=helper,
                                               name=stem.replace("_", "-")))
    monkeypatch.syspath_prepend(str(src))
    yield src, stem, helper
    for name in (stem, helper, f"manipctl_user_{stem}"):
        sys.modules.pop(name, None)


def forget(law):
    """Drop what this process holds of `law`'s modules and of the loop.

    As a new process would: the law's module and the integrator's (shared
    by every law) are loaded again, their files checked again.
    """
    _codegen._COMPILED.pop(law, None)
    _codegen._LOOPS.clear()
    prefixes = (f"manipctl_law_{_codegen._ident(law.name)}_",
                "manipctl_loop_")
    for name in [n for n in sys.modules if n.startswith(prefixes)]:
        del sys.modules[name]


def import_law(stem):
    import importlib
    return importlib.import_module(stem).my_pd


def cached_file(module):
    assert module._CACHE, module._NOT_CACHED
    return module.__file__


# -- the key: everything the compiled code depends on ----------------------------

@needs_numba
@pytest.mark.parametrize("order", ["import-then-file", "file-then-import"])
def test_import_name_and_file_load_do_not_share_an_entry(cache, user_law,
                                                         order):
    # issue 21: `from mylaws import law` in one session, then
    # `--controller mylaws.py:law` (module manipctl_user_mylaws) in the next:
    # the cached module recorded the first import name and the key did not
    # include it, so the second session failed with ModuleNotFoundError
    src, stem, helper = user_law
    path = str(src / f"{stem}.py")

    loads = [lambda: import_law(stem),             # `from mylaws import`
             lambda: load_law(f"{path}:my_pd")]      # `mylaws.py:my_pd`
    if order == "file-then-import":
        loads.reverse()
    modules = []
    for load in loads:
        law = load()
        module = _codegen.kernels(law)
        # the module compiles this law (its gains type), from the disk cache
        assert module._Gains is type(law.gains_tuple(law.default_gains))
        assert cached_file(module)
        modules.append(module)
        # a new session: none of these modules loaded any more
        forget(law)
        for name in (stem, helper, f"manipctl_user_{stem}"):
            sys.modules.pop(name, None)
    assert modules[0].__file__ != modules[1].__file__


@needs_numba
def test_key_follows_values_numba_freezes(cache, user_law):
    # issue 22: numba freezes `helper.FACTOR` into the machine code; a key
    # of the law's own file kept the first value after FACTOR changed
    src, stem, helper = user_law
    law = import_law(stem)
    first = _codegen.module_name(law)
    assert first is not None
    module = sys.modules[helper]
    module.FACTOR = 2.0               # the value, not the source, changes
    second = _codegen.module_name(law)
    assert second not in (None, first)
    module.FACTOR = 1.0
    assert _codegen.module_name(law) == first
    # the source of a user module the law imports (here a comment only)
    (src / f"{helper}.py").write_text("# edited\nFACTOR = 1.0\n")
    assert _codegen.module_name(law) != first


@needs_numba
def test_key_covers_every_kind_of_frozen_global():
    ns = {"mc": mc, "np": np}
    exec(textwrap.dedent("""
        GAIN = 2.0
        PAIR = (1.0, 2.0)
        WEIGHTS = np.array([1.0, 0.5])

        def torque(t, q, dq, qd, dqd, ddqd, xc, k, arm):
            return GAIN * PAIR[0] * WEIGHTS * (qd - q)
        """), ns)
    law = mc.control_law(name="frozen-kinds", gains={"kp": 1.0})(ns["torque"])
    # the one rule of what a law depends on (the sweep's too) keys the cache
    base = law_fingerprint(law)
    assert base.not_constant == ()
    for name, value in (("GAIN", 3.0), ("PAIR", (1.0, 3.0)),
                        ("WEIGHTS", np.array([1.0, 0.25]))):
        old = ns[name]
        ns[name] = value
        assert law_fingerprint(law).digest != base.digest, name
        ns[name] = old
    assert law_fingerprint(law).digest == base.digest
    # a global with no value to key the cache with: compiled in memory
    ns["WEIGHTS"] = [1.0, 0.5]
    fp = law_fingerprint(law)
    assert fp.not_constant == (("torque", "the global WEIGHTS (list)"),)
    # its value is still hashed (the sweep resumes only the same value)
    assert fp.digest != base.digest
    ns["WEIGHTS"][1] = 0.25
    assert law_fingerprint(law).digest != fp.digest


@needs_numba
def test_law_with_an_unkeyable_global_is_compiled_in_memory(cache, user_law):
    src, stem, helper = user_law
    (src / f"{helper}.py").write_text("FACTOR = [1.0]\n")   # a list
    law = import_law(stem)
    module = _codegen.kernels(law)
    assert not module._CACHE and module.__name__.endswith("_inmemory")
    assert "FACTOR (list)" in module._NOT_CACHED
    assert not list(cache.rglob("manipctl_law_*"))


# -- nothing is run from the cache -----------------------------------------------

def _plant_pickle(path, marker):
    """A numba index whose unpickling would write `marker` (run code)."""
    class Payload:
        def __reduce__(self):
            return (exec, (f"open({str(marker)!r}, 'w').write('PWNED')",))
    os.makedirs(os.path.dirname(path), exist_ok=True)
    with open(path, "wb") as fh:
        pickle.dump(Payload(), fh)


@needs_numba
def test_tampered_cached_module_is_rebuilt_not_run(cache, user_law, capsys):
    src, stem, helper = user_law
    law = import_law(stem)
    path = cached_file(_codegen.kernels(law))
    with open(path) as fh:
        original = fh.read()
    with open(path, "a") as fh:
        fh.write('\nprint("PWNED")\n')
    forget(law)
    module = _codegen.kernels(law)
    assert "PWNED" not in capsys.readouterr().out
    assert module.__file__ == path and module._CACHE
    with open(path) as fh:
        assert fh.read() == original          # rebuilt


@needs_numba
@pytest.mark.parametrize("entry", ["_law_eval", "_run"])  # the law's, the loop's
def test_numba_file_others_may_write_is_removed_before_numba_reads_it(
        cache, user_law, tmp_path, entry):
    src, stem, helper = user_law
    law = import_law(stem)
    module = _codegen.kernels(law)
    index = getattr(module, entry)._cache._cache_file._index_path
    marker = tmp_path / "marker"
    _plant_pickle(index, marker)
    os.chmod(index, 0o666)                    # writable by anyone
    forget(law)
    module = _codegen.kernels(law)
    assert module._CACHE and module._LOOP._CACHE
    assert not os.path.exists(index)
    # what numba does on the first call: read the index (nothing there now)
    assert getattr(module, entry)._cache._cache_file._load_index() == {}
    assert not marker.exists()


@needs_numba
@pytest.mark.parametrize("mode", [0o777, 0o770, 0o702])
def test_folder_others_may_write_is_never_imported_from(cache, user_law,
                                                        tmp_path, capsys,
                                                        mode):
    src, stem, helper = user_law
    law = import_law(stem)
    module = _codegen.kernels(law)
    folder = os.path.dirname(cached_file(module))
    index = module._run._cache._cache_file._index_path
    marker = tmp_path / "marker"
    _plant_pickle(index, marker)
    with open(module.__file__, "a") as fh:
        fh.write('\nprint("PWNED")\n')
    os.chmod(folder, mode)
    forget(law)
    with pytest.warns(mc.ManipctlWarning, match="cache folder not used: "
                      ".*writable by other users"):
        module = _codegen.kernels(law)
    assert not module._CACHE and module.__name__.endswith("_inmemory")
    assert module._NOT_CACHED == "no private cache folder"
    assert type(module._run._cache).__name__ == "NullCache"  # no disk read
    assert "PWNED" not in capsys.readouterr().out and not marker.exists()
    # said once per process
    forget(law)
    import warnings
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert not _codegen.kernels(law)._CACHE


def test_folder_above_others_may_replace_is_refused(cache):
    os.makedirs(cache / "fast", mode=0o700)
    os.chmod(cache, 0o777)        # anyone could rename fast/ and plant theirs
    assert "without the sticky bit" in _cachedir.untrusted(str(cache / "fast"))
    os.chmod(cache, 0o1777)       # as /tmp: only the owner renames its entries
    assert _cachedir.untrusted(str(cache / "fast")) is None
    # nothing is created inside such a folder
    os.rmdir(cache / "fast")
    os.chmod(cache, 0o777)
    with pytest.warns(mc.ManipctlWarning, match="without the sticky bit"):
        assert _codegen.cache_dir() is None
    assert not (cache / "fast").exists()
    os.chmod(cache, 0o700)


def test_folder_owned_by_someone_else_is_refused(cache, monkeypatch):
    assert _codegen.cache_dir() == str(cache / "fast")
    if os.geteuid() == 0:   # really someone else's (root can chown)
        os.chown(cache / "fast", 65534, 65534)
        with pytest.warns(mc.ManipctlWarning, match="belongs to another user"):
            assert _codegen.cache_dir() is None
        os.chown(cache / "fast", 0, 0)
    # as seen by another user (every check reads the owner from os.stat)
    monkeypatch.setattr(_cachedir, "_me", lambda: os.geteuid() + 1)
    monkeypatch.setattr(_cachedir, "_WARNED", set())
    with pytest.warns(mc.ManipctlWarning, match="belongs to another user"):
        assert _codegen.cache_dir() is None


def test_temp_fallback_is_private_and_a_planted_one_refused(tmp_path,
                                                             monkeypatch):
    blocker = tmp_path / "file"
    blocker.write_text("a file: no folder can be made below it")
    monkeypatch.delenv("MANIPCTL_CACHE_DIR", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(blocker / "cache"))
    monkeypatch.setattr(_cachedir.tempfile, "tempdir", str(tmp_path / "tmp"))
    monkeypatch.setattr(_cachedir, "_WARNED", set())
    (tmp_path / "tmp").mkdir()
    top = tmp_path / "tmp" / f"manipctl-{os.geteuid()}"
    folder = _codegen.cache_dir()
    assert folder == str(top / "fast")
    for path in (top, top / "fast"):
        assert os.stat(path).st_mode & 0o777 == 0o700
    # someone pre-created the predictable folder, open to all: refused
    os.rmdir(top / "fast")
    os.chmod(top, 0o777)
    with pytest.warns(mc.ManipctlWarning, match="cache folder not used"):
        assert _codegen.cache_dir() is None


def test_read_trusted_refuses_links_and_files_others_may_write(tmp_path):
    own = tmp_path / "own.py"
    own.write_bytes(b"x = 1\n")
    os.chmod(own, 0o600)
    assert _cachedir.read_trusted(str(own)) == b"x = 1\n"
    link = tmp_path / "link.py"
    link.symlink_to(own)
    assert _cachedir.read_trusted(str(link)) is None
    os.chmod(own, 0o620)
    assert _cachedir.read_trusted(str(own)) is None


# -- errors of the cache machinery are not the law's -----------------------------

@needs_numba
def test_unreadable_numba_file_is_the_caches_fault(cache, user_law):
    src, stem, helper = user_law
    law = import_law(stem)
    module = _codegen.kernels(law)
    index = module._run._cache._cache_file._index_path
    with open(index, "wb") as fh:
        fh.write(b"\x80\x05garbage")        # truncated, damaged
    with pytest.raises(Exception) as info:
        module._run._cache._cache_file._load_index()   # as numba on a call
    other = module._probe._cache._cache_file._index_path
    with open(other, "wb") as fh:
        pickle.dump("another function's index", fh)
    assert _codegen.cache_failure(info.value, module)
    assert not os.path.exists(index)         # removed: compiled afresh
    assert os.path.exists(other)             # the other functions' kept
    try:
        raise ZeroDivisionError("in the law")
    except ZeroDivisionError as exc:
        assert not _codegen.cache_failure(exc, module)
    # a new session finds a damaged index before numba does: removed
    with open(index, "wb") as fh:
        fh.write(b"\x80\x05garbage")
    forget(law)
    module = _codegen.kernels(law)
    assert module._CACHE and not os.path.exists(index)


# -- results follow what the law depends on (compiles, fresh processes) ----------

RUN = """
import sys, numpy as np, manipctl as mc
from manipctl.laws.fingerprint import law_fingerprint
from manipctl.laws.registry import load_law
from manipctl.sim.fast import _codegen
if sys.argv[1] == "import":
    from {stem} import my_pd as law
else:
    law = load_law(sys.argv[1] + ":my_pd")
kw = dict(t_final=1.0, rtol=1e-11, atol=1e-12, disturbance=(1.0, 0.5))
a = mc.simulate(law, **kw)
b = mc.simulate(law, engine="fast", **kw)
k = _codegen.kernels(law)
law_hits = sum(sum(d.stats.cache_hits.values())
               for d in _codegen._dispatchers(k))
print(np.max(np.abs(a.q - b.q)), a.q[0, -1], b.q[0, -1],
      sum(k._run.stats.cache_hits.values()), law_hits, k._CACHE)
"""


@needs_numba
@pytest.mark.slow   # two cold numba compiles in fresh processes
def test_results_follow_a_changed_global_in_a_fresh_process(tmp_path,
                                                            seed_loop):
    src = tmp_path / "src"
    src.mkdir()
    stem = "mylaws_factor"
    (src / "factor_helper.py").write_text(
        "import os\nFACTOR = float(os.environ['FACTOR'])\n")
    (src / f"{stem}.py").write_text(LAW.format(helper="factor_helper",
                                               name="my-pd"))
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    # the integrator (law independent) compiled already, as after make
    # setup: the laws' modules compile here
    seed_loop(tmp_path / "cache")
    env = dict(os.environ, MANIPCTL_CACHE_DIR=str(tmp_path / "cache"),
               PYTHONPATH=os.pathsep.join(
                   [str(src), os.environ.get("PYTHONPATH", "")]))

    def run(factor, how, cwd):
        out = subprocess.run(
            [sys.executable, "-c", RUN.format(stem=stem), how],
            cwd=cwd, env=dict(env, FACTOR=factor), capture_output=True,
            text=True)
        assert out.returncode == 0, out.stderr
        diff, q_block, q_fast, hits, law_hits, cached = out.stdout.split()
        return (float(diff), float(q_block), float(q_fast), int(hits),
                int(law_hits), cached)

    # the same source, FACTOR 1 then 2 (only the value numba froze differs),
    # loaded by import name, then as a file from another folder (issue 21)
    one = run("1", "import", src)
    two = run("2", str(src / f"{stem}.py"), elsewhere)
    # fast = block at tight tolerances (round-off amplified by the
    # tolerance: the engine's documented agreement, as in test_fast.py);
    # a stale FACTOR made them differ 2x
    assert one[0] < 1e-8 and two[0] < 1e-8
    # a damaged numba index of each entry's probe: the cache's fault,
    # not the law's (it was reported as "law failed ... at the initial
    # state"): rebuilt, the rest of the entry still used
    damaged = list((tmp_path / "cache").rglob("*._law_eval-*.nbi"))
    assert len(damaged) == 2          # one per entry
    # and the integrator's probe (one for both: compiled once)
    damaged += list((tmp_path / "cache").rglob("*._probe-*.nbi"))
    assert len(damaged) == 3
    for path in damaged:
        path.write_bytes(b"\x80\x05garbage")
    again = run("1", "import", src)
    for diff, q_block, q_fast, hits, law_hits, cached in (one, two, again):
        assert diff < 1e-8 and cached == "True"
        assert hits == 1              # the integrator's run: from the disk
    # the law changed with FACTOR (block says so), and fast followed it
    assert abs(one[1] - two[1]) > 1e-3
    # nothing changed: the first process's compiled code of the law is
    # reused (what of it was not damaged), the second's was its own
    assert one[4] == 0 and two[4] == 0 and again[4] >= 1
    assert again[1] == one[1]


# -- the planar kernels' cache (executed when loaded) ----------------------------

@pytest.fixture
def planar_cache(cache, monkeypatch):
    from manipctl.model import _derive
    monkeypatch.setattr(_derive, "_MEMORY", {})
    return _derive, cache / "planar"


def test_tampered_planar_kernels_are_regenerated_not_run(planar_cache,
                                                         capsys):
    _derive, folder = planar_cache
    _derive.kernels(1)
    path, = folder.glob("planar_n1_*.py")
    original = path.read_text()
    path.write_text(original + 'print("PWNED")\n')
    _derive._MEMORY.clear()
    module = _derive.kernels(1)
    assert "PWNED" not in capsys.readouterr().out
    assert module.__file__ == str(path) and path.read_text() == original


def test_planar_kernels_others_may_write_are_not_run(planar_cache, capsys):
    _derive, folder = planar_cache
    _derive.kernels(1)
    path, = folder.glob("planar_n1_*.py")
    # a valid file (its hash line recomputed) that others may write
    source = path.read_text().rpartition("# sha256 ")[0] + 'print("PWNED")\n'
    path.write_text(_derive._stored(source))
    os.chmod(path, 0o666)
    _derive._MEMORY.clear()
    _derive.kernels(1)
    assert "PWNED" not in capsys.readouterr().out
    assert os.stat(path).st_mode & 0o077 == 0      # rewritten, private
