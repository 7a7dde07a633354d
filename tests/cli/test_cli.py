"""The command line: outputs, help, and one-line errors with exit code 2."""

import json

import pytest

from visrhc.cli import main

from ..conftest import REJECTED_EDITS, SEED, one_error_line, run_cli


def test_run_writes_the_four_files(tmp_path):
    assert main(["run", str(SEED), "--out", str(tmp_path), "--controller", "passivity",
                 "--desired", "constant", "--quiet"]) == 0
    for f in ("metrics.json", "trajectory.npz", "image_plane.png", "errors.png"):
        assert (tmp_path / f).is_file(), f
    assert json.loads((tmp_path / "metrics.json").read_text())["controller"] == "passivity"


def test_help_explains_each_command():
    out = run_cli("--help").stdout
    assert "run" in out and "validate" in out
    out = run_cli("run", "--help").stdout
    assert "metrics.json" in out and "--controller" in out


def test_a_command_takes_its_help_from_its_functions_docstring():
    import argparse

    from visrhc.cli.common import DESCRIPTION_WIDTH, add_command

    def cmd_x(args):
        """Write the thing.

        Write the   thing of FILE
        into DIR, all at once.
        """

    sub = argparse.ArgumentParser(prog="t").add_subparsers()
    plain = add_command(sub, "x", cmd_x)
    assert sub._choices_actions[-1].help == "write the thing"
    assert plain.description == "Write the thing of FILE into DIR, all at once."
    assert plain.formatter_class is argparse.HelpFormatter and plain.get_default("func") is cmd_x
    long = "word " * 40
    kept = add_command(sub, "y", cmd_x, description=long, epilog="example:\n  t y FILE\n")
    assert kept.formatter_class is argparse.RawDescriptionHelpFormatter and kept.epilog == "example:\n  t y FILE\n"
    lines = kept.description.splitlines()
    assert len(lines) == 3 and max(map(len, lines)) <= DESCRIPTION_WIDTH and " ".join(lines) == long.strip()
    assert "example:\n  t y FILE\n" in kept.format_help()


CLI_EDITS = [e for e in REJECTED_EDITS if e.cli]


@pytest.mark.parametrize("edit", CLI_EDITS, ids=[e.id for e in CLI_EDITS])
def test_user_errors_are_one_line_with_exit_code_2(tmp_path, edit):
    p = tmp_path / "bad.toml"
    p.write_text(edit.text())
    line = one_error_line(run_cli("run", str(p), "--out", str(tmp_path / "out")))
    assert line.startswith(f"visrhc: error: {edit.message}"), line


def test_missing_file_exit_code_2(tmp_path):
    r = run_cli("run", str(tmp_path / "nope.toml"), "--out", str(tmp_path))
    assert r.returncode == 2
    assert r.stderr.strip() == f"visrhc: error: {tmp_path / 'nope.toml'}: no such scenario file"


def test_validate(tmp_path):
    r = run_cli("validate", str(SEED))
    assert r.returncode == 0 and "ok" in r.stdout


def test_unwritable_output_is_one_line_with_exit_code_2(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("not a directory")
    r = run_cli("run", str(SEED), "--out", str(blocker / "out"), "--controller", "passivity", "--quiet")
    line = one_error_line(r)
    assert line.startswith("visrhc: error: ")


def test_a_misspelt_simd_knob_is_one_line_with_exit_code_2(monkeypatch, capsys):
    """``VISRHC_SIMD`` takes ``auto`` or ``portable``; anything else is refused before any
    work (the core alone would quietly detect the CPU instead)."""
    monkeypatch.setenv("VISRHC_SIMD", "avx512")
    assert main(["validate", str(SEED)]) == 2
    err = capsys.readouterr().err
    assert err == "visrhc: error: VISRHC_SIMD: must be one of auto, portable, got 'avx512'\n"
    monkeypatch.setenv("VISRHC_SIMD", " Portable ")
    assert main(["validate", str(SEED)]) == 0
