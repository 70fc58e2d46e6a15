"""FMU state of the FMUs (fmi2GetFMUstate / SetFMUstate / FreeFMUstate / SerializeFMUstate /
DeSerializeFMUstate) and fmi2Reset, driven through fmpy's FMU2Slave function table:

- a rollback and re-step of the closed loop (case1) is bit-identical to the first pass, also
  when the snapshot is restored twice, into other instances, or through serialized bytes;
- a state serialized in this process restores in another process, which continues bit for bit
  as this one does;
- truncated (every prefix), corrupted (every single bit flipped), padded, foreign (the other
  FMU's, random, empty) and forged bytes (a correct checksum around impossible contents) get
  fmi2Error and a log line, never a crash, and neither the instance nor a reused FMU state
  changes;
- after fmi2Discard (the plant driven past its range, stepFailed) fmi2SetFMUstate back to a
  saved state lets stepping continue exactly as if the excursion never happened;
- after fmi2Reset, from any state, the next run of both FMUs is bit-identical to fresh
  instances', whatever parameters, tolerance and times the previous run used.

The harness (Library, Instance) is the one of tests/fmi2_harness.py.

Build first: ./build_fmu.sh.  Run: .venv/bin/python -m pytest tests/test_fmu_state.py -q
"""

from __future__ import annotations

import ctypes
import json
import pathlib
import subprocess
import sys
import textwrap
import zlib

import numpy as np
import pytest
from fmpy.fmi2 import (
    fmi2Discard,
    fmi2Error,
    fmi2FMUstate,
    fmi2OK,
    fmi2Real,
    fmi2ValueReference,
    fmi2Warning,
)

from fmi2_harness import (  # noqa: F401  (fixtures are used by name)
    BIG_FORCE,
    Instance,
    Library,
    controller_lib,
    drive,
    lib,
    make,
    plant_lib,
    refused,
)

ROOT = pathlib.Path(__file__).resolve().parent.parent
CASES = {name: json.loads((ROOT / "cases" / f"{name}.json").read_text()) for name in ("case1", "case2")}
CASE1 = CASES["case1"]
H = CASE1["step_size"]
assert CASES["case2"]["step_size"] == H

# =============================================================================================
# The closed loop, as cosim/master.py couples it, with snapshots in between
# =============================================================================================


class Loop:
    """Plant and controller coupled at every communication point t_k = k h: plant x, v ->
    controller x, v; controller F -> plant F; then both step from t_k. `run` records every
    output of both FMUs at every point it passes."""

    def __init__(self, plant: Instance, controller: Instance, h: float = H):
        self.p, self.c, self.h = plant, controller, h
        self.p_out = plant.lib.outputs
        self.c_out = controller.lib.outputs
        vrs = lambda inst, names: (fmi2ValueReference * len(names))(*[inst.vr(n) for n in names])  # noqa: E731
        self._p_out = vrs(plant, self.p_out)
        self._c_out = vrs(controller, self.c_out)
        self._c_in = vrs(controller, ["x", "v"])
        self._p_in = vrs(plant, ["F"])
        self._pbuf = (fmi2Real * len(self.p_out))()
        self._cbuf = (fmi2Real * len(self.c_out))()
        self._xv = (fmi2Real * 2)()
        self._f = (fmi2Real * 1)()
        self.x_i = self.p_out.index("x")
        self.v_i = self.p_out.index("v")
        self.f_i = self.c_out.index("F")

    @property
    def columns(self) -> list[str]:
        return [f"plant.{n}" for n in self.p_out] + [f"controller.{n}" for n in self.c_out]

    def initialize(self, case: dict = CASE1, tolerance=None, start=0.0, stop=None) -> None:
        for inst, params in ((self.p, case["plant"]), (self.c, dict(case["controller"]))):
            assert inst.setup(tolerance, start, stop) == fmi2OK
            for name, value in params.items():
                assert inst.set(name, value) == fmi2OK, (name, value, inst.log[-1:])
        if "T_s" not in case["controller"]:
            assert self.c.set("T_s", self.h) == fmi2OK
        for inst in (self.p, self.c):
            assert inst.call("fmi2EnterInitializationMode") == fmi2OK
        self.exchange()
        for inst in (self.p, self.c):
            assert inst.call("fmi2ExitInitializationMode") == fmi2OK, inst.log[-1:]

    def exchange(self) -> np.ndarray:
        """Plant outputs -> controller -> plant F at the current point; returns all outputs."""
        p, c = self.p, self.c
        assert p.call("fmi2GetReal", self._p_out, len(self.p_out), self._pbuf) == fmi2OK
        self._xv[0], self._xv[1] = self._pbuf[self.x_i], self._pbuf[self.v_i]
        assert c.call("fmi2SetReal", self._c_in, 2, self._xv) == fmi2OK
        assert c.call("fmi2GetReal", self._c_out, len(self.c_out), self._cbuf) == fmi2OK
        self._f[0] = self._cbuf[self.f_i]
        assert p.call("fmi2SetReal", self._p_in, 1, self._f) == fmi2OK
        return np.array(self._pbuf[:] + self._cbuf[:], dtype=float)

    def run(self, k0: int, n: int) -> np.ndarray:
        """Steps k0 .. k0 + n - 1; rows: the outputs at t_k0 .. t_(k0+n)."""
        rows = np.empty((n + 1, len(self.p_out) + len(self.c_out)))
        for j, k in enumerate(range(k0, k0 + n)):
            rows[j] = self.exchange()
            t = k * self.h
            for inst in (self.p, self.c):
                status = inst.step(t, self.h)
                assert status in (fmi2OK, fmi2Warning), (inst.name, k, status, inst.log[-2:])
        rows[n] = self.exchange()
        return rows

    def save(self) -> tuple[fmi2FMUstate, fmi2FMUstate]:
        return self.p.get_state(), self.c.get_state()

    def restore(self, states) -> None:
        for inst, s in zip((self.p, self.c), states):
            assert inst.set_state(s) == fmi2OK, inst.log[-1:]


