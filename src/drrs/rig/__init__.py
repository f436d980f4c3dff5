"""Running a controller on a rig: interface, simulated rig, real-time loop, safety, records.

::

    rig = SimulatedRig(params, effects)            # or a hardware Rig subclass
    ctrl = SampledController(controller, command, rate=500.0, rotor_limit=270.0)
    report = run_realtime(rig, ctrl, duration=5.0, record="run.csv",
                          supervisor=Supervisor(SafetyLimits(rotor_limit=270.0)))
    rec = read_recording("run.csv")                # readable even after a kill
    fit = replay_model(rec, params, effects)       # the model against the record
"""

from drrs.rig.interface import Measurement, Rig, RigError
from drrs.rig.realtime import LoopReport, run_realtime
from drrs.rig.recorder import RECORD_COLUMNS, Recorder, Recording, read_recording
from drrs.rig.replay import ControllerReplay, ModelReplay, replay_controller, replay_model
from drrs.rig.simulated import SimulatedRig
from drrs.rig.supervisor import SafetyLimits, Supervisor

__all__ = [
    "RECORD_COLUMNS",
    "ControllerReplay",
    "LoopReport",
    "Measurement",
    "ModelReplay",
    "Recorder",
    "Recording",
    "Rig",
    "RigError",
    "SafetyLimits",
    "SimulatedRig",
    "Supervisor",
    "read_recording",
    "replay_controller",
    "replay_model",
    "run_realtime",
]
