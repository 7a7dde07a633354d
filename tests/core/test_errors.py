"""The one error vocabulary: every error class of the package derives from VisrhcError, every
Ctrl-C class from Interrupted, and a scenario error carries its field as attributes."""

import importlib
import inspect
import pickle
import pkgutil

import pytest

import visrhc
from visrhc import _core
from visrhc.errors import Interrupted, RobotFaultError, ScenarioError, ServoFaultError, VisrhcError


def package_modules() -> list[str]:
    names = [visrhc.__name__]
    for info in pkgutil.walk_packages(visrhc.__path__, prefix="visrhc."):
        if info.name.endswith("__main__"):
            continue  # runs the command line when imported
        names.append(info.name)
    return names


def exception_classes() -> dict[str, type[BaseException]]:
    """Every exception class defined in a module of the package that imports here."""
    found: dict[str, type[BaseException]] = {}
    for name in package_modules():
        try:
            module = importlib.import_module(name)
        except ImportError:
            continue  # an optional dependency (MuJoCo, Dask) that is not installed
        for obj in vars(module).values():
            if inspect.isclass(obj) and issubclass(obj, BaseException) and obj.__module__.startswith("visrhc"):
                found[f"{obj.__module__}.{obj.__qualname__}"] = obj
    return found


def test_every_error_of_the_package_derives_from_visrhc_error() -> None:
    classes = exception_classes()
    # The walk sees the errors of every room, not only the base one.
    assert {"visrhc.studies.campaign_spec.CampaignError", "visrhc.outdir.OutputError",
            "visrhc.errors.ScenarioError", "visrhc.optional.MissingDependencyError"} <= set(classes)
    bad = [
        name for name, cls in classes.items()
        if not name.rsplit(".", 1)[-1].startswith("_")
        and not issubclass(cls, VisrhcError | Interrupted)
    ]
    assert not bad, f"outside the vocabulary: {bad}"


def test_errors_are_exceptions_and_interrupts_are_keyboard_interrupts() -> None:
    for name, cls in exception_classes().items():
        if issubclass(cls, Interrupted):
            assert issubclass(cls, KeyboardInterrupt) and not issubclass(cls, Exception), name
        elif issubclass(cls, VisrhcError):
            assert issubclass(cls, Exception), name
    assert issubclass(visrhc.SimulationInterrupted, Interrupted)


def test_the_binding_raises_the_classes_of_the_errors_module() -> None:
    assert _core.ScenarioError is ScenarioError is visrhc.ScenarioError
    assert _core.RobotFaultError is RobotFaultError and _core.ServoFaultError is ServoFaultError
    assert issubclass(ScenarioError, ValueError) and issubclass(RobotFaultError, RuntimeError)


def test_a_scenario_error_names_its_field_as_attributes() -> None:
    text = visrhc.Scenario.seed().to_toml().replace("kmax = ", "kmax = 0 #", 1)
    with pytest.raises(ScenarioError) as info:
        visrhc.Scenario.from_toml(text)
    e = info.value
    assert e.path == "rhc.kmax"
    assert e.reason is not None and "got 0" in e.reason
    assert str(e) == f"{e.path}: {e.reason}"
    # The attributes survive a trip to a worker process and back.
    back = pickle.loads(pickle.dumps(e))
    assert type(back) is ScenarioError and (back.path, back.reason, str(back)) == (e.path, e.reason, str(e))


def test_a_nan_from_a_dict_is_named_by_path() -> None:
    d = visrhc.Scenario.seed().to_dict()
    d["initial"]["position"] = [0.1, float("nan"), -1.0]
    with pytest.raises(ScenarioError) as info:
        visrhc.Scenario.from_dict(d)
    assert info.value.path == "initial.position[1]"
    assert "NaN" in (info.value.reason or "")


def test_a_bad_override_of_a_campaign_is_named_from_the_attribute() -> None:
    import tomllib
    from importlib import resources

    from visrhc.studies.campaign import CampaignSpec
    from visrhc.studies.campaign_spec import CampaignError

    d = tomllib.loads((resources.files("visrhc") / "campaigns" / "random_starts.toml").read_text())
    d["overrides"] = {"rhc": {"kmax": 0}}
    with pytest.raises(CampaignError, match=r"^overrides\.rhc\.kmax: "):
        CampaignSpec.from_dict(d)