def bits(a: np.ndarray) -> np.ndarray:
    """The IEEE 754 bit patterns: equality of these is equality bit for bit (NaN, -0.0)."""
    return np.ascontiguousarray(a, dtype=np.float64).view(np.uint64)


def assert_bit_identical(a: np.ndarray, b: np.ndarray, columns=None) -> None:
    assert a.shape == b.shape
    differ = bits(a) != bits(b)
    if differ.any():
        row, col = np.argwhere(differ)[0]
        name = columns[col] if columns else col
        raise AssertionError(
            f"{differ.sum()} values differ; first at row {row}, {name}: {a[row, col]!r} vs {b[row, col]!r}"
        )


@pytest.fixture
def loop(plant_lib, controller_lib, make):
    """A factory of coupled pairs of fresh instances."""

    def factory(tag: str = "") -> Loop:
        return Loop(make(plant_lib, f"plant{tag}"), make(controller_lib, f"controller{tag}"))

    return factory


K, M = 250, 400  # snapshot 5 us into case1's first rise; re-step 8 us, into the first dwell


# =============================================================================================
# 1. Rollback and re-step: bit-identical
# =============================================================================================


@pytest.mark.parametrize(
    "case, k", [("case1", 0), ("case1", K), ("case2", 1400)],
    ids=["case1-at-start", "case1-in-rise", "case2-late"],
)
def test_rollback_and_restep_of_the_closed_loop_is_bit_identical(loop, case, k):
    spec = CASES[case]
    a = loop("a")
    a.initialize(spec)
    a.run(0, k)
    states = a.save()
    first = a.run(k, M)
    # the loop is doing something: the shuttle moves and the controller works against it
    cols = a.columns
    assert np.ptp(first[:, cols.index("plant.x")]) > 5e-6
    assert np.ptp(first[:, cols.index("controller.F")]) > 1e-5
    a.restore(states)
    second = a.run(k, M)
    assert_bit_identical(first, second, cols)
    # the same snapshot again (an FMU state is not used up by restoring it)
    a.restore(states)
    assert_bit_identical(first, a.run(k, M), cols)
    # an uninterrupted twin that never took a snapshot agrees too
    b = loop("b")
    b.initialize(spec)
    b.run(0, k)
    assert_bit_identical(first, b.run(k, M), cols)
    # restored into other, freshly instantiated instances (no set-up, no initialization)
    c = loop("c")
    c.restore(states)
    assert_bit_identical(first, c.run(k, M), cols)
    for inst, s in zip((a.p, a.c), states):
        assert inst.free_state(s) == fmi2OK
        assert not s.value  # fmi2FreeFMUstate sets *FMUstate = NULL


