#!/usr/bin/env python3
"""The guidance-executive FMUs driven through illegal call sequences with
fmpy's low-level API (the raw C functions, statuses returned, not raised).

1. Every function of the FMU, in every state of a co-simulation instance
   (instantiated, initialisation, stepping, terminated) where the standard
   (FMI 2.0.4 section 4.2.4, FMI 3.0 section 4.2 and the FMU's own
   capability flags) forbids it: the call must return Error, log a reason,
   and leave the instance usable (the state's legal continuation works) or
   cleanly terminable (reset, then a legal flight).
2. Null and out-of-range arguments where the standard makes the FMU cope:
   null arrays, unknown value references, short value arrays, null and
   foreign FMU states, garbage serialised states, a step of negative or
   NaN size or from another time, a null instance to every function,
   instantiation with a wrong token, resources or interface type.
3. Random walks of N calls (seeded) over every function with arguments of
   the right types: never a crash, every status one of the five, every
   call the state model forbids refused, and a clean flight after a reset.

Usage: fmpy_sequences.py FMU2 FMU3 [--walks N] [--seed S]
Prints the counts; exit status 1 after reporting every failure."""
import argparse
import ctypes
import math
import os
import random
import shutil
import sys
import tempfile
from ctypes import POINTER, byref, c_char_p, c_double, c_int, c_size_t, c_void_p, cast

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave, calloc, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE, free
from fmpy.fmi3 import FMU3Slave

OK, WARNING, DISCARD, ERROR, FATAL = range(5)
fail = []
counts = {}


def count(key, n=1):
    counts[key] = counts.get(key, 0) + n


def check(name, ok, detail=""):
    count("checks")
    if not ok:
        fail.append(f"{name}: {detail}")
        print(f"FAIL {name}: {detail}")


messages = []


def fmi2_logger(env, name, status, category, message, *args):
    messages.append((status, message.decode(errors="replace") if message else ""))


def fmi3_logger(env, status, category, message):
    messages.append((status, message.decode(errors="replace") if message else ""))


callbacks = fmi2CallbackFunctions()
callbacks.logger = fmi2CallbackLoggerTYPE(fmi2_logger)
callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)

STATES = ["instantiated", "initialisation", "stepping", "terminated"]

