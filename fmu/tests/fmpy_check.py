#!/usr/bin/env python3
"""The guidance-executive FMU under fmpy, against the in-process executive.

Input: a JSON case written by tests/fmpy.rs: the FMU path, the fixes at
each cut-off, and the commands the in-process executive gave for them.
Exit status 1 on the first disagreement."""
import ctypes
import json
import os
import shutil
import sys
import tempfile

import numpy as np
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi2 import FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE, calloc, free, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE
from fmpy.validation import validate_fmu

case = json.load(open(sys.argv[1]))
fmu = case["fmu"]
fail = []


def check(name, ok, detail=""):
    print(("ok   " if ok else "FAIL ") + name + (f": {detail}" if detail and not ok else ""))
    if not ok:
        fail.append(name)


# 1. validation
problems = validate_fmu(fmu)
check("validate_fmu finds no problem", problems == [], "; ".join(map(str, problems)))

md = read_model_description(fmu)
vr = {v.name: v.valueReference for v in md.modelVariables}
expected = [(e["tcm"], e["epoch"], tuple(e["dv_mps"])) for e in case["expected"]]
start, stop = case["start"], case["stop"]

# 2. simulate_fmu with the fixes as input signals: each fix held from its
# epoch on (a new fix.epoch is delivered once).
names = ["fix.valid", "fix.epoch", "fix.dx", "fix.dy", "fix.dz", "fix.dvx", "fix.dvy", "fix.dvz",
         "fix.var_x", "fix.var_y", "fix.var_z", "fix.var_vx", "fix.var_vy", "fix.var_vz"]
dtype = [("time", np.double), ("fix.valid", np.bool_)] + [(n, np.double) for n in names[1:]]
rows = [(start, False) + (0.0,) * 7 + (1.0,) * 6]
for f in case["fixes"]:
    rows.append((f["epoch"], True, f["epoch"], *f["dx"], *f["var"]))
signals = np.array(rows, dtype=dtype)
outputs = ["cmd.valid", "cmd.tcm", "cmd.epoch", "cmd.dv_x", "cmd.dv_y", "cmd.dv_z", "count.refused_inputs", "count.fixes"]
res = simulate_fmu(fmu, start_time=start, stop_time=stop, output_interval=21600.0, input=signals, output=outputs)
got = [(int(r["cmd.tcm"]), float(r["cmd.epoch"]), (float(r["cmd.dv_x"]), float(r["cmd.dv_y"]), float(r["cmd.dv_z"]))) for r in res if r["cmd.valid"]]
check("simulate_fmu commands the in-process maneuvers bit for bit", got == expected, f"{got} vs {expected}")
check("no input refused", int(res[-1]["count.refused_inputs"]) == 0 and int(res[-1]["count.fixes"]) == len(expected))


# 3. the low-level API: two instances at once, reset, FMU states.
messages = []


def logger(env, name, status, category, message, *args):
    messages.append((status, category.decode() if category else "", message.decode() if message else ""))


callbacks = fmi2CallbackFunctions()
callbacks.logger = fmi2CallbackLoggerTYPE(logger)
callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)

unzip = extract(fmu)
R = lambda n: vr[n]  # noqa: E731