def test_get_fmu_state_reuses_the_given_state_and_serialized_round_trips(loop):
    a = loop()
    a.initialize()
    a.run(0, 50)
    states = a.save()
    handles = [s.value for s in states]
    a.run(50, 100)
    # fmi2GetFMUstate with *FMUstate non-NULL overwrites that state in place
    for inst, s, handle in zip((a.p, a.c), states, handles):
        inst.get_state(into=s)
        assert s.value == handle
    blobs = [inst.serialize(s) for inst, s in zip((a.p, a.c), states)]
    first = a.run(150, 200)
    # deserialize into new FMU states, restore, re-run
    restored = []
    for inst, blob in zip((a.p, a.c), blobs):
        status, s = inst.deserialize(blob)
        assert status == fmi2OK, inst.log[-1:]
        assert inst.serialize(s) == blob
        restored.append(s)
    a.restore(restored)
    assert [inst.snapshot_bytes() for inst in (a.p, a.c)] == blobs
    assert_bit_identical(first, a.run(150, 200), a.columns)
    # deserializing into an existing FMU state replaces its contents
    for inst, s, blob in zip((a.p, a.c), states, blobs):
        inst.get_state(into=s)  # now the state at t_350
        assert inst.serialize(s) != blob
        status, same = inst.deserialize(blob, into=s)
        assert status == fmi2OK and same.value == s.value
        assert inst.serialize(s) == blob
    for inst, mine in zip((a.p, a.c), zip(states, restored)):
        for s in mine:
            assert inst.free_state(s) == fmi2OK


def test_states_saved_in_every_life_cycle_state_restore_that_state(lib, make):
    inst = make(lib)
    saved = {"instantiated": inst.get_state()}
    assert inst.setup() == fmi2OK and inst.call("fmi2EnterInitializationMode") == fmi2OK
    saved["initializationMode"] = inst.get_state()
    assert inst.call("fmi2ExitInitializationMode") == fmi2OK
    drive(inst, 3)
    saved["stepComplete"] = inst.get_state()
    assert inst.call("fmi2Terminate") == fmi2OK
    saved["terminated"] = inst.get_state()
    for state, s in saved.items():
        assert inst.set_state(s) == fmi2OK
        assert inst.state() == state
    # from initialization mode the saved instance goes on as a fresh one does
    assert inst.set_state(saved["initializationMode"]) == fmi2OK
    assert inst.call("fmi2ExitInitializationMode") == fmi2OK
    drive(inst, 3)
    twin = make(lib, "twin")
    twin.initialize()
    drive(twin, 3)
    assert inst.snapshot_bytes() == twin.snapshot_bytes()
    for s in saved.values():
        assert inst.free_state(s) == fmi2OK


# =============================================================================================
# 2. Serialized in one process, restored in another
# =============================================================================================

CHILD = textwrap.dedent(
    """
    import os
    import sys
    import numpy as np
    from fmpy import extract
    tests, out, k, m, plant_fmu, controller_fmu, plant_state, controller_state = sys.argv[1:9]
    sys.path[:0] = [tests]
    from fmi2_harness import Instance, Library
    from test_fmu_state import Loop
    # its own extraction: another copy of each shared library, loaded at another address
    unpack = lambda fmu, d: extract(fmu, os.path.abspath(d))
    plant = Instance(Library(plant_fmu, unpack(plant_fmu, "plant_B")), "plant-B")
    controller = Instance(
        Library(controller_fmu, unpack(controller_fmu, "controller_B")), "controller-B"
    )
    loop = Loop(plant, controller)
    states = []
    for inst, path in ((plant, plant_state), (controller, controller_state)):
        status, s = inst.deserialize(open(path, "rb").read())
        assert status == 0, inst.log
        states.append(s)
    loop.restore(states)  # straight from instantiated: no set-up, no initialization
    np.save(out, loop.run(int(k), int(m)))
    for inst, s in zip((plant, controller), states):
        assert inst.free_state(s) == 0
        inst.free()
    print("continued", int(m), "steps")
    """
)


def test_a_state_serialized_here_continues_bit_for_bit_in_another_process(
    loop, plant_fmu, controller_fmu, tmp_path
):
    a = loop()
    a.initialize()
    a.run(0, K)
    paths = []
    for inst, name in ((a.p, "plant.state"), (a.c, "controller.state")):
        s = inst.get_state()
        path = tmp_path / name
        path.write_bytes(inst.serialize(s))
        assert inst.free_state(s) == fmi2OK
        paths.append(str(path))
    here = a.run(K, M)
    out = tmp_path / "there.npy"
    child = subprocess.run(
        [sys.executable, "-c", CHILD, str(ROOT / "tests"), str(out), str(K), str(M),
         plant_fmu, controller_fmu, *paths],
        capture_output=True, text=True, timeout=120, cwd=tmp_path,
    )
    assert child.returncode == 0, child.stderr[-3000:]
    assert f"continued {M} steps" in child.stdout
    assert_bit_identical(here, np.load(out), a.columns)


# =============================================================================================
# 3. Truncated, corrupted, foreign and forged bytes
# =============================================================================================


