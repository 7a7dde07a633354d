"""The typed array reader, property-tested from the schema's own types.

Scenarios: the core lists every fixed-length array field of a scenario
(``Scenario._core.array_fields()``, found by asking the ``Fixed<N>`` reader itself, not a list
kept here); for each field of every shipped scenario a list too long, one too short, a bool, a
NaN and a string must give one ``ScenarioError`` line naming the field, through
``Scenario.from_dict`` (the Python path) and the TOML text. Campaign specs: their reader
:func:`visrhc.studies.campaign_spec.fixed` enters every field it reads in ``ARRAY_FIELDS``, so a full
spec read once lists the campaign's arrays.

``make test`` runs a small seeded share; ``make fuzz`` raises ``VISRHC_FUZZ_EXAMPLES``.
"""

from __future__ import annotations

import copy
import math
import os
import re
import tomllib
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import visrhc
from visrhc import ScenarioError
from visrhc.studies import campaign as cp
from visrhc.studies.campaign_spec import ARRAY_FIELDS

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = int(os.environ.get("VISRHC_FUZZ_EXAMPLES", "150"))
FUZZ = settings(max_examples=EXAMPLES, derandomize="VISRHC_FUZZ_EXAMPLES" not in os.environ, deadline=None,
                suppress_health_check=list(HealthCheck), database=None)

SHIPPED = sorted(p.stem for p in (ROOT / "scenarios").glob("*.toml"))


def _fields() -> list[tuple[str, dict, str, int]]:
    out = []
    for name in SHIPPED:
        path = ROOT / "scenarios" / f"{name}.toml"
        if "plant" in tomllib.loads(path.read_text(encoding="utf-8")):
            # A MuJoCo scenario: visrhc.mujoco completes it (the pixel camera from the model's
            # camera) before the core reads it; tests/mujoco try its bad input.
            continue
        s = visrhc.Scenario.load(path)
        d = s.to_dict()
        out += [(name, d, path, n) for path, n, _ in s._core.array_fields()]
    return out


FIELDS = _fields()


def _set(d: dict, path: str, value) -> dict:
    d = copy.deepcopy(d)
    parts = re.findall(r"[^.\[\]]+|\[\d+\]", path)
    node, last = d, parts[-1]
    for p in parts[:-1]:
        node = node[int(p[1:-1])] if p.startswith("[") else node.setdefault(p, {})
    if last.startswith("["):
        node[int(last[1:-1])] = value
    else:
        node[last] = value
    return d


def test_the_core_lists_the_arrays_of_every_table():
    paths = {(name, path) for name, _, path, _ in FIELDS}
    for name, path in [("ur5e_seed", "robot.hand_eye.position"), ("panda_seed", "robot.target_in_base.rotation_vector"),
                       ("moving_target", "target.motion.amplitude"), ("seed", "camera.fov_x"),
                       ("seed_tag", "target.tags[1].position"), ("seed_bounded", "initial.position")]:
        assert (name, path) in paths, (name, path)
    assert not any(p == "simulation.period" for _, _, p, _ in FIELDS)
    assert len(FIELDS) >= 50


BAD = st.sampled_from(["long", "short", "bool", "nan", "string"])


@FUZZ
@given(case=st.integers(0, len(FIELDS) - 1), bad=BAD, k=st.integers(1, 4), data=st.data())
def test_every_array_field_refuses_a_bad_value_in_one_line(case, bad, k, data):
    name, d, path, n = FIELDS[case]
    i = data.draw(st.integers(0, n - 1))
    good = [0.1 * j for j in range(n)]
    value, at, reason = {
        "long": (good + [0.5] * k, path, f"must have exactly {n} numbers, got {n + k}"),
        "short": (good[: max(0, n - k)], path, f"must have exactly {n} numbers, got {max(0, n - k)}"),
        "bool": (good[:i] + [True] + good[i + 1:], f"{path}[{i}]", "must be a finite number, got true"),
        "nan": (good[:i] + [math.nan] + good[i + 1:], f"{path}[{i}]", "must be a finite number, got NaN"),
        "string": ("0.1", path, "got string"),
    }[bad]
    with pytest.raises(ScenarioError) as e:
        visrhc.Scenario.from_dict(_set(d, path, value))
    text = str(e.value)
    assert text.startswith(f"{at}: "), text
    assert reason in text, text
    assert "\n" not in text


# -- campaign specs ------------------------------------------------------------------------------

START = {"position_min": [-0.3, -0.35, -1.6], "position_max": [0.3, 0.35, -1.1], "tilt_max": 0.2,
         "reference_rotation_vector": [0.0, 0.0, 0.0]}
FULL = {"scenario": "seed", "runs": 2, "controllers": ["passivity"], "start": START,
        "goal": {"position": [-0.23, -0.3, -1.35], "rotation_vector": [0.0, 0.0, 0.0]},
        "perturb": {"image_noise_std": [0.0, 1e-6]}, "overrides": {"simulation": {"duration": 0.4}}}


def _campaign_fields() -> list[tuple[str, int]]:
    ARRAY_FIELDS.clear()
    cp.CampaignSpec.from_dict(copy.deepcopy(FULL))
    return sorted(ARRAY_FIELDS.items())


CAMPAIGN_FIELDS = _campaign_fields()


def test_the_campaign_reader_lists_its_arrays():
    assert ("start.position_min", 3) in CAMPAIGN_FIELDS and ("perturb.image_noise_std", 2) in CAMPAIGN_FIELDS
    assert ("goal.rotation_vector", 3) in CAMPAIGN_FIELDS


@FUZZ
@given(case=st.integers(0, len(CAMPAIGN_FIELDS) - 1), bad=BAD, k=st.integers(1, 4), data=st.data())
def test_every_campaign_array_refuses_a_bad_value_in_one_line(case, bad, k, data):
    path, n = CAMPAIGN_FIELDS[case]
    i = data.draw(st.integers(0, n - 1))
    good = {"start.position_min": [-0.3, -0.35, -1.6], "start.position_max": [0.3, 0.35, -1.1],
            "goal.position": [-0.23, -0.3, -1.35], "perturb.image_noise_std": [0.0, 1e-6]}.get(path, [0.0] * n)
    value, at, reason = {
        "long": (good + [0.5] * k, path, f"must have exactly {n} numbers, got {n + k}"),
        "short": (good[: max(0, n - k)], path, f"must have exactly {n} numbers, got {max(0, n - k)}"),
        "bool": (good[:i] + [True] + good[i + 1:], f"{path}[{i}]", "must be a finite number, got True"),
        "nan": (good[:i] + [math.nan] + good[i + 1:], f"{path}[{i}]", "must be a finite number, got nan"),
        "string": ("0.1", path, ""),
    }[bad]
    table, key = path.split(".")
    d = copy.deepcopy(FULL)
    d[table][key] = value
    with pytest.raises(cp.CampaignError) as e:
        cp.CampaignSpec.from_dict(d)
    text = str(e.value)
    assert text.startswith(f"{at}: "), text
    assert reason in text, text
    assert "\n" not in text
