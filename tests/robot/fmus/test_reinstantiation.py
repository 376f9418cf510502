"""A second copy of an FMU in the same process: the second co-simulation of a session.

pythonfmu's wrapper finds the slave module in sys.modules, so without the
builder's prologue/epilogue (cosim/pythonfmu_compat/wrapper_guard.py, point 3) the second
instantiation, after the first extraction was deleted, runs the new source in
the old namespace and the host segfaults. Run in a child process: a segfault
must fail the test, not kill the suite.
"""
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