class Frame:
    """The framing of fmi2/slave/src/snapshot.rs: magic (8 bytes), a postcard header (format
    version, model identifier, GUID), the postcard payload, and the CRC-32 of everything before
    it (u32, LE)."""

    def __init__(self, data: bytes):
        assert zlib.crc32(data[:-4]) == int.from_bytes(data[-4:], "little")
        i = 8 + 1  # magic, version (a one-byte varint)
        for _ in range(2):  # model identifier, GUID: varint length (< 128 here) + text
            i += 1 + data[i]
        self.header = data[:i]
        self.payload = bytearray(data[i:-4])

    def at(self, anchor: bytes | None, delta: int) -> int:
        """Offset in the payload: `delta` after the first occurrence of `anchor` (a value the
        state holds once), or from the start."""
        if anchor is None:
            return delta
        pos = self.payload.find(anchor)
        assert pos >= 0 and self.payload.find(anchor, pos + 1) < 0, "anchor must occur once"
        return pos + delta

    def forge(self, offset: int, raw: bytes) -> bytes:
        """The bytes with payload[offset:offset+len(raw)] replaced and a correct checksum."""
        p = bytearray(self.payload)
        p[offset : offset + len(raw)] = raw
        body = self.header + bytes(p)
        return body + zlib.crc32(body).to_bytes(4, "little")


def f64(x: float) -> bytes:
    return np.float64(x).tobytes()


# Where a field sits (the postcard encoding of the Frame in fmi2/slave/src/instance.rs and of
# the models' snapshots): the instance's life cycle (a varint) @0, time @1, time since the
# start @9, stopTime option @17,
# then the model, found by values it holds once. In the mechanism, h (3e-6) is followed by
# n_series, n_parallel and stiffness_model (one-byte varints; the enum as its variant index);
# in the plant, sigma_ult (9.3e8) by F, x, v, tolerance, start time, the two flags and the
# integrator step.
AT_M, AT_E, AT_R, AT_H, AT_SIGMA_ULT = f64(4.025e-12), f64(1.4e11), f64(4e-5), f64(3e-6), f64(9.3e8)
FORGED_LAYER = [
    ("life-cycle state fatal", None, 0, b"\x06"),
    ("life-cycle state unknown", None, 0, b"\x63"),
    ("time NaN", None, 1, f64(np.nan)),
    ("time inf", None, 1, f64(np.inf)),
    ("time since the start NaN", None, 9, f64(np.nan)),
    ("time since the start negative", None, 9, f64(-1e-6)),
    ("stop-time flag 2", None, 17, b"\x02"),
]
FORGED_COMMON = FORGED_LAYER + [
    ("m = -1", AT_M, 0, f64(-1.0)),
    ("m = NaN", AT_M, 0, f64(np.nan)),
    ("E = 0", AT_E, 0, f64(0.0)),
    ("r = l", AT_R, 0, f64(1.6e-4)),
    ("n_series = 0", AT_H, 8, b"\x00"),
    ("stiffness_model = 9", AT_H, 10, b"\x09"),
]
FORGED_PLANT = [
    ("sigma_ult = 0", AT_SIGMA_ULT, 0, f64(0.0)),
    ("x beyond the range", AT_SIGMA_ULT, 16, f64(1e-3)),
    ("v NaN", AT_SIGMA_ULT, 24, f64(np.nan)),
    ("tolerance 2", AT_SIGMA_ULT, 32, f64(2.0)),
    ("start time NaN", AT_SIGMA_ULT, 40, f64(np.nan)),
    ("overstressed flag 7", AT_SIGMA_ULT, 48, b"\x07"),
    ("integrator step -1", AT_SIGMA_ULT, 51, f64(-1.0)),
]
# In the actuator: R_coil, L_coil (1e-5), K_f (0.01), V_max, amplifier_bandwidth (1e6), i0, drive
# and command_delay (their variant indices), the inputs V_cmd, F_cmd, v, the current i, the
# initialized flag, the latched commands (None here), the inputs-set flag, the two velocities of
# the points before (each Some, a time and a v) and the time.
AT_L_COIL, AT_K_F, AT_BANDWIDTH = f64(1e-5), f64(0.01), f64(1e6)
FORGED_ACTUATOR = FORGED_LAYER + [
    ("R_coil = 0", AT_L_COIL, -8, f64(0.0)),
    ("L_coil = -1", AT_L_COIL, 0, f64(-1.0)),
    ("K_f = NaN", AT_K_F, 0, f64(np.nan)),
    ("V_max = 0", AT_K_F, 8, f64(0.0)),
    ("amplifier_bandwidth = inf", AT_BANDWIDTH, 0, f64(np.inf)),
    ("drive = 5", AT_BANDWIDTH, 16, b"\x05"),
    ("command_delay = 7", AT_BANDWIDTH, 17, b"\x07"),
    ("F_cmd NaN", AT_BANDWIDTH, 26, f64(np.nan)),
    ("current i inf", AT_BANDWIDTH, 42, f64(np.inf)),
    ("initialized flag 2", AT_BANDWIDTH, 50, b"\x02"),
    ("inputs-set flag 3", AT_BANDWIDTH, 52, b"\x03"),
    ("a past velocity NaN", AT_BANDWIDTH, 62, f64(np.nan)),
    ("time -1", AT_BANDWIDTH, 87, f64(-1.0)),
]


