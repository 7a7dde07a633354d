"""The one reader of files (:mod:`visrhc.files`): every field and option that names a file,
given a FIFO, ``/dev/zero``, a directory, an oversized file or bytes that are not its format,
is one line naming the path and the reason, exit code 2, at once (each command runs under a
timeout, so a hang fails). ``FILE_FIELDS`` is the list of those fields; a scan of the package
checks that it is complete and that nothing opens a file another way."""

import ast
import json
import os
import stat
from pathlib import Path

import pytest

from visrhc import files
from visrhc.mujoco.models import MAX_MODEL_BYTES
from visrhc.scenario import MAX_FILE_BYTES
from visrhc.studies import store

from ..conftest import one_error_line, run_cli, small_campaign

PACKAGE = Path(files.__file__).parent
SEED = PACKAGE / "scenarios" / "seed_pixels.toml"


def _scenario_with_calibration(d: Path, calibration: Path) -> Path:
    text = SEED.read_text()
    start, end = text.index("[camera]"), text.index("[target]")
    p = d / "s.toml"
    p.write_text(text[:start] + f'[camera]\ncalibration_file = "{calibration}"\n\n' + text[end:])
    return p


def _campaign(d: Path, scenario: str = "seed") -> Path:
    p = d / "c.toml"
    p.write_text(small_campaign(scenario=scenario, runs=2, chunk_size=1, duration=0.2, tilt_max=None,
                                min_fov_margin=None))
    return p


def _study_dir(d: Path) -> Path:
    """A campaign study directory with its manifest, as a first run writes it."""
    from visrhc.studies.campaign import CampaignSpec

    out = d / "study"
    store.StudyStore.open(out, CampaignSpec.load(_campaign(d)).study().manifest())
    return out


# Each field: (the `what` its reader names, its size cap, where the bad file goes given the test's
# directory, the command that reads it).
def _scenario_file(d: Path) -> tuple[Path, list[str]]:
    bad = d / "bad.toml"
    return bad, ["validate", str(bad)]


def _calibration_file(d: Path) -> tuple[Path, list[str]]:
    bad = d / "cam.yaml"
    return bad, ["validate", str(_scenario_with_calibration(d, bad))]


def _campaign_file(d: Path) -> tuple[Path, list[str]]:
    bad = d / "bad_campaign.toml"
    return bad, ["campaign", str(bad), "--out", str(d / "o"), "--quiet"]


def _campaign_scenario(d: Path) -> tuple[Path, list[str]]:
    bad = d / "base.toml"
    return bad, ["campaign", str(_campaign(d, str(bad))), "--out", str(d / "o"), "--quiet"]


def _study_manifest(d: Path) -> tuple[Path, list[str]]:
    out = _study_dir(d)
    bad = out / store.MANIFEST
    bad.unlink()
    return bad, ["campaign", str(_campaign(d)), "--out", str(out), "--quiet"]


def _chunk_file(d: Path) -> tuple[Path, list[str]]:
    out = _study_dir(d)
    return out / store.CHUNKS / "chunk-000000.parquet", ["campaign", str(_campaign(d)), "--out", str(out), "--quiet"]


def _mujoco_model(d: Path) -> tuple[Path, list[str]]:
    bad = d / "robot.xml"
    text = (PACKAGE / "scenarios" / "mujoco_ur5e_tag.toml").read_text()
    p = d / "m.toml"
    p.write_text(text.replace('model = "ur5e"', f'model = "{bad}"', 1))
    return bad, ["validate", str(p)]


def _instruction_baseline(d: Path) -> tuple[Path, list[str]]:
    bad = d / "baseline.json"
    return bad, ["bench", "--instructions", "--check", str(bad)]


FILE_FIELDS = {
    "scenario file": (MAX_FILE_BYTES, _scenario_file),
    "calibration file": (files.MAX_TEXT_BYTES, _calibration_file),
    "campaign file": (files.MAX_TEXT_BYTES, _campaign_file),
    "campaign's scenario file": (MAX_FILE_BYTES, _campaign_scenario),
    "study manifest": (store.MAX_MANIFEST_BYTES, _study_manifest),
    "chunk file": (store.MAX_CHUNK_BYTES, _chunk_file),
    "MuJoCo model file": (MAX_MODEL_BYTES, _mujoco_model),
    "instruction baseline file": (files.MAX_TEXT_BYTES, _instruction_baseline),
}
#: The `what` each reader call of the package names, mapped to the FILE_FIELDS entry testing it.
WHAT = {"scenario file": ["scenario file", "campaign's scenario file"], "calibration file": ["calibration file"],
        "campaign file": ["campaign file"], "study manifest": ["study manifest"], "chunk file": ["chunk file"],
        "MuJoCo model file": ["MuJoCo model file"],
        "instruction baseline file": ["instruction baseline file"],
        # valgrind's own output, in the scratch directory the count made for it (no user path)
        "callgrind output": [],
        # the summary.json of a campaign directory that `visrhc campaign` wrote, read back to
        # draw several campaigns side by side
        "campaign summary": [],
        # read back by `visrhc sweep` from the directory it has just written itself (no user path)
        "sweep summary": []}


def _make(kind: str, path: Path, limit: int) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    if kind == "fifo":
        os.mkfifo(path)
    elif kind == "dev_zero":
        path.symlink_to("/dev/zero")
    elif kind == "directory":
        path.mkdir()
    elif kind == "oversized":
        with open(path, "wb") as f:  # sparse: one byte over the cap costs no disk
            f.truncate(limit + 1)
    elif kind == "bad_bytes":
        path.write_bytes(b"\xff\xfe\x00not text \x80\x81")


