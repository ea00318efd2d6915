#!/usr/bin/env python3
"""The guidance-executive FMUs (FMI 2.0 and 3.0) under fmpy, against the
in-process executive.

Input: a JSON case written by tests/fmpy.rs: the FMU paths, the fixes at
each cut-off, and the commands the in-process executive gave for them.
Exit status 1 after reporting every disagreement."""
import json
import os
import shutil
import sys
import tempfile

from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi2 import FMU2Slave, calloc, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE, free
from fmpy.fmi3 import FMU3Slave
from fmpy.util import read_csv
from fmpy.validation import validate_fmu

case = json.load(open(sys.argv[1]))
fail = []
messages = []


def check(name, ok, detail=""):
    print(("ok   " if ok else "FAIL ") + name + (f": {detail}" if detail and not ok else ""))
    if not ok:
        fail.append(name)


def fmi2_logger(env, name, status, category, message, *args):
    messages.append((status, category.decode() if category else "", message.decode() if message else ""))


def fmi3_logger(env, status, category, message):
    messages.append((status, category.decode() if category else "", message.decode() if message else ""))


callbacks = fmi2CallbackFunctions()
callbacks.logger = fmi2CallbackLoggerTYPE(fmi2_logger)
callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)

FIX = ["fix.epoch", "fix.dx", "fix.dy", "fix.dz", "fix.dvx", "fix.dvy", "fix.dvz",
       "fix.var_x", "fix.var_y", "fix.var_z", "fix.var_vx", "fix.var_vy", "fix.var_vz"]


