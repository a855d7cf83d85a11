"""The `dependencies` of every packaged FMU's outputs, checked from the outside.

The modelDescription says, for each output, which inputs it depends on directly:
a change of the input moves the output at the same communication point, before
any doStep. This test reads that list with fmpy's parser and measures it through
fmpy's C API: in a few states of each model (set up so that each dependency can
show: a foot in contact, a muscle active, a target inside the workspace), it
perturbs one input at a time, reads every output and puts the input back. An
output that moves without being declared is a missed dependency (a master would
miss a real algebraic loop); a declared one that never moves in any state is a
false loop, unless it is listed in NOT_SHOWN with the reason it cannot show
under a small perturbation.

The same for `<InitialUnknowns>`: in initialization mode, after the state's
start values, every input and every parameter is perturbed in turn. The inputs
that move an output there must be exactly those declared; the parameters that
move it must be among those declared (the table declares every parameter, which
is what the standard's "no attribute" would mean too, but the inputs exactly:
they are what could close a loop at initialization).

Run after packaging (scripts/test.sh does both).
"""

import os
import shutil
from pathlib import Path

import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

ROOT = Path(__file__).resolve().parents[2]
FMU_DIR = Path(os.environ.get("FMU_DIR", ROOT / "target" / "fmus"))

# A state: values set in initialization mode, steps taken, then (optionally) more
# values set and more steps. Each dependency must show in at least one state.
STATES = {
    "jumper": [{"set": {"u_hip": 0.5, "u_knee": 0.5, "u_ankle": 0.5, "tip.fz": 2.0}, "steps": 50}],
    "substrate": [
        # Tilted foot pressed in, moving: stick (the spring follows x, the damper vx).
        {"set": {"foot.z": -0.002, "foot.pitch": 0.5, "foot.vx": 0.01, "foot.vz": -0.01,
                 "foot.pitch_rate": 0.1, "foot.x": 0.001}, "steps": 5},
        # Sliding: friction follows the normal force.
        {"set": {"foot.z": -0.002, "foot.pitch": 0.5, "foot.vx": 0.5, "foot.vz": -0.01,
                 "foot.pitch_rate": 0.1}, "steps": 5},
        # A plastic substrate pressed deep at one place, then touched at its edge:
        # the force follows x (the memory) and, through the rate factor, vz.
        {"set": {"preset": 3, "foot.z": -0.004, "foot.pitch": 1.2, "foot.vz": -0.01},
         "steps": 20, "then": {"foot.z": -0.003, "foot.x": 0.0005, "foot.vx": 0.002}, "more": 2},
    ],
    "aquarium": [{"set": {"torque": 0.002, "body_velocity": 0.1}, "steps": 20}],
    "frog": [{"set": {"activation": 0.5, "theta": 0.3, "rate": 2.0, "F_normal": 0.05}, "steps": 20}],
    "musculotendon": [
        {"set": {"tendon_model": 0, "ankle.angle": 0.2, "ankle.velocity": 0.5, "knee.angle": 0.3,
                 "knee.velocity": 0.5, "tibialis_anterior.excitation": 1.0,
                 "gastrocnemius_lateralis.excitation": 1.0,
                 "gastrocnemius_medialis.excitation": 1.0}, "steps": 100},
        # Active from the start with the rigid tendon: the initial forces follow the
        # joints' velocities too (force-velocity); tibialis anterior not slack.
        {"set": {"tendon_model": 0, "ankle.angle": -0.3, "ankle.velocity": 0.5, "knee.angle": 0.3,
                 "knee.velocity": 0.5, "tibialis_anterior.initial_activation": 0.5,
                 "gastrocnemius_lateralis.initial_activation": 0.5,
                 "gastrocnemius_medialis.initial_activation": 0.5}, "steps": 10},
    ],
    "manipulator": [
        {"set": {"target.x": 0.0, "target.z": -0.06, "target.pitch": 0.3}, "steps": 20},
        # Another pose: the encoders' counts and the sag show every pose component.
        {"set": {"target.x": 0.01, "target.z": -0.05, "target.pitch": 1.0}, "steps": 20},
    ],
    "antagonist": [
        {"set": {"control_mode": 0, "u_flexor": 0.3, "u_extensor": 0.2, "torque_ext": 0.001},
         "steps": 20},
        # Lambda model with both muscles stretched just beyond their thresholds.
        {"set": {"control_mode": 1, "lambda_flexor": 0.1, "lambda_extensor": 0.1}, "steps": 20},
    ],
    # No inputs: every output follows the parameters and time alone.
    "signals": [{"set": {"kind": 2, "t0": 0.0, "t1": 0.05, "to": 2.0}, "steps": 20}],
    "robot_adapter": [{"set": {"offline": True, "target.z": -0.06}, "steps": 20}],
    "aquarium_adapter": [{"set": {"offline": True, "torque": 0.002}, "steps": 20}],
}

# Declared dependencies that a small perturbation cannot show, with the reason.
NOT_SHOWN = {
    ("substrate", "contact.tangential_state"): "an Integer (0/1/2): it changes only when the "
    "friction crosses its limit, which a 1e-4 perturbation reaches only at that instant",
    ("antagonist", "stiffness"): "the reflex's part of it is the lambda model's slope, k inside "
    "the unclamped range and 0 outside: a step in lambda, never a slope",
    ("antagonist", "damping_ratio"): "the reflex's damping k mu, like the stiffness: a step in "
    "lambda",
    ("manipulator", "workspace_clamped"): "a Boolean: it flips only when the target crosses the "
    "workspace's edge",
}

