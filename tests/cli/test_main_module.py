"""``python -m visrhc`` is the ``visrhc`` command."""

import subprocess
import sys

from visrhc.cli import main


def run_module(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "visrhc", *args], capture_output=True, text=True, timeout=120)


def test_python_m_visrhc_prints_the_commands_help(capsys) -> None:
    try:
        code = main(["--help"])
    except SystemExit as e:
        code = e.code
    assert code == 0
    expected = capsys.readouterr().out
    r = run_module("--help")
    assert r.returncode == 0, r.stderr
    assert r.stdout == expected
    assert "validate" in r.stdout


def test_python_m_visrhc_validates_and_exits_2_on_a_user_error(tmp_path) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text("[rhc]\nkmax = 0\n")
    r = run_module("validate", str(bad))
    assert r.returncode == 2
    assert r.stderr.count("\n") == 1 and "Traceback" not in r.stderr
    ok = run_module("validate", "seed")
    assert ok.returncode == 0 and "ok" in ok.stdout