class Slave:
    """One instance through fmpy's low-level API, the same calls for both
    FMI versions."""

    def __init__(self, md, unzip, name):
        self.v3 = md.fmiVersion.startswith("3")
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        cls = FMU3Slave if self.v3 else FMU2Slave
        self.s = cls(guid=md.guid, unzipDirectory=unzip, modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
        if self.v3:
            self.s.instantiate(logMessage=fmi3_logger)
        else:
            self.s.instantiate(callbacks=callbacks)

    def initialise(self, start):
        self.last = None
        if self.v3:
            self.s.enterInitializationMode(startTime=start)
        else:
            self.s.setupExperiment(startTime=start)
            self.s.enterInitializationMode()
        self.s.exitInitializationMode()

    def real(self, names):
        vrs = [self.vr[n] for n in names]
        return self.s.getFloat64(vrs) if self.v3 else self.s.getReal(vrs)

    def set_bytes(self, name, data):
        """Set a Binary variable: Binary in FMI 3.0, hex digits in 2.0."""
        r = [self.vr[name]]
        if self.v3:
            self.s.setBinary(r, [data])
        else:
            self.s.setString(r, [data.hex()])

    def uplink(self, frames):
        """Set the `uplink` input."""
        self.set_bytes("uplink", frames)

    def step(self, t, h, fix=None):
        """Step from t by h, delivering `fix` first; the command if a new
        one is out (the FMU keeps one out until the master reaches its
        epoch)."""
        if fix is not None:
            vals = [fix["epoch"], *fix["dx"], *fix["var"]]
            vrs = [self.vr[n] for n in FIX]
            (self.s.setFloat64 if self.v3 else self.s.setReal)(vrs, vals)
            self.s.setBoolean([self.vr["fix.valid"]], [True])
        self.s.doStep(currentCommunicationPoint=t, communicationStepSize=h)
        if self.s.getBoolean([self.vr["cmd.valid"]])[0]:
            tcm = (self.s.getInt32 if self.v3 else self.s.getInteger)([self.vr["cmd.tcm"]])[0]
            v = self.real(["cmd.epoch", "cmd.dv_x", "cmd.dv_y", "cmd.dv_z"])
            if tcm != self.last:
                self.last = tcm
                return (tcm, v[0], (v[1], v[2], v[3]))
        return None

    def steps(self, fixes, t, stop=None):
        """From t to `stop` (or the last fix), stepping to each fix epoch
        and delivering the fix with the step that starts there; yields each
        step's command or None."""
        for f in fixes:
            if f["epoch"] > t:
                yield self.step(t, f["epoch"] - t)
                t = f["epoch"]
            yield self.step(t, 600.0, f)
            t += 600.0
        if stop is not None and stop > t:
            yield self.step(t, stop - t)

    def fly(self, fixes, t, stop=None):
        return [c for c in self.steps(fixes, t, stop) if c]

    def time(self):
        return self.real(["time"])[0]

    # A state goes with the last command this side reported.
    def get_state(self):
        return (self.s.getFMUState() if self.v3 else self.s.getFMUstate()), self.last

    def set_state(self, st):
        (self.s.setFMUState if self.v3 else self.s.setFMUstate)(st[0])
        self.last = st[1]

    def free_state(self, st):
        (self.s.freeFMUState if self.v3 else self.s.freeFMUstate)(st[0])

    def serialize(self, st):
        return (self.s.serializeFMUState if self.v3 else self.s.serializeFMUstate)(st[0]), st[1]

    def deserialize(self, blob):
        return (self.s.deserializeFMUState if self.v3 else self.s.deSerializeFMUstate)(blob[0]), blob[1]


def check_fmu(fmu):
    tag = os.path.basename(fmu)
    problems = validate_fmu(fmu)
    check(f"{tag}: validate_fmu finds no problem", problems == [], "; ".join(map(str, problems)))
    md = read_model_description(fmu)
    expected = [(e["tcm"], e["epoch"], tuple(e["dv_mps"])) for e in case["expected"]]
    start, stop = case["start"], case["stop"]

    # simulate_fmu with the fixes as input signals: each fix held from its
    # epoch on (a new fix.epoch is delivered once).
    columns = ["time", "fix.valid"] + FIX
    rows = [(start, False) + (0.0,) * 7 + (1.0,) * 6]
    for f in case["fixes"]:
        rows.append((f["epoch"], True, f["epoch"], *f["dx"], *f["var"]))
    # The fixes as an input file (CSV, fmpy's format), read back by fmpy.
    csv = os.path.join(tempfile.mkdtemp(), "fixes.csv")
    with open(csv, "w") as f:
        f.write(",".join(columns) + "\n")
        for r in rows:
            f.write(",".join(str(int(v)) if isinstance(v, bool) else repr(float(v)) for v in r) + "\n")
    outputs = ["cmd.valid", "cmd.tcm", "cmd.epoch", "cmd.dv_x", "cmd.dv_y", "cmd.dv_z", "count.refused_inputs", "count.fixes"]
    # On fixed grids of 1 h, 6 h, 1 day and 3 days (a fix then comes up to
    # 3 days after its cut-off, after its TCM's epoch): every TCM commanded,
    # each command seen at least once and equal to the in-process one.
    signals = read_csv(csv)
    shutil.rmtree(os.path.dirname(csv), ignore_errors=True)
    for grid in (3600.0, 21600.0, 86400.0, 3 * 86400.0):
        res = simulate_fmu(fmu, start_time=start, stop_time=stop, output_interval=grid, input=signals, output=outputs)
        got = []
        for r in res:
            c = (int(r["cmd.tcm"]), float(r["cmd.epoch"]), (float(r["cmd.dv_x"]), float(r["cmd.dv_y"]), float(r["cmd.dv_z"])))
            if r["cmd.valid"] and (not got or got[-1][0] != c[0]):
                got.append(c)
        check(f"{tag}: simulate_fmu on a {grid / 3600:g} h grid commands the in-process maneuvers bit for bit", got == expected, f"{got} vs {expected}")
        check(f"{tag}: {grid / 3600:g} h grid: every fix taken, none refused",
              int(res[-1]["count.refused_inputs"]) == 0 and int(res[-1]["count.fixes"]) == len(expected))

    unzip = extract(fmu)
    a, b = Slave(md, unzip, "a"), Slave(md, unzip, "b")
    a.initialise(start)
    b.initialise(start)
    ca, cb = [], []
    for x, y in zip(a.steps(case["fixes"], start, stop), b.steps(case["fixes"], start, stop)):
        ca += [x] if x else []
        cb += [y] if y else []
    check(f"{tag}: two instances stepped alternately, each as the in-process executive", ca == expected and cb == expected, f"{ca} / {cb}")

    a.s.reset()
    a.initialise(start)
    check(f"{tag}: reset then re-initialise flies the same", a.fly(case["fixes"], start, stop) == expected)

    # The fix delivered with the step from the cut-off that ends on the
    # TCM's epoch, or one second after it: commanded all the same; the
    # second is seen past its epoch, which is logged as a warning.
    f0 = case["fixes"][0]
    for past in (0.0, 1.0):
        a.s.reset()
        a.initialise(start)
        messages.clear()
        a.step(start, f0["epoch"] - start)
        got = a.step(f0["epoch"], expected[0][1] + past - f0["epoch"], f0)
        check(f"{tag}: a step from the cut-off to {past:g} s past the TCM commands it", got == expected[0], f"{got} vs {expected[0]}")
        check(f"{tag}: {past:g} s past: a late command is logged (and only then)",
              any("master has passed" in m for _, _, m in messages) == (past > 0), f"{messages}")

    # Save after the second TCM, fly on, restore (saved and deserialised), fly on again.
    a.s.reset()
    a.initialise(start)
    first, rest = case["fixes"][:2], case["fixes"][2:]
    c1 = a.fly(first, start)
    t_mid = a.time()
    state = a.get_state()
    blob = a.serialize(state)
    c2 = a.fly(rest, t_mid, stop)
    restored = a.deserialize(blob)
    a.set_state(restored)
    check(f"{tag}: time restored", a.time() == t_mid)
    c3 = a.fly(rest, t_mid, stop)
    a.set_state(state)
    c4 = a.fly(rest, t_mid, stop)
    check(f"{tag}: get/set FMU state restores identical behaviour", c1 + c4 == expected, f"{c1 + c4}")
    check(f"{tag}: serialize/deserialize FMU state restores identical behaviour", c2 == c3 and c1 + c3 == expected, f"{c2} vs {c3}")
    a.free_state(state)
    a.free_state(restored)
    # The executive's whole memory: the chain's legs (42 numbers each) dominate.
    bound = 4096 + 8 * 42 * case["nodes"]
    check(f"{tag}: serialised state holds the memory in {len(blob[0])} bytes (< {bound})", 0 < len(blob[0]) < bound)

    # Another scenario's plan, which the FMU does not carry, set as the
    # `plan` parameter before initialisation: it flies as in process.
    o = case["other"]
    c = Slave(md, unzip, "other")
    c.set_bytes("plan", bytes.fromhex(o["plan"]))
    c.initialise(o["start"])
    want = [(e["tcm"], e["epoch"], tuple(e["dv_mps"])) for e in o["expected"]]
    got = c.fly(o["fixes"], o["start"], o["stop"])
    check(f"{tag}: another plan set as the `plan` parameter flies as in process", got == want, f"{got} vs {want}")

    # The ground's updates through `uplink`: a guidance update for TCM 1
    # and one for another plan; the first changes TCM 1 as in process, the
    # second is refused, logged and counted, and TCM 1 is the plan's.
    for frames, want, refused, what in ((bytes.fromhex(case["uplink"]), case["uplinked"], 0, "an update"),
                                         (bytes.fromhex(case["foreign"]), case["expected"][0], 1, "another plan's update")):
        a.s.reset()
        a.initialise(start)
        messages.clear()
        f = case["fixes"][0]
        a.step(start, f["epoch"] - start)
        a.uplink(frames)
        got = a.step(f["epoch"], 600.0, f)
        n = (a.s.getInt32 if a.v3 else a.s.getInteger)([a.vr["count.refused_inputs"], a.vr["count.updates"]])
        check(f"{tag}: {what} through uplink: TCM 1 as in process", got == (want["tcm"], want["epoch"], tuple(want["dv_mps"])), f"{got} vs {want}")
        check(f"{tag}: {what} through uplink: counted", list(n) == [refused, 1 - refused], f"{list(n)}")
        if refused:
            check(f"{tag}: the refused update is logged", any("uplink" in m and "plan" in m for _, _, m in messages), f"{messages}")

    # An illegal call order is an error, logged, and the instance survives.
    messages.clear()
    a.s.reset()
    try:
        a.s.doStep(currentCommunicationPoint=start, communicationStepSize=60.0)
        check(f"{tag}: doStep before initialisation is refused", False)
    except Exception:
        check(f"{tag}: doStep before initialisation is refused", True)
    check(f"{tag}: the refusal is logged", any("doStep is not allowed" in m for _, _, m in messages), f"{messages}")
    a.initialise(start)
    check(f"{tag}: the instance works after the refusal", a.fly(case["fixes"], start, stop) == expected)
    for s in (a, b):
        s.s.terminate()
        s.s.freeInstance()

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
            Slave(md, d, "bad")
            check(f"{tag}: a {what} plan fails instantiation", False)
        except Exception:
            check(f"{tag}: a {what} plan fails instantiation", True)
        check(f"{tag}: a {what} plan is logged", any("plan" in m for _, _, m in messages), f"{messages}")
        shutil.rmtree(d, ignore_errors=True)
    shutil.rmtree(unzip, ignore_errors=True)


for path in case["fmus"]:
    check_fmu(path)
if fail:
    print("failed:", ", ".join(fail))
    sys.exit(1)