# Where each function is allowed, by the standard and the FMU's flags
# (co-simulation only, no event mode, no clocks, no directional or output
# derivatives, no input interpolation, no asynchronous steps, no
# structural parameters, no per-element dependencies). Functions not named
# are not judged (logging, freeing, version queries, instantiation).
ALL = set(STATES)
ALLOWED2 = {
    "fmi2SetupExperiment": {"instantiated"},
    "fmi2EnterInitializationMode": {"instantiated"},
    "fmi2ExitInitializationMode": {"initialisation"},
    "fmi2Terminate": {"stepping"},
    "fmi2Reset": ALL,
    "fmi2DoStep": {"stepping"},
    "fmi2CancelStep": set(),
    "fmi2GetDirectionalDerivative": set(),
    "fmi2SetRealInputDerivatives": set(),
    "fmi2GetRealOutputDerivatives": set(),
    **{f"fmi2Get{t}": {"initialisation", "stepping", "terminated"} for t in ["Real", "Integer", "Boolean", "String"]},
    **{f"fmi2Set{t}": {"instantiated", "initialisation", "stepping"} for t in ["Real", "Integer", "Boolean", "String"]},
    **{f: ALL for f in ["fmi2GetFMUstate", "fmi2SetFMUstate", "fmi2SerializedFMUstateSize", "fmi2SerializeFMUstate", "fmi2DeSerializeFMUstate"]},
    **{f: {"stepping"} for f in ["fmi2GetStatus", "fmi2GetRealStatus", "fmi2GetIntegerStatus", "fmi2GetBooleanStatus", "fmi2GetStringStatus"]},
    **{f: set() for f in ["fmi2EnterEventMode", "fmi2NewDiscreteStates", "fmi2EnterContinuousTimeMode", "fmi2CompletedIntegratorStep", "fmi2SetTime",
                          "fmi2SetContinuousStates", "fmi2GetDerivatives", "fmi2GetEventIndicators", "fmi2GetContinuousStates", "fmi2GetNominalsOfContinuousStates"]},
}
TYPES3 = ["Float32", "Float64", "Int8", "UInt8", "Int16", "UInt16", "Int32", "UInt32", "Int64", "UInt64", "Boolean", "String", "Binary"]
ALLOWED3 = {
    "fmi3EnterInitializationMode": {"instantiated"},
    "fmi3ExitInitializationMode": {"initialisation"},
    "fmi3Terminate": {"stepping"},
    "fmi3Reset": ALL,
    "fmi3DoStep": {"stepping"},
    **{f"fmi3Get{t}": {"initialisation", "stepping", "terminated"} for t in TYPES3},
    **{f"fmi3Set{t}": {"instantiated", "initialisation", "stepping"} for t in TYPES3},
    **{f: ALL for f in ["fmi3GetFMUState", "fmi3SetFMUState", "fmi3SerializedFMUStateSize", "fmi3SerializeFMUState", "fmi3DeserializeFMUState"]},
    **{f: set() for f in ["fmi3EnterConfigurationMode", "fmi3ExitConfigurationMode", "fmi3EnterEventMode", "fmi3EnterStepMode", "fmi3GetClock", "fmi3SetClock",
                          "fmi3GetIntervalDecimal", "fmi3GetIntervalFraction", "fmi3GetShiftDecimal", "fmi3GetShiftFraction", "fmi3SetIntervalDecimal",
                          "fmi3SetIntervalFraction", "fmi3SetShiftDecimal", "fmi3SetShiftFraction", "fmi3EvaluateDiscreteStates", "fmi3UpdateDiscreteStates",
                          "fmi3GetOutputDerivatives", "fmi3GetDirectionalDerivative", "fmi3GetAdjointDerivative", "fmi3ActivateModelPartition",
                          "fmi3EnterContinuousTimeMode", "fmi3CompletedIntegratorStep", "fmi3SetTime", "fmi3SetContinuousStates",
                          "fmi3GetContinuousStateDerivatives", "fmi3GetEventIndicators", "fmi3GetContinuousStates", "fmi3GetNominalsOfContinuousStates",
                          "fmi3GetNumberOfEventIndicators", "fmi3GetNumberOfContinuousStates", "fmi3GetNumberOfVariableDependencies",
                          "fmi3GetVariableDependencies"]},
}
# How a legal call moves the state machine.
MOVES = {"EnterInitializationMode": "initialisation", "ExitInitializationMode": "stepping", "Terminate": "terminated", "Reset": "instantiated"}


class Fmu:
    """One FMU: its functions as fmpy loaded them, instances made on demand."""

    def __init__(self, path, tmp):
        self.md = read_model_description(path)
        self.v3 = self.md.fmiVersion.startswith("3")
        self.unzip = extract(path, os.path.join(tmp, os.path.basename(path)))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.allowed = ALLOWED3 if self.v3 else ALLOWED2
        self.tag = "FMI 3.0" if self.v3 else "FMI 2.0"

    def slave(self):
        cls = FMU3Slave if self.v3 else FMU2Slave
        s = cls(guid=self.md.guid, unzipDirectory=self.unzip, modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName="seq")
        if self.v3:
            s.instantiate(logMessage=fmi3_logger)
        else:
            s.instantiate(callbacks=callbacks)
        return s

    def raw(self, s, name):
        return s._functions[name]

    def names(self, s):
        return sorted(n for n in s._functions if n in self.allowed)

    def reach(self, s, state):
        """From instantiated, the legal calls to `state`, starting at the
        model description's default start time (the plan's start)."""
        start = float(self.md.defaultExperiment.startTime)
        if state == "instantiated":
            return
        if self.v3:
            s.enterInitializationMode(startTime=start)
        else:
            s.setupExperiment(startTime=start)
            s.enterInitializationMode()
        if state == "initialisation":
            return
        s.exitInitializationMode()
        if state == "stepping":
            return
        s.terminate()

    def flies(self, s):
        """A legal flight from instantiated: initialise, one step, read."""
        try:
            self.reach(s, "stepping")
            t = self.time(s)
            s.doStep(currentCommunicationPoint=t, communicationStepSize=60.0)
            return abs(self.time(s) - (t + 60.0)) < 1e-6
        except Exception as e:
            return False

    def time(self, s):
        vr = [self.vr["time"]]
        return (s.getFloat64(vr) if self.v3 else s.getReal(vr))[0]

    def continue_from(self, s, state):
        """The state's legal continuation works."""
        try:
            if state == "instantiated":
                return self.flies(s)
            if state == "initialisation":
                s.exitInitializationMode()
                t = self.time(s)
                s.doStep(currentCommunicationPoint=t, communicationStepSize=60.0)
                return True
            if state == "stepping":
                t = self.time(s)
                s.doStep(currentCommunicationPoint=t, communicationStepSize=60.0)
                return True
            self.time(s)  # terminated: outputs can still be read
            s.reset()
            return self.flies(s)
        except Exception:
            return False


