"""The operating point through parameters in other importers: libcosim's SSP loader (a
ParameterSet binding u_start and q_start) and an FMU Manipulation Toolbox container (whose
modelDescription then passes FMPy's validation); both fly as FMPy does."""
import shutil
import subprocess
import sys

import pytest
from fmpy import simulate_fmu
from fmpy.validation import validate_fmu

START = {"u_start": 0.02, "q_start": 5.0}
STOP, STEP = 0.01, 1e-3

SSD = """<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription version="1.0" name="fly"
  xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"
  xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon"
  xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues">
  <ssd:System name="fly">
    <ssd:Elements>
      <ssd:Component name="fly" source="resources/InsectHover.fmu">
        <ssd:Connectors>
          <ssd:Connector name="u_start" kind="parameter"><ssc:Real/></ssd:Connector>
          <ssd:Connector name="q_start" kind="parameter"><ssc:Real/></ssd:Connector>
          <ssd:Connector name="u" kind="output"><ssc:Real/></ssd:Connector>
        </ssd:Connectors>
        <ssd:ParameterBindings>
          <ssd:ParameterBinding>
            <ssd:ParameterValues>
              <ssv:ParameterSet version="1.0" name="operating_point">
                <ssv:Parameters>
PARAMETERS
                </ssv:Parameters>
              </ssv:ParameterSet>
            </ssd:ParameterValues>
          </ssd:ParameterBinding>
        </ssd:ParameterBindings>
      </ssd:Component>
    </ssd:Elements>
  </ssd:System>
  <ssd:DefaultExperiment startTime="0.0"/>
</ssd:SystemStructureDescription>
"""


def fmpy_reference(fmu):
    r = simulate_fmu(str(fmu), fmi_type="CoSimulation", stop_time=STOP, output_interval=STEP, start_values=START,
                     output=["x", "u", "theta"])
    return [float(r[n][-1]) for n in ("x", "u", "theta")]


def test_operating_point_through_libcosim_ssp_parameter_set(fmu, tmp_path):
    """libcosim's SSP loader applies parameter sets to parameters only: u_start and q_start
    reach the FMU, and the run equals FMPy's to rounding."""
    pytest.importorskip("libcosimpy", reason="libcosimpy not installed (pip install libcosimpy)")
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver
    log_output_level(CosimLogLevel.ERROR)
    (tmp_path / "resources").mkdir()
    shutil.copyfile(fmu, tmp_path / "resources" / "InsectHover.fmu")
    params = "\n".join(f'                  <ssv:Parameter name="{k}"><ssv:Real value="{v!r}"/></ssv:Parameter>'
                       for k, v in START.items())
    (tmp_path / "SystemStructure.ssd").write_text(SSD.replace("PARAMETERS", params))
    execution = CosimExecution.from_ssp_file(ssp_path=str(tmp_path), step_size=int(STEP * 1e9))
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer)
    index = execution.slave_index_from_instance_name("fly")
    refs = {v.name.decode(): v.reference for v in execution.slave_variables(index)}
    assert execution.simulate_until(int(STOP * 1e9))
    got = observer.last_real_values(index, [refs["x"], refs["u"], refs["theta"]])
    assert got == pytest.approx(fmpy_reference(fmu), rel=1e-12)
    assert got[1] > 0.005     # the start speed 0.02 m/s was applied (from rest, u stays near 0)


@pytest.mark.skipif(shutil.which("fmucontainer") is None, reason="fmucontainer (fmu-manipulation-toolbox) not installed")
def test_container_with_operating_point_validates_and_flies(fmu, tmp_path):
    """fmucontainer with -auto-parameter: the container passes FMPy's validation (its
    InitialUnknowns are consistent now that the body states are calculated), exposes u_start,
    and flies as the FMU does."""
    shutil.copyfile(fmu, tmp_path / "InsectHover.fmu")
    (tmp_path / "fly.json").write_text('{"name": "fly.fmu", "fmu": ["InsectHover.fmu"], "step_size": %r}' % STEP)
    out = subprocess.run(["fmucontainer", "-container", "fly.json", "-auto-parameter"], cwd=tmp_path,
                         capture_output=True, text=True, timeout=300)
    container = tmp_path / "fly.fmu"
    assert container.is_file(), out.stdout[-2000:] + out.stderr[-2000:]
    assert validate_fmu(str(container)) == []
    # in a process of its own: the container's loader has crashed (in its fmi2Instantiate) in a
    # process that had loaded and freed other FMUs before; a fresh process runs it cleanly
    script = (f"from fmpy import simulate_fmu\n"
              f"r = simulate_fmu({str(container)!r}, stop_time={STOP!r}, output_interval={STEP!r}, "
              f"start_values={ {f'insecthover.{k}': v for k, v in START.items()}!r}, output=['x', 'u', 'theta'])\n"
              f"print(repr([float(r[n][-1]) for n in ('x', 'u', 'theta')]))\n")
    run = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr[-3000:]
    got = eval(run.stdout.strip().splitlines()[-1])
    assert got == pytest.approx(fmpy_reference(fmu), rel=1e-12)