def stepping_instance(lib: Library, make, name: str = "victim") -> Instance:
    inst = make(lib, name)
    inst.initialize()
    drive(inst, 20)
    return inst


@pytest.fixture(params=["plant", "controller", "actuator"])
def pair(request, plant_lib, controller_lib, actuator_lib):
    """(library under test, another library)."""
    return {"plant": (plant_lib, controller_lib), "controller": (controller_lib, plant_lib),
            "actuator": (actuator_lib, plant_lib)}[request.param]


def test_truncated_and_corrupted_bytes_are_refused_and_change_nothing(pair, make):
    lib, _ = pair
    inst = stepping_instance(lib, make)
    good = inst.snapshot_bytes()
    existing = inst.get_state()  # an FMU state that refused bytes must not change either
    n_calls = 0
    n = inst.mark()
    for length in range(len(good)):
        status, s = inst.deserialize(good[:length], into=existing if length % 7 == 0 else None)
        assert status == fmi2Error, f"a state truncated to {length} bytes was accepted"
        assert length % 7 == 0 or not s.value
        n_calls += 1
    for i in range(len(good)):
        for bit in range(8):
            bad = bytearray(good)
            bad[i] ^= 1 << bit
            status, s = inst.deserialize(bytes(bad), into=existing if bit == 0 else None)
            assert status == fmi2Error, f"byte {i} bit {bit} flipped was accepted"
            n_calls += 1
    for extra in (b"\0", b"\0" * 8, good):
        status, _ = inst.deserialize(good + extra)
        assert status == fmi2Error
        n_calls += 1
    errors = inst.lines(n, fmi2Error)
    assert len(errors) == n_calls, "every refusal has its log line"
    assert all(l.message.startswith("fmi2DeSerializeFMUstate: ") for l in errors)
    assert any("truncated" in l.message or "too short" in l.message for l in errors)
    assert any("checksum" in l.message for l in errors)
    # nothing changed: the reused state, the instance, and its future
    assert inst.serialize(existing) == good
    assert inst.state() == "stepComplete"
    assert inst.snapshot_bytes() == good
    twin = stepping_instance(lib, make, "twin")
    drive(inst, 10, k0=20)
    drive(twin, 10, k0=20)
    assert inst.snapshot_bytes() == twin.snapshot_bytes()
    np.testing.assert_array_equal(inst.outputs(), twin.outputs())


def test_foreign_random_and_empty_bytes_are_refused(pair, make):
    lib, other = pair
    inst = stepping_instance(lib, make)
    good = inst.snapshot_bytes()
    stranger = stepping_instance(other, make, "stranger")
    foreign = stranger.snapshot_bytes()
    n = inst.mark()
    status, _ = inst.deserialize(foreign)
    message = refused(inst, status, n, "fmi2DeSerializeFMUstate", "GUID")
    assert other.md.guid in message
    rng = np.random.default_rng(20240611)
    blobs = [b"", b"\0", bytes(len(good)), b"CFMUSTv\0" + bytes(40)]
    blobs += [rng.bytes(int(size)) for size in (1, 17, 64, len(good), len(good) + 1, 4096)]
    for blob in blobs:
        n = inst.mark()
        status, s = inst.deserialize(blob)
        refused(inst, status, n, "fmi2DeSerializeFMUstate")
        assert not s.value
    # another FMU's state object handed to fmi2SetFMUstate / Serialize...
    s_other = stranger.get_state()
    for function, args in (
        ("fmi2SetFMUstate", (s_other,)),
        ("fmi2SerializedFMUstateSize", (s_other, ctypes.byref(ctypes.c_size_t()))),
        ("fmi2SetFMUstate", (None,)),
    ):
        n = inst.mark()
        refused(inst, inst.call(function, *args), n, function)
    n = inst.mark()
    refused(inst, inst.free_state(s_other), n, "fmi2FreeFMUstate")  # not the plant's to free
    assert s_other.value
    assert stranger.free_state(s_other) == fmi2OK
    assert inst.state() == "stepComplete"
    assert inst.snapshot_bytes() == good
    drive(inst, 3, k0=20)


