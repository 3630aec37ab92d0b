"""Every row of the bad-input table is refused with its clear error."""

import subprocess
import sys

import pytest

from manipctl.cli import main

from .bad_input_cases import API_CASES, CLI_CASES, to_markdown


# Per-case hang guard only, far above a loaded 2-core machine (the first sweep
# row compiles the fast engine): no result depends on the load.
CASE_TIMEOUT = 900


@pytest.mark.timeout(CASE_TIMEOUT)
@pytest.mark.parametrize("case", API_CASES,
                         ids=[f"{c.entry}-{c.what}" for c in API_CASES])
def test_api_refuses(case):
    with pytest.raises(case.exc) as info:
        case.call()
    assert case.phrase in str(info.value)


@pytest.mark.timeout(CASE_TIMEOUT)
@pytest.mark.parametrize("case", CLI_CASES,
                         ids=[f"{c.entry}-{c.what}" for c in CLI_CASES])
def test_cli_refuses(case, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    argv = list(case.argv)
    if argv[:1] == ["simulate"] and "--t-final" not in argv:
        argv += ["--t-final", "0.05"]
    status = main(argv)
    out, err = capsys.readouterr()
    assert status == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert case.phrase in lines[0]
    assert "Traceback" not in err


@pytest.mark.slow
def test_cli_error_in_a_real_process_is_one_line():
    p = subprocess.run([sys.executable, "-m", "manipctl", "simulate",
                        "--t-final", "-1"], capture_output=True, text=True,
                       timeout=600)
    assert p.returncode == 2
    assert p.stderr.count("\n") == 1 and "Traceback" not in p.stderr


def test_markdown_lists_every_row():
    text = to_markdown()
    assert text.count("\n| `") == len(API_CASES) + len(CLI_CASES)
