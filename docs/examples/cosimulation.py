"""A scripted co-simulation: the FMU stepped by FMPy, the wing command changed while it flies.

    python3 docs/examples/cosimulation.py

The fly starts on its hover (the trim on the flapping orbit, pyfmu.simulate.trim_start).
After two wingbeats the right wing's stroke amplitude is raised by 3 degrees above the left's
for two wingbeats (a differential stroke amplitude: a roll torque), then set back.  The loop
reads the roll angle phi every 1/16 wingbeat; the FMU integrates with its own Runge-Kutta steps in between
(any communication step works).
"""
import math
import shutil

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

from pyfmu import build_fmu
from pyfmu.simulate import trim_start

fmu = build_fmu("drosophila")                      # the path of InsectHover.fmu (cached build)
inputs, initial = trim_start(fmu, "drosophila")    # hover: kinematic commands, orbit state at phase 0
md = read_model_description(fmu)
vr = {v.name: v.valueReference for v in md.modelVariables}
unzipped = extract(fmu)
slave = FMU2Slave(guid=md.guid, unzipDirectory=unzipped, modelIdentifier=md.coSimulation.modelIdentifier,
                  instanceName="fly")
slave.instantiate()
slave.setupExperiment(startTime=0.0)
slave.enterInitializationMode()
# the commands are inputs; the initial body state is set through the parameters x_start ... r_start
start = {**inputs, **{f"{name}_start": value for name, value in initial.items()}}
slave.setReal([vr[k] for k in start], list(start.values()))
slave.exitInitializationMode()

period = 1 / inputs["frequency"]
step = period / 16
base = inputs["stroke_amplitude_right"]
t, phi = 0.0, []
for k in range(16 * 8):                            # eight wingbeats
    raised = 2 * period <= t < 4 * period          # the time-varying command
    slave.setReal([vr["stroke_amplitude_right"]], [base + (math.radians(3) if raised else 0.0)])
    slave.doStep(currentCommunicationPoint=t, communicationStepSize=step)
    t += step
    phi.append(slave.getReal([vr["phi"]])[0])
slave.terminate()
slave.freeInstance()
shutil.rmtree(unzipped, ignore_errors=True)

# more lift on the right wing rolls the fly to the left: phi < 0 (x forward, y right, z down)
print(f"roll angle after 2 wingbeats {math.degrees(phi[16 * 2 - 1]):+.3f} deg, after the pulse "
      f"{math.degrees(phi[16 * 4 - 1]):+.3f} deg, after 8 wingbeats {math.degrees(phi[-1]):+.3f} deg")
