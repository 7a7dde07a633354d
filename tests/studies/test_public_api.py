"""The public names: importable from ``visrhc`` or from ``visrhc.studies`` (lazily, so that
``import visrhc`` stays light), and no name a subpackage exports shadows one of its modules."""

import importlib
import pkgutil

import visrhc
import visrhc.studies


def test_every_name_of_the_top_level_all_is_importable() -> None:
    for name in visrhc.__all__:
        assert getattr(visrhc, name) is not None, name
    for name in ("Intrinsics", "RhcSolver", "BoundedRhcSolver", "VpcSolver", "solve_pnp", "Arm", "Camera",
                 "RunStatus", "ServoLoop", "plan_path", "simulate", "Scenario", "VisrhcError"):
        assert name in visrhc.__all__, name


def test_the_studies_entry_points_resolve_to_their_modules() -> None:
    from visrhc.studies.campaign import run_campaign
    from visrhc.studies.sweep import sweep

    assert visrhc.studies.run_campaign is run_campaign
    assert visrhc.studies.run_sweep is sweep
    for name in visrhc.studies.__all__:
        value = getattr(visrhc.studies, name)
        assert getattr(importlib.import_module(value.__module__), name.replace("run_sweep", "sweep")) is value


def test_no_exported_name_is_also_a_submodule() -> None:
    for package in ("visrhc.studies", "visrhc.camera", "visrhc.mujoco", "visrhc.cli"):
        module = importlib.import_module(package)
        subs = {m.name for m in pkgutil.iter_modules(module.__path__)}
        assert not subs & set(getattr(module, "__all__", ())), package
