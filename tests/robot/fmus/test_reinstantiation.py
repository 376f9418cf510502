"""A second copy of an FMU in the same process: the second co-simulation of a session.

pythonfmu's wrapper finds the slave module in sys.modules, so without the
builder's prologue/epilogue (cosim/pythonfmu_compat/wrapper_guard.py, point 3) the second
instantiation, after the first extraction was deleted, runs the new source in
the old namespace and the host segfaults. Run in a child process: a segfault
must fail the test, not kill the suite.
"""
import os
import subprocess
import sys
import textwrap

SCRIPT = textwrap.dedent("""
    import shutil, sys
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    plant = {}  # the plant's outputs after initialization

    def one(path):
        folder = extract(path)
        md = read_model_description(folder)
        fmu = FMU2Slave(guid=md.guid, unzipDirectory=folder, modelIdentifier=md.coSimulation.modelIdentifier,
                        instanceName="copy")
        fmu.instantiate()
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        # the controller steps on the plant's initial state (all zeros is a degenerate mechanism)
        if md.coSimulation.modelIdentifier == "LambdaRobot":
            outputs = [v for v in md.modelVariables if v.causality == "output"]
            plant.update(zip([v.name for v in outputs], fmu.getReal([v.valueReference for v in outputs])))
        inputs = [v for v in md.modelVariables if v.causality == "input" and v.name in plant]
        if inputs:
            fmu.setReal([v.valueReference for v in inputs], [plant[v.name] for v in inputs])
        fmu.doStep(0.0, 1e-3)
        fmu.terminate()
        fmu.freeInstance()
        shutil.rmtree(folder)

    for _ in range(2):
        for path in sys.argv[1:]:
            one(path)
    print("done")
""")


def test_second_copies_of_the_robot_fmus_instantiate_in_one_process(robot_build):
    # The load first: it imports only part of the bundled package, which the
    # controller's copy must then find through its own folder.
    fmus = [str(robot_build / f"{name}.fmu") for name in ("EndEffectorLoad", "LambdaRobot", "Controller",
                                                          "LuGreFriction")]
    run = subprocess.run([sys.executable, "-W", "ignore", "-c", SCRIPT, *fmus], capture_output=True, text=True,
                         timeout=300)
    assert run.returncode == 0, run.stderr[-2000:]
    assert run.stdout.strip().endswith("done")


REUSED = textwrap.dedent("""
    import sys
    from flexlambda.cosim.master import fmu_component
    from flexlambda.robot.study.cosim_profile import robot_cosimulate

    extracted = []
    real = fmu_component.extract_to_temporary
    fmu_component.extract_to_temporary = lambda *a, **k: extracted.append(a[0]) or real(*a, **k)
    runs = [robot_cosimulate(sys.argv[1], scenario="combined", controller="nlc-dob", stop=0.05) for _ in range(3)]
    assert all((r.data == runs[0].data).all() and r.names == runs[0].names for r in runs), "runs differ"
    print(len(extracted), "extractions")
""")


def test_later_runs_in_one_process_reuse_the_extracted_fmus(robot_build):
    # A heap that reuses no freed block at once: a double release (wrapper_guard, points 2 and 4) aborts.
    env = {**os.environ, "GLIBC_TUNABLES": "glibc.malloc.tcache_count=0:glibc.malloc.mxfast=0"}
    run = subprocess.run([sys.executable, "-W", "ignore", "-c", REUSED, str(robot_build / "LambdaRobot.ssp")],
                         capture_output=True, text=True, timeout=300, env=env)
    assert run.returncode == 0, run.stderr[-2000:]
    assert run.stdout.strip().endswith("4 extractions")  # the first run's four FMUs, none after