# The same for initialization mode.
INIT_NOT_SHOWN = {
    **NOT_SHOWN,
    ("manipulator", "wrist.measured_angle"): "an encoder reading (4096 counts a turn, 1.5 mrad): "
    "the wrist takes the pitch the other joints leave, and moves with x and z under these "
    "perturbations by less than a count",
}


def _typed(slave, v):
    kind = "Integer" if v.type == "Enumeration" else v.type
    return getattr(slave, "get" + kind), getattr(slave, "set" + kind)


def _observe(path, md, state, initialization=False):
    """{output name: set of input names that moved it} in one state: after its
    steps, or (`initialization`) in initialization mode after its start values."""
    folder = extract(path)
    slave = FMU2Slave(guid=md.guid, unzipDirectory=folder,
                      modelIdentifier=md.coSimulation.modelIdentifier, instanceName="deps")
    try:
        slave.instantiate()
        slave.setupExperiment(startTime=0.0)
        slave.enterInitializationMode()
        by_name = {v.name: v for v in md.modelVariables}

        def put(values):
            for name, x in values.items():
                v = by_name[name]
                _typed(slave, v)[1]([v.valueReference], [x])

        put(state["set"])
        if not initialization:
            slave.exitInitializationMode()
            h = float(md.defaultExperiment.stepSize)
            t = 0.0
            for _ in range(state["steps"]):
                slave.doStep(currentCommunicationPoint=t, communicationStepSize=h)
                t += h
            if "then" in state:
                put(state["then"])
                for _ in range(state["more"]):
                    slave.doStep(currentCommunicationPoint=t, communicationStepSize=h)
                    t += h
        outputs = [v for v in md.modelVariables if v.causality == "output"]

        def read():
            return [_typed(slave, v)[0]([v.valueReference])[0] for v in outputs]

        base = read()
        moved = {}
        for u in (v for v in md.modelVariables if v.causality == "input"):
            get, set_ = _typed(slave, u)
            x = get([u.valueReference])[0]
            if u.type == "Real":
                y = x + max(abs(x) * 1e-3, 1e-4)
            elif u.type == "Boolean":
                y = not x
            else:
                y = x + 1
            set_([u.valueReference], [y])
            after = read()
            set_([u.valueReference], [x])
            assert read() == base, f"{u.name}: the outputs did not come back with the input"
            for o, a, b in zip(outputs, base, after):
                if a != b:
                    moved.setdefault(o.name, set()).add(u.name)
        if not initialization:
            slave.terminate()
        return moved
    finally:
        slave.freeInstance()
        shutil.rmtree(folder, ignore_errors=True)


def _compare(model, path, md, declared, initialization, not_shown):
    """The inputs that moved each output over the model's states against those
    `declared` ({output: names}; parameters in it are left aside): none missed,
    none declared that no state showed unless `not_shown` says why."""
    inputs = {v.name for v in md.modelVariables if v.causality == "input"}
    observed = {}
    for state in STATES[model]:
        for name, moved in _observe(str(path), md, state, initialization).items():
            observed.setdefault(name, set()).update(moved)
    where = "at initialization" if initialization else "within a step"
    missed = {o: sorted(i - declared[o]) for o, i in observed.items() if i - declared[o]}
    assert not missed, f"{model}: outputs that move {where} with inputs they do not declare: {missed}"
    unseen = {
        o: sorted((d & inputs) - observed.get(o, set()))
        for o, d in declared.items()
        if (d & inputs) - observed.get(o, set()) and (model, o) not in not_shown
    }
    assert not unseen, f"{model}: declared dependencies {where} that no state showed: {unseen}"


def _model(model):
    path = FMU_DIR / f"{model}.fmu"
    assert path.exists(), f"{path} is missing; run `cargo run -p fmu-package` first"
    return path, read_model_description(str(path))


@pytest.mark.parametrize("model", sorted(STATES))
def test_declared_dependencies_are_the_ones_that_act(model):
    path, md = _model(model)
    declared = {}
    for u in md.outputs:
        assert u.dependencies is not None, f"{u.variable.name} declares no dependencies"
        declared[u.variable.name] = {d.name for d in u.dependencies}
    _compare(model, path, md, declared, False, NOT_SHOWN)


@pytest.mark.parametrize("model", sorted(STATES))
def test_initial_unknowns_declare_the_inputs_that_act_and_the_parameters(model):
    path, md = _model(model)
    inputs = {v.name for v in md.modelVariables if v.causality == "input"}
    declared = {}
    for u in md.initialUnknowns:
        assert u.dependencies is not None, f"{u.variable.name} declares no initial dependencies"
        declared[u.variable.name] = {d.name for d in u.dependencies}
    outputs = {v.name for v in md.modelVariables if v.causality == "output"}
    assert set(declared) == outputs, f"{model}: initial unknowns {sorted(outputs ^ set(declared))}"
    parameters = {v.name for v in md.modelVariables if v.causality == "parameter" and v.initial == "exact"}
    for o, d in declared.items():
        assert parameters <= d, f"{model}: {o} leaves out the parameters {sorted(parameters - d)}"
        assert d <= parameters | inputs, f"{model}: {o} depends on unknowns {sorted(d - parameters - inputs)}"
    _compare(model, path, md, declared, True, INIT_NOT_SHOWN)