def new(name, directory=unzip):
    s = FMU2Slave(guid=md.guid, unzipDirectory=directory, modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
    s.instantiate(callbacks=callbacks)
    return s


def initialise(s):
    s.setupExperiment(startTime=start)
    s.enterInitializationMode()
    s.exitInitializationMode()


def step_to(s, t, h, fix=None):
    """Step from t by h, delivering `fix` first; the command if one came."""
    if fix is not None:
        s.setReal([R(n) for n in names[1:]], [fix["epoch"], *fix["dx"], *fix["var"]])
        s.setBoolean([R("fix.valid")], [True])
    s.doStep(currentCommunicationPoint=t, communicationStepSize=h)
    if s.getBoolean([R("cmd.valid")])[0]:
        tcm = s.getInteger([R("cmd.tcm")])[0]
        v = s.getReal([R("cmd.epoch"), R("cmd.dv_x"), R("cmd.dv_y"), R("cmd.dv_z")])
        return (tcm, v[0], (v[1], v[2], v[3]))
    return None


def steps(s, fixes, t=None, to_stop=True):
    """Step from time t (default start) to the stop (or the last fix),
    stepping to each fix epoch and delivering the fix with the step that
    starts there; yields each step's command or None."""
    t = start if t is None else t
    for f in fixes:
        if f["epoch"] > t:
            yield step_to(s, t, f["epoch"] - t)
            t = f["epoch"]
        yield step_to(s, t, 600.0, f)
        t += 600.0
    if to_stop and stop > t:
        yield step_to(s, t, stop - t)


def fly(s, fixes, t=None, to_stop=True):
    return [c for c in steps(s, fixes, t, to_stop) if c]


a, b = new("a"), new("b")
initialise(a)
initialise(b)
# Two instances stepped alternately, each with its own state.
ca, cb = [], []
for x, y in zip(steps(a, case["fixes"]), steps(b, case["fixes"])):
    ca += [x] if x else []
    cb += [y] if y else []
check("two instances at once, each as the in-process executive", ca == expected and cb == expected, f"{ca} / {cb}")

a.reset()
initialise(a)
check("reset then re-initialise flies the same", fly(a, case["fixes"]) == expected)

# Saved and serialised states: save after the second TCM, fly on, restore, fly on again.
a.reset()
initialise(a)
first, rest = case["fixes"][:2], case["fixes"][2:]
c1 = fly(a, first, to_stop=False)
t_mid = a.getReal([R("time")])[0]
state = a.getFMUstate()
blob = a.serializeFMUstate(state)
c2 = fly(a, rest, t=t_mid)
restored = a.deSerializeFMUstate(blob)
a.setFMUstate(restored)
check("time restored", a.getReal([R("time")])[0] == t_mid)
c3 = fly(a, rest, t=t_mid)
a.setFMUstate(state)
c4 = fly(a, rest, t=t_mid)
check("get/set FMU state restores identical behaviour", c1 + c4 == expected, f"{c1 + c4}")
check("serialize/deserialize FMU state restores identical behaviour", c2 == c3 and c1 + c3 == expected, f"{c2} vs {c3}")
a.freeFMUstate(state)
a.freeFMUstate(restored)
check(f"serialised state is small ({len(blob)} bytes)", 0 < len(blob) < 8192)

# An illegal call order is an error, logged, and the instance survives.
messages.clear()
a.reset()
try:
    a.doStep(currentCommunicationPoint=start, communicationStepSize=60.0)
    check("doStep before initialisation is refused", False)
except Exception:
    check("doStep before initialisation is refused", True)
check("the refusal is logged", any("doStep is not allowed" in m for _, _, m in messages), f"{messages}")
initialise(a)
check("the instance works after the refusal", fly(a, case["fixes"]) == expected)
for s in (a, b):
    s.terminate()
    s.freeInstance()

# A missing or corrupt plan fails instantiation with a logged message.
for what, content in (("corrupt", b"GCPL\x00garbage"), ("missing", None)):
    d = tempfile.mkdtemp()
    shutil.copytree(unzip, d, dirs_exist_ok=True)
    plan = os.path.join(d, "resources", "plan.gcpl")
    if content is None:
        os.remove(plan)
    else:
        open(plan, "wb").write(content)
    messages.clear()
    try:
        new("bad", d)
        check(f"a {what} plan fails instantiation", False)
    except Exception:
        check(f"a {what} plan fails instantiation", True)
    check(f"a {what} plan is logged", any("plan" in m for _, _, m in messages), f"{messages}")
    shutil.rmtree(d, ignore_errors=True)
shutil.rmtree(unzip, ignore_errors=True)

if fail:
    print("failed:", ", ".join(fail))
    sys.exit(1)