def test_bad_arguments_to_the_fmu_state_functions_are_refused(pair, make):
    lib, _ = pair
    inst = stepping_instance(lib, make)
    good = inst.snapshot_bytes()
    s = inst.get_state()
    size = len(good)
    buf = ctypes.create_string_buffer(size)
    for function, args, fragment in (
        ("fmi2SerializeFMUstate", (s, buf, size - 1), "size"),
        ("fmi2SerializeFMUstate", (s, None, size), "NULL"),
        ("fmi2SerializeFMUstate", (None, buf, size), "FMUstate"),
        ("fmi2SerializedFMUstateSize", (s, None), "size"),
        ("fmi2DeSerializeFMUstate", (ctypes.create_string_buffer(good, size), size, None), "NULL"),
        ("fmi2DeSerializeFMUstate", (None, size, ctypes.byref(fmi2FMUstate())), "NULL"),
        ("fmi2GetFMUstate", (None,), "NULL"),
        ("fmi2FreeFMUstate", (None,), "NULL"),
    ):
        n = inst.mark()
        refused(inst, inst.call(function, *args), n, function, fragment)
    # a larger buffer than needed is fine
    big = ctypes.create_string_buffer(size + 16)
    assert inst.call("fmi2SerializeFMUstate", s, big, size + 16) == fmi2OK
    assert big.raw[:size] == good
    assert inst.free_state(s) == fmi2OK
    assert inst.snapshot_bytes() == good


@pytest.mark.parametrize(
    "what, anchor, delta, raw",
    [("plant: " + w, a, o, r) for w, a, o, r in FORGED_COMMON + FORGED_PLANT]
    + [("controller: " + w, a, o, r) for w, a, o, r in FORGED_COMMON]
    + [("actuator: " + w, a, o, r) for w, a, o, r in FORGED_ACTUATOR],
    ids=lambda v: v if isinstance(v, str) else None,
)
def test_forged_bytes_with_a_correct_checksum_are_refused(
    plant_lib, controller_lib, actuator_lib, make, what, anchor, delta, raw
):
    lib = {"plant": plant_lib, "controller": controller_lib,
           "actuator": actuator_lib}[what.split(":")[0]]
    inst = stepping_instance(lib, make)
    good = inst.snapshot_bytes()
    frame = Frame(good)
    offset = frame.at(anchor, delta)
    # the layout assumption holds: rewriting a field with its own value gives the same bytes
    assert frame.forge(offset, frame.payload[offset : offset + len(raw)]) == good
    forged = frame.forge(offset, raw)
    assert forged != good
    n = inst.mark()
    status, s = inst.deserialize(forged)
    refused(inst, status, n, "fmi2DeSerializeFMUstate")
    assert not s.value
    assert inst.snapshot_bytes() == good
    assert inst.state() == "stepComplete"


# =============================================================================================
# 4. Rollback after fmi2Discard
# =============================================================================================


def test_rollback_after_a_discard_continues_as_if_it_never_happened(plant_lib, make):
    h = 1e-7
    plant = make(plant_lib)
    plant.initialize()
    assert plant.categories("logStatusDiscard") == fmi2OK
    drive(plant, 30, h=h)  # 50 uN held
    saved = plant.get_state()
    assert plant.set("F", BIG_FORCE) == fmi2OK
    k = 30
    while True:
        status = plant.step(k * h, h)
        if status == fmi2Discard:
            break
        assert status in (fmi2OK, fmi2Warning) and k < 200
        k += 1
    assert plant.state() == "stepFailed"
    assert k * h < plant.last_successful_time() < (k + 1) * h
    assert plant.lines(status=fmi2Discard)
    failed = plant.get_state()  # a state can be taken in stepFailed too
    failed_outputs = plant.outputs()
    assert plant.step(plant.last_successful_time(), h) == fmi2Error
    # back to the saved state: stepping continues from t = 30 h
    assert plant.set_state(saved) == fmi2OK
    assert plant.state() == "stepComplete"
    drive(plant, 40, k0=30, h=h)
    twin = make(plant_lib, "twin")
    twin.initialize()
    drive(twin, 70, h=h)
    assert plant.snapshot_bytes() == twin.snapshot_bytes()
    np.testing.assert_array_equal(plant.outputs(), twin.outputs())
    # and the failed state, restored, is stepFailed again with the same outputs
    assert plant.set_state(failed) == fmi2OK
    assert plant.state() == "stepFailed"
    np.testing.assert_array_equal(plant.outputs(), failed_outputs)
    assert plant.set_state(saved) == fmi2OK
    drive(plant, 2, k0=30, h=h)
    for s in (saved, failed):
        assert plant.free_state(s) == fmi2OK


