"""Property-based fuzzing of the scenario reader and checks through Python: any
generated dict, TOML text or ``--vary`` spec gives a checked scenario or one
``ScenarioError`` (``VariationError`` for a spec), never another exception.

``make test`` runs a small seeded share (derandomized, so CI is reproducible);
``make fuzz`` sets ``VISRHC_FUZZ_EXAMPLES`` to run far more (≥ 100 000 cases in all).
"""

from __future__ import annotations

import copy
import math
import os
import tomllib

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import visrhc
from visrhc import ScenarioError
from visrhc.studies.vary import Variation, VariationError, check_variations, draw_variants

from ..conftest import SEED

#: Examples per property: a seeded share in ``make test``, ``make fuzz`` raises it.
EXAMPLES = int(os.environ.get("VISRHC_FUZZ_EXAMPLES", "150"))
FUZZ = settings(
    max_examples=EXAMPLES,
    derandomize="VISRHC_FUZZ_EXAMPLES" not in os.environ,
    deadline=None,
    suppress_health_check=list(HealthCheck),
    database=None,
)

SEED_DICT = tomllib.loads(SEED.read_text())


def _paths(d: dict, prefix: str = "") -> list[str]:
    out = []
    for k, v in d.items():
        out.append(prefix + k)
        if isinstance(v, dict):
            out += _paths(v, prefix + k + ".")
    return out


#: Every field of the seed file, plus names it leaves out, to put values where they belong.
PATHS = _paths(SEED_DICT) + [
    "initial.estimate_position", "initial.estimate_rotation_vector", "target.motion", "target.motion.kind",
    "target.motion.twist", "simulation.image_noise_std", "planner.kind", "rhc.kmax", "passivity.gains",
    "cost.input_weights", "unknown_table.field", "camera.fov_x.extra",
]

floats = st.floats(allow_nan=True, allow_infinity=True) | st.sampled_from(
    [0.0, -0.0, 1e-308, 5e-324, 1e308, -1e308, 1e200, math.pi, 2 * math.pi, 1e-6])
ints = st.integers() | st.sampled_from([0, -1, 1, 2**31, 2**53 + 1, 2**63, 2**64, -(2**63) - 1, 10**300])
scalars = st.none() | st.booleans() | floats | ints | st.text(max_size=12)
values = st.recursive(
    scalars,
    lambda inner: st.lists(inner, max_size=6) | st.dictionaries(st.text(max_size=8), inner, max_size=4),
    max_leaves=12,
)
#: Arrays of the right kind but any length (a quaternion, a 4-number point, a 7-twist, ...).
arrays = st.lists(floats | ints, max_size=8) | st.lists(st.lists(floats, max_size=5), max_size=6)


def _set(d: dict, path: str, value: object) -> None:
    node = d
    parts = path.split(".")
    for p in parts[:-1]:
        nxt = node.get(p)
        if not isinstance(nxt, dict):
            nxt = {}
            node[p] = nxt
        node = nxt
    node[parts[-1]] = value


@st.composite
def mutated_dicts(draw: st.DrawFn) -> dict:
    d = copy.deepcopy(SEED_DICT)
    for _ in range(draw(st.integers(1, 4))):
        path = draw(st.sampled_from(PATHS))
        if draw(st.booleans()) and "." in path:
            parent, _, leaf = path.rpartition(".")
            node = d
            for p in parent.split("."):
                node = node.get(p, {}) if isinstance(node, dict) else {}
            if isinstance(node, dict):
                node.pop(leaf, None)  # a field left out
            continue
        _set(d, path, draw(values | arrays))
    return d


def _scenario_or_error(build) -> None:
    try:
        s = build()
    except ScenarioError as e:
        msg = str(e).strip()
        assert msg and "\n" not in msg, msg
        return
    assert isinstance(s, visrhc.Scenario)
    assert s.num_steps >= 1 and math.isfinite(s.period) and s.period > 0


@FUZZ
@given(mutated_dicts())
def test_from_dict_gives_a_scenario_or_one_scenario_error(d: dict) -> None:
    _scenario_or_error(lambda: visrhc.Scenario.from_dict(d))


@FUZZ
@given(st.dictionaries(st.text(max_size=10), values, max_size=6))
def test_from_dict_of_anything_gives_a_scenario_error(d: dict) -> None:
    _scenario_or_error(lambda: visrhc.Scenario.from_dict(d))


def _toml_value(v: object) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return "nan" if math.isnan(v) else ("inf" if v == math.inf else "-inf" if v == -math.inf else repr(v))
    if isinstance(v, int):
        return str(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f'"{k}" = {_toml_value(x)}' for k, x in v.items()) + "}"
    return '""'  # None has no TOML form: an empty string stands in


def _to_toml(d: dict) -> str:
    lines = [f"{k} = {_toml_value(v)}" for k, v in d.items() if not isinstance(v, dict)]
    for k, v in d.items():
        if isinstance(v, dict):
            lines.append(f'["{k}"]')
            lines += [f'"{kk}" = {_toml_value(vv)}' for kk, vv in v.items()]
    return "\n".join(lines) + "\n"


@FUZZ
@given(mutated_dicts())
def test_from_toml_of_mutated_files_gives_a_scenario_or_one_scenario_error(d: dict) -> None:
    _scenario_or_error(lambda: visrhc.Scenario.from_toml(_to_toml(d)))


SEED_TEXT = SEED.read_text()


@FUZZ
@given(st.integers(0, len(SEED_TEXT)), st.integers(0, 40), st.text(max_size=20))
def test_from_toml_of_spliced_text_gives_a_scenario_or_one_scenario_error(at: int, cut: int, insert: str) -> None:
    _scenario_or_error(lambda: visrhc.Scenario.from_toml(SEED_TEXT[:at] + insert + SEED_TEXT[at + cut:]))


SEED_SCENARIO = visrhc.Scenario.load(SEED)
specs = st.builds(
    lambda path, kind, value: f"{path}={kind}:{value}",
    st.sampled_from(PATHS) | st.text(max_size=15),
    st.sampled_from(["normal", "uniform", "set", "bogus", ""]),
    st.text(max_size=12) | floats.map(repr) | st.sampled_from(["[0.1, 0.2]", "1e308", "-1", "nan", "[[1]]"]),
) | st.text(max_size=30)


@FUZZ
@given(specs)
def test_vary_specs_give_variants_or_one_variation_error(spec: str) -> None:
    try:
        v = Variation.parse(spec)
        check_variations(SEED_SCENARIO, [v])
    except VariationError as e:
        assert str(e).startswith("--vary") and "\n" not in str(e).strip(), e
        return
    variants = draw_variants(SEED_SCENARIO, [v], runs=2, seed=0)
    assert len(variants) == 2


@pytest.mark.parametrize("bad", [b"\x00" * 3, 3, None, ["a"], {"a": 1}])
def test_from_toml_rejects_what_is_not_text(bad: object) -> None:
    with pytest.raises(ScenarioError, match="expected TOML text"):
        visrhc.Scenario.from_toml(bad)  # type: ignore[arg-type]


@pytest.mark.parametrize("bad", ["text", 3, None, ["a"]])
def test_from_dict_rejects_what_is_not_a_mapping(bad: object) -> None:
    with pytest.raises(ScenarioError, match="expected a mapping"):
        visrhc.Scenario.from_dict(bad)  # type: ignore[arg-type]
