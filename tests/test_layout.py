"""The test tree as the source tree: the core's tests run with the robot application out of reach.

tests/cosim/conftest.py guards every core test (tests/core_guard.py); this
checks that the guard refuses what it must, in a process that has imported
the application before, as an xdist worker that ran a robot test has.
"""
import pytest

from core_guard import guarded


def test_the_guard_refuses_the_application_even_when_it_was_imported_before():
    import flexlambda.robot.model.robot  # noqa: F401  (as a robot test in the same worker would)

    with guarded() as guard:
        with pytest.raises(ModuleNotFoundError, match="imported the application"):
            import flexlambda.robot.model.robot  # noqa: F401, F811
        with pytest.raises(ModuleNotFoundError):
            from flexlambda.robot.study import cosim_profile  # noqa: F401
        import flexlambda.cosim.master.run  # noqa: F401  (the core imports freely)
    assert guard.leaked == []
    import flexlambda.robot.model.robot as again  # put back afterwards

    assert again.RobotModel