REASONS = {"fifo": "not a regular file", "dev_zero": "not a regular file", "directory": "is a directory",
           "oversized": "larger than", "bad_bytes": ("not UTF-8", "truncated or corrupt")}


@pytest.mark.parametrize("kind", list(REASONS))
@pytest.mark.parametrize("field", list(FILE_FIELDS))
def test_every_file_field_refuses_what_is_not_a_bounded_regular_file(tmp_path, field, kind) -> None:
    limit, setup = FILE_FIELDS[field]
    bad, argv = setup(tmp_path)
    _make(kind, bad, limit)
    line = one_error_line(run_cli(*argv, timeout=60))
    assert str(bad) in line, line
    reasons = REASONS[kind]
    assert any(r in line for r in ((reasons,) if isinstance(reasons, str) else reasons)), line
    if kind in ("fifo", "dev_zero"):
        assert not stat.S_ISREG(os.stat(bad).st_mode)  # the reader left it alone


def test_the_reader_reads_a_regular_file_and_counts_what_it_reads(tmp_path) -> None:
    p = tmp_path / "a.txt"
    p.write_text("été\n")
    assert files.read_bounded_text(p, "note") == "été\n"
    assert files.read_bounded_bytes(p, "note", limit=6) == "été\n".encode()
    with pytest.raises(files.FileReadError, match=r"a\.txt: 6 bytes, larger than a note may be \(5 bytes\)"):
        files.read_bounded_text(p, "note", limit=5)
    with pytest.raises(KeyError, match="no such note"):
        files.read_bounded_text(tmp_path / "none", "note", error=KeyError)


# -- the package opens files through the one reader only ------------------------------------------

#: Calls that read a file by themselves (name of the function or method called).
FORBIDDEN = {"open", "read_text", "read_bytes", "load", "safe_load", "loadtxt", "genfromtxt", "fromfile",
             "FileStorage", "read_table", "read_metadata", "ParquetFile", "imread", "read_csv"}
#: Where a forbidden call is right, with why: module (its path in the package) -> allowed call names.
ALLOWED = {
    "files.py": {"open"},  # the reader itself (os.open, non-blocking)
    "bench/timing.py": {"open"},  # /proc/cpuinfo, the machine's own description, no user path
    "result.py": {"open"},
    "outdir.py": {"read_text"},  # the pid in an output lock that a visrhc process made with O_EXCL
    "studies/store.py": {"read_table"},  # parses the bytes the reader returned (pa.BufferReader)
    "camera/calibration.py": {"FileStorage", "safe_load"},  # parse the text the reader returned (FILE_STORAGE_MEMORY)
    "scenario.py": {"load"},  # Scenario.load: the scenario reader
    "studies/engine.py": {"open"},  # StudyStore.open: the store, not a file
}


def _calls(tree: ast.AST):
    for node in ast.walk(tree):
        if isinstance(node, ast.Call):
            f = node.func
            name = f.id if isinstance(f, ast.Name) else f.attr if isinstance(f, ast.Attribute) else None
            yield name, node


def test_no_module_reads_a_file_but_through_the_one_reader() -> None:
    found = []
    for path in sorted(PACKAGE.rglob("*.py")):
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for name, node in _calls(tree):
            if name not in FORBIDDEN or name in ALLOWED.get(path.relative_to(PACKAGE).as_posix(), ()):
                continue
            f = node.func
            # Scenario.load / CampaignSpec.load / StudyStore.open go through the reader themselves.
            if isinstance(f, ast.Attribute) and isinstance(f.value, ast.Name) and \
                    f.value.id in ("Scenario", "CampaignSpec", "StudyStore", "cls", "tomllib", "json"):
                if not (f.value.id in ("tomllib", "json") and name == "load"):
                    continue
            found.append(f"{path.relative_to(PACKAGE)}:{node.lineno}: {name}(...)")
    assert not found, "read a file through visrhc.files instead: " + "; ".join(found)


def test_the_list_of_file_fields_names_every_reader_call_of_the_package() -> None:
    whats = set()
    for path in sorted(PACKAGE.rglob("*.py")):
        if path.name == "files.py":
            continue
        for name, node in _calls(ast.parse(path.read_text(encoding="utf-8"))):
            if name in ("read_bounded_text", "read_bounded_bytes"):
                arg = node.args[1] if len(node.args) > 1 else None
                if isinstance(arg, ast.Name) and arg.id == "what" and path.name == "scenario.py":
                    continue  # visrhc.scenario.read_bounded_text passes its caller's `what` on
                assert isinstance(arg, ast.Constant), f"{path.name}:{node.lineno}: name the file read (a literal)"
                whats.add(arg.value)
    assert whats == set(WHAT), whats ^ set(WHAT)
    assert sorted(f for fs in WHAT.values() for f in fs) == sorted(FILE_FIELDS)


def test_a_chunk_file_is_parsed_from_the_bytes_read(tmp_path) -> None:
    # The reader is the only open of a chunk: a chunk written and read back is the same records.
    pytest.importorskip("pyarrow")
    st = store.StudyStore.open(tmp_path / "s", {"kind": "t", "runs": 2, "chunk_size": 2, "seed": 0, "spec": {}})
    st.write_chunk(0, [{"run": 0, "x": 1.5}, {"run": 1, "x": None}])
    assert st.read_chunk(0) == [{"run": 0, "x": 1.5}, {"run": 1, "x": None}]
    assert json.loads((tmp_path / "s" / store.MANIFEST).read_text())["runs"] == 2
