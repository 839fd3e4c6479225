"""The platform record in eval metrics: exact reproduction of a policy's numbers is claimed only
on the CPU model and library versions it was computed with."""

from hexpipe.platform_info import platform_info, same_platform


def test_platform_info_names_cpu_and_versions_and_matches_only_itself():
    here = platform_info()
    assert here["cpu"] and here["python"].count(".") == 2
    assert here["packages"]["numpy"] and here["packages"]["mujoco"]
    assert same_platform(here)
    assert not same_platform(None) and not same_platform({})
    assert not same_platform({**here, "cpu": here["cpu"] + " (another)"})
    assert not same_platform({**here, "packages": {**here["packages"], "numpy": "0.0"}})