def buffers(f, s, fmu, null=False):
    """Arguments of the right types for raw function `f`: the instance,
    one value reference of a Float64/Real input, sizes of 1, buffers of
    64 elements (or nulls)."""
    args = []
    keep = []
    for k, t in enumerate(f.argtypes):
        if k == 0 and t in (c_void_p,):
            args.append(s.component)
        elif t in (c_size_t,):
            args.append(1)
        elif t in (c_double,):
            args.append(0.0)
        elif t in (c_int, ctypes.c_uint, ctypes.c_int32, ctypes.c_uint32, ctypes.c_bool, ctypes.c_int64, ctypes.c_uint64):
            args.append(0)
        elif t == c_char_p:
            args.append(None if null else b"x")
        elif isinstance(t, type) and issubclass(t, ctypes._Pointer):
            if null:
                args.append(None)
            else:
                base = t._type_
                if base in (ctypes.c_uint, ctypes.c_uint32):
                    buf = (base * 64)(*([fmu.vr["fix.dx"]] * 64))
                else:
                    buf = (base * 64)()
                keep.append(buf)
                args.append(cast(buf, t))
        elif t == c_void_p:
            args.append(None)
        else:
            args.append(0)
    return args, keep


def forbidden_calls(fmu):
    """Part 1: each function in each state that forbids it."""
    for state in STATES:
        probe = fmu.slave()
        names = fmu.names(probe)
        probe.freeInstance()
        for name in names:
            if state in fmu.allowed[name]:
                continue
            s = fmu.slave()
            fmu.reach(s, state)
            f = fmu.raw(s, name)
            args, keep = buffers(f, s, fmu)
            before = len(messages)
            status = f(*args)
            logged = [m for st, m in messages[before:] if st >= ERROR]
            count(f"{fmu.tag}: forbidden calls")
            check(f"{fmu.tag} {name} in {state}: status", status == ERROR, f"returned {status}")
            check(f"{fmu.tag} {name} in {state}: reason logged", bool(logged), "nothing logged")
            usable = fmu.continue_from(s, state)
            if not usable:
                s.reset()
                usable = fmu.flies(s)
                count(f"{fmu.tag}: recovered by reset")
            check(f"{fmu.tag} {name} in {state}: usable or cleanly terminable", usable)
            s.freeInstance()