@pytest.mark.parametrize("which, name, value, message", [
    ("controller", "x", 1e-3, "beyond the controller's stiffness model"),
    ("actuator", "F_cmd", 1e308, "F_cmd = 1e308"),
])
def test_a_refused_step_changes_nothing(request, make, which, name, value, message):
    """The controller's only failure, a measurement outside its model's range, and the
    actuator's, a command whose coil equation overflows: fmi2DoStep refuses it (fmi2Error) and
    changes nothing: the instance stays in stepComplete, bit for bit as before, and continues once
    the master sends a sensible input. A saved state also brings it back."""
    inst = make(request.getfixturevalue(f"{which}_lib"))
    inst.initialize()
    drive(inst, 10)
    saved = inst.get_state()
    good = inst.snapshot_bytes()
    assert inst.set(name, value) == fmi2OK
    assert inst.step(10 * 2e-8, 2e-8) == fmi2Error
    assert any(message in line.message for line in inst.lines())
    assert inst.state() == "stepComplete"
    assert inst.set_state(saved) == fmi2OK
    assert inst.snapshot_bytes() == good
    drive(inst, 5, k0=10)
    assert inst.free_state(saved) == fmi2OK


# =============================================================================================
# 5. fmi2Reset
# =============================================================================================

CHANGED = {
    "plant": {"c": 3e-7, "stiffness_model": 3, "x0": 1e-6, "v0": -0.5, "sigma_ult": 5e8,
              "E": 1.5e11, "n_parallel": 6},
    "actuator": {"R_coil": 12.0, "L_coil": 3e-6, "K_f": 0.02, "V_max": 4.0,
                 "amplifier_bandwidth": 2e5, "i0": 0.01, "drive": 2},
    "controller": {"c": 3e-7, "stiffness_model": 3, "E": 1.5e11, "n_parallel": 6,
                   "Kp": 2e11, "Kd": 9e5, "Ki": 1e10, "F_min": -5e-4, "F_max": 5e-4,
                   "profile": "rise 5us to 60deg poly345; dwell 5us", "reference": 1,
                   "sampled_data_compensation": False, "T_s": 1e-8},
}
N = 300


@pytest.mark.parametrize(
    "reset_from", ["initializationMode", "stepComplete", "terminated", "failed"]
)
def test_after_reset_the_next_run_is_bit_identical_to_fresh_instances(loop, reset_from):
    fresh = loop("fresh")
    fresh.initialize()
    reference = fresh.run(0, N)

    a = loop("reset")
    changed = {"plant": CHANGED["plant"], "controller": CHANGED["controller"]}
    if reset_from == "initializationMode":
        for inst, params in ((a.p, changed["plant"]), (a.c, changed["controller"])):
            assert inst.setup(1e-6, 1e-6, 1e-4) == fmi2OK
            for name, value in params.items():
                assert inst.set(name, value) == fmi2OK, name
            assert inst.call("fmi2EnterInitializationMode") == fmi2OK
    else:
        a.initialize(changed, tolerance=1e-6, start=1e-6, stop=1e-4)
        for k in range(100):
            a.exchange()
            t = 1e-6 + k * H
            for inst in (a.p, a.c):
                assert inst.step(t, H) in (fmi2OK, fmi2Warning)
        if reset_from == "terminated":
            assert a.p.call("fmi2Terminate") == fmi2OK and a.c.call("fmi2Terminate") == fmi2OK
        if reset_from == "failed":  # the plant beyond its range, the controller refusing x
            t = 1e-6 + 100 * H
            assert a.p.set("F", BIG_FORCE) == fmi2OK
            while a.p.step(t, 1e-7) != fmi2Discard:
                t += 1e-7
                assert t < 1e-4
            assert a.c.set("x", 1e-3) == fmi2OK
            assert a.c.step(1e-6 + 100 * H, H) == fmi2Error
            assert (a.p.state(), a.c.state()) == ("stepFailed", "stepComplete")
    for inst in (a.p, a.c):
        assert inst.call("fmi2Reset") == fmi2OK
        assert inst.state() == "instantiated"
    # every parameter is back at its start value
    for inst in (a.p, a.c):
        assert inst.setup() == fmi2OK and inst.call("fmi2EnterInitializationMode") == fmi2OK
        for name in inst.lib.names("parameter"):
            assert inst.value(name) == inst.lib.start(name), (inst.name, name)
        assert inst.call("fmi2Reset") == fmi2OK
    a.initialize()
    assert_bit_identical(reference, a.run(0, N), a.columns)
    # and the reset instances' states equal the fresh ones' byte for byte
    assert a.p.snapshot_bytes() == fresh.p.snapshot_bytes()
    assert a.c.snapshot_bytes() == fresh.c.snapshot_bytes()