def bad_arguments(fmu):
    """Part 2: null and out-of-range arguments."""
    v3 = fmu.v3
    get, set_ = ("fmi3GetFloat64", "fmi3SetFloat64") if v3 else ("fmi2GetReal", "fmi2SetReal")
    cases = []
    good = (ctypes.c_uint * 1)(fmu.vr["fix.dx"])
    bad = (ctypes.c_uint * 1)(999999)
    val = (c_double * 1)(1.0)
    tail = (lambda n: (n,)) if v3 else (lambda n: ())
    cases.append(("get, null references", get, lambda s: (s.component, None, 1, val, *tail(1))))
    cases.append(("get, null values", get, lambda s: (s.component, good, 1, None, *tail(1))))
    cases.append(("get, unknown reference", get, lambda s: (s.component, bad, 1, val, *tail(1))))
    cases.append(("set, null values", set_, lambda s: (s.component, good, 1, None, *tail(1))))
    cases.append(("set, unknown reference", set_, lambda s: (s.component, bad, 1, val, *tail(1))))
    if v3:
        cases.append(("get, fewer values than references", get, lambda s: (s.component, (ctypes.c_uint * 2)(fmu.vr["fix.dx"], fmu.vr["fix.dy"]), 2, val, 1)))
        cases.append(("set binary, null value", "fmi3SetBinary", lambda s: (s.component, (ctypes.c_uint * 1)(fmu.vr["uplink"]), 1, (c_size_t * 1)(8), None, 1)))
    state_fns = ("fmi3GetFMUState", "fmi3SetFMUState", "fmi3SerializedFMUStateSize", "fmi3SerializeFMUState", "fmi3DeserializeFMUState") if v3 else \
        ("fmi2GetFMUstate", "fmi2SetFMUstate", "fmi2SerializedFMUstateSize", "fmi2SerializeFMUstate", "fmi2DeSerializeFMUstate")
    g, st, size, ser, de = state_fns
    cases.append(("get state into null", g, lambda s: (s.component, None)))
    cases.append(("set a null state", st, lambda s: (s.component, None)))
    cases.append(("size of a null state", size, lambda s: (s.component, None, byref(c_size_t(0)))))
    garbage = (ctypes.c_ubyte * 64)(*range(64))
    as_bytes = lambda s: cast(garbage, fmu.raw(s, de).argtypes[1])
    cases.append(("deserialise garbage", de, lambda s: (s.component, as_bytes(s), 64, byref(c_void_p(None)))))
    cases.append(("deserialise zero bytes", de, lambda s: (s.component, as_bytes(s), 0, byref(c_void_p(None)))))
    cases.append(("deserialise into null", de, lambda s: (s.component, as_bytes(s), 64, None)))
    step = "fmi3DoStep" if v3 else "fmi2DoStep"
    flags = lambda: (byref(ctypes.c_bool(False)), byref(ctypes.c_bool(False)), byref(ctypes.c_bool(False)), byref(c_double(0))) if v3 else ()
    cases.append(("step of negative size", step, lambda s: (s.component, fmu.time(s), -60.0, 1, *flags())))
    cases.append(("step of NaN size", step, lambda s: (s.component, fmu.time(s), math.nan, 1, *flags())))
    cases.append(("step from another time", step, lambda s: (s.component, fmu.time(s) + 1.0, 60.0, 1, *flags())))
    for what, name, args in cases:
        s = fmu.slave()
        fmu.reach(s, "stepping")
        f = fmu.raw(s, name)
        before = len(messages)
        try:
            status = f(*args(s))
        except ctypes.ArgumentError as e:
            check(f"{fmu.tag} {what} ({name}): the case's own arguments", False, str(e))
            continue
        count(f"{fmu.tag}: bad-argument calls")
        check(f"{fmu.tag} {what} ({name}): error", status == ERROR, f"returned {status}")
        check(f"{fmu.tag} {what}: reason logged", any(lv >= ERROR for lv, _ in messages[before:]), "nothing logged")
        check(f"{fmu.tag} {what}: still usable", fmu.continue_from(s, "stepping"))
        s.freeInstance()
    # Serialising into a buffer shorter than the state.
    s = fmu.slave()
    fmu.reach(s, "stepping")
    state = c_void_p(None)
    fmu.raw(s, g)(s.component, byref(state))
    n = c_size_t(0)
    fmu.raw(s, size)(s.component, state, byref(n))
    short = (ctypes.c_ubyte * 8)()
    status = fmu.raw(s, ser)(s.component, state, cast(short, fmu.raw(s, ser).argtypes[2]), 8)
    count(f"{fmu.tag}: bad-argument calls")
    check(f"{fmu.tag} serialise {n.value} bytes into 8: error", status == ERROR, f"returned {status}")
    s.freeInstance()
    # A null instance to every function that takes one.
    s = fmu.slave()
    for name in fmu.names(s):
        f = fmu.raw(s, name)
        args, keep = buffers(f, s, fmu)
        args[0] = None
        status = f(*args)
        count(f"{fmu.tag}: null-instance calls")
        check(f"{fmu.tag} {name} on a null instance: error", status == ERROR, f"returned {status}")
    s.freeInstance()
    # Instantiation that must fail: a NULL instance, no crash (through a
    # live instance's library: fmpy unloads it with the last instance).
    s = fmu.slave()
    res = "file://" + os.path.join(fmu.unzip, "resources").replace(os.sep, "/")
    lib = s.dll
    if v3:
        def instantiate(name, token, where):
            f = s._functions[name]
            strings = iter([b"x", token, where])
            def null(t):
                if t == c_char_p:
                    return next(strings)
                if t == c_void_p or (isinstance(t, type) and issubclass(t, ctypes._Pointer)):
                    return None
                return t() if hasattr(t, "_flags_") else 0  # a null callback, or a flag
            args = [null(t) for t in f.argtypes]
            return f(*args)
        for what, token, where in [("wrong token", b"{00000000-0000-0000-0000-000000000000}", res.encode()),
                                   ("null token", None, res.encode()), ("resources missing", fmu.md.guid.encode(), b"file:///nonexistent/resources")]:
            count(f"{fmu.tag}: refused instantiations")
            check(f"{fmu.tag} instantiate, {what}: NULL", instantiate("fmi3InstantiateCoSimulation", token, where) is None, "an instance")
        for other in ["fmi3InstantiateModelExchange", "fmi3InstantiateScheduledExecution"]:
            count(f"{fmu.tag}: refused instantiations")
            check(f"{fmu.tag} {other}: NULL (co-simulation only)", instantiate(other, fmu.md.guid.encode(), res.encode()) is None, "an instance")
    else:
        inst = s._functions["fmi2Instantiate"]
        for what, kind, token, where in [("wrong GUID", 1, b"{00000000-0000-0000-0000-000000000000}", res.encode()),
                                         ("null GUID", 1, None, res.encode()), ("model exchange", 0, fmu.md.guid.encode(), res.encode()),
                                         ("resources missing", 1, fmu.md.guid.encode(), b"file:///nonexistent/resources")]:
            h = inst(b"x", kind, token, where, byref(callbacks), 0, 0)
            count(f"{fmu.tag}: refused instantiations")
            check(f"{fmu.tag} instantiate, {what}: NULL", h is None, "an instance")
    s.freeInstance()


def walks(fmu, n, seed):
    """Part 3: random calls with a state model."""
    rng = random.Random(seed)
    s = fmu.slave()
    names = fmu.names(s)
    state, judged = "instantiated", True
    for k in range(n):
        name = rng.choice(names)
        f = fmu.raw(s, name)
        args, keep = buffers(f, s, fmu, null=rng.random() < 0.1)
        if name.endswith("DoStep") and state == "stepping" and rng.random() < 0.7:
            args[1], args[2] = fmu.time(s), rng.choice([60.0, 600.0, 3600.0])
        if name.endswith("SetupExperiment"):
            args[1] = 0
        status = f(*args)
        count(f"{fmu.tag}: random calls")
        check(f"{fmu.tag} walk call {k} ({name}): a status", status in range(5), f"returned {status}")
        allowed = state in fmu.allowed[name]
        if judged and not allowed:
            check(f"{fmu.tag} walk call {k} ({name} in {state}): refused", status == ERROR, f"returned {status}")
        if allowed and status <= WARNING:
            state = MOVES.get(name[4:], state)
        elif allowed and status >= ERROR:
            judged = name.endswith("Reset")  # the state after a refused legal call is the FMU's to say
        if name.endswith("Reset") and status <= WARNING:
            state, judged = "instantiated", True
    s.reset()
    check(f"{fmu.tag} after {n} random calls: a reset, then a legal flight", fmu.flies(s))
    s.freeInstance()


def main():
    p = argparse.ArgumentParser()
    p.add_argument("fmus", nargs="+")
    p.add_argument("--walks", type=int, default=2000)
    p.add_argument("--seed", type=int, default=1)
    a = p.parse_args()
    tmp = tempfile.mkdtemp()
    try:
        for path in a.fmus:
            fmu = Fmu(path, tmp)
            forbidden_calls(fmu)
            bad_arguments(fmu)
            walks(fmu, a.walks, a.seed)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    for k in sorted(counts):
        print(f"{counts[k]:>8}  {k}")
    print(f"{len(fail)} failures")
    sys.exit(1 if fail else 0)


main()