@pytest.mark.parametrize("reset_from", ["initializationMode", "stepComplete", "terminated"])
def test_after_reset_an_fmu_alone_runs_as_a_fresh_instance(lib, make, reset_from):
    """Each FMU alone: the run after fmi2Reset, from a run with other parameters, tolerance and
    times, is bit-identical to a fresh instance's (the closed loop above covers the plant and
    the controller together; this covers the actuator as well)."""
    fresh = make(lib, "fresh")
    fresh.initialize()
    drive(fresh, 50)
    a = make(lib, "reset")
    assert a.setup(1e-6, 1e-6, 1e-4) == fmi2OK
    for name, value in CHANGED[{"CompliantMechanism": "plant", "ElectromagneticActuator": "actuator",
                                "FeedbackLinearizingController": "controller"}[lib.identifier]].items():
        assert a.set(name, value) == fmi2OK, name
    assert a.call("fmi2EnterInitializationMode") == fmi2OK
    if reset_from != "initializationMode":
        assert a.call("fmi2ExitInitializationMode") == fmi2OK
        drive(a, 30, k0=50)
        if reset_from == "terminated":
            assert a.call("fmi2Terminate") == fmi2OK
    assert a.call("fmi2Reset") == fmi2OK and a.state() == "instantiated"
    a.initialize()
    drive(a, 50)
    assert a.snapshot_bytes() == fresh.snapshot_bytes()
    np.testing.assert_array_equal(a.outputs(), fresh.outputs())


# =============================================================================================
# The force's derivatives (issue 11): part of both FMUs' states
# =============================================================================================


def test_a_ramped_loop_rolls_back_bit_for_bit_with_the_derivatives_in_the_states(plant_fmu, controller_fmu):
    """hold = second_order at 1 µs in FMI 2.0's order, the derivatives passed: the plant's input
    derivatives and the controller's error-integral half step and model-error estimate are in
    the FMU states, so a serialized snapshot taken after the inputs and derivatives were set
    re-runs the next steps bit for bit, in the same instances and in fresh ones."""
    from cosim.master import Slave

    def pair(tag):
        p, c = Slave(plant_fmu, f"p{tag}", []), Slave(controller_fmu, f"c{tag}", [])
        c.set("hold", "second_order")
        c.set("T_s", 1e-6)
        return p, c

    def exchange(p, c, v):
        x, xv = p.fmu.getReal([v["px"], v["pv"]])
        F, dF, ddF = c.fmu.getReal([v["F"], v["dF"], v["ddF"]])
        assert c.fmu.getRealOutputDerivatives([v["F"], v["F"]], [1, 2]) == [dF, ddF]
        c.fmu.setReal([v["cx"], v["cv"]], [x, xv])
        p.fmu.setReal([v["pF"]], [F])
        p.fmu.setRealInputDerivatives([v["pF"], v["pF"]], [1, 2], [dF, ddF])
        return [x, xv, F, dF, ddF]

    def steps(p, c, v, k0, n):
        rows = []
        for k in range(k0, k0 + n):
            p.fmu.doStep(k * 1e-6, 1e-6)
            c.fmu.doStep(k * 1e-6, 1e-6)
            rows.append(exchange(p, c, v))
        return np.array(rows)

    p, c = pair("a")
    pv = {n: x.valueReference for n, x in p.variables.items()}
    cv = {n: x.valueReference for n, x in c.variables.items()}
    v = {"px": pv["x"], "pv": pv["v"], "pF": pv["F"], "cx": cv["x"], "cv": cv["v"],
         "F": cv["F"], "dF": cv["dF"], "ddF": cv["ddF"]}
    for s in (p, c):
        s.fmu.setupExperiment(startTime=0.0)
        s.fmu.enterInitializationMode()
    c.fmu.setReal([v["cx"], v["cv"]], p.fmu.getReal([v["px"], v["pv"]]))
    p.fmu.setReal([v["pF"]], c.fmu.getReal([v["F"]]))
    for s in (p, c):
        s.fmu.exitInitializationMode()
    exchange(p, c, v)
    steps(p, c, v, 0, 12)  # into case1's first rise: the force ramps and bends
    blobs = [s.fmu.serializeFMUstate(s.fmu.getFMUstate()) for s in (p, c)]
    first = steps(p, c, v, 12, 10)
    assert np.ptp(first[:, 3]) > 0 and np.abs(first[:, 4]).max() > 0
    for s, blob in zip((p, c), blobs):
        s.fmu.setFMUstate(s.fmu.deSerializeFMUstate(blob))
    assert_bit_identical(first, steps(p, c, v, 12, 10))
    q, d = pair("b")
    for s, blob in zip((q, d), blobs):
        s.fmu.setFMUstate(s.fmu.deSerializeFMUstate(blob))
    assert_bit_identical(first, steps(q, d, v, 12, 10))
    for s in (p, c, q, d):
        s.free()
