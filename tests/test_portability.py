"""The FMU binaries load on every Linux since glibc 2.17 and export the FMI 2.0 functions alone;
the packaging step merges several platforms' builds into one valid FMU and refuses a merge of FMUs
whose model descriptions differ.

- every .so in dist/*.fmu: no GLIBC symbol version newer than 2.17, NEEDED only the C runtime
  libraries every Linux has, no RPATH/RUNPATH, and a dynamic symbol table that defines exactly
  the functions of fmus/linker/fmi2_functions.txt for the interfaces the XML declares;
- the list itself is the one an independent master resolves (fmpy's FMI 2.0 CS class);
- the export control files for Windows (.def) and macOS (exported-symbols list), which cannot be
  linked here, say the same;
- the Rust suites load target/release/lib<crate>.so: the same link as the shipped binary;
- scripts/fmu_package.py merge: fed fake win64 and darwin64 builds, an FMU that fmpy validates,
  lists all three platforms for, and simulates on linux64 exactly as the unmerged one; refused,
  with a message naming the difference, for a model description that differs by one byte, for two
  different binaries of one platform, and for a folder that is no FMI 2.0 platform.

Build first: ./build_fmu.sh.  Run: .venv/bin/python -m pytest tests/test_portability.py -q
Needs readelf and strip (binutils; scripts/setup.sh installs it).
"""

import os
import pathlib
import re
import shutil
import subprocess
import sys
import zipfile

import numpy as np
import pytest
from fmpy import simulate_fmu, supported_platforms
from fmpy.validation import validate_fmu

ROOT = pathlib.Path(__file__).resolve().parent.parent
DIST = ROOT / "dist"
sys.path.insert(0, str(ROOT / "scripts"))

import build_fmu  # noqa: E402
import fmi2_exports  # noqa: E402
import fmu_package  # noqa: E402

MODELS = build_fmu.MODELS  # modelIdentifier -> crate, as the build knows them
GLIBC_FLOOR = (2, 17)
# The C runtime every glibc system has (the loader, libc, libm, libgcc_s, and the parts of libc
# that glibc before 2.34 kept in their own libraries).
ALLOWED_NEEDED = {
    "libc.so.6",
    "libm.so.6",
    "libgcc_s.so.1",
    "libpthread.so.0",
    "libdl.so.2",
    "librt.so.1",
    "ld-linux-x86-64.so.2",
}
PACKAGE = [sys.executable, str(ROOT / "scripts" / "fmu_package.py")]


def readelf(*args: str) -> str:
    if shutil.which("readelf") is None:
        pytest.fail("readelf not found: install binutils (scripts/setup.sh does)")
    return subprocess.run(["readelf", "-W", *args], check=True, capture_output=True, text=True).stdout


def _shipped_binaries() -> list[tuple[str, str, bytes, bytes]]:
    """(fmu name, member name, binary, modelDescription.xml) for each .so in dist/*.fmu."""
    for model in MODELS:
        if not (DIST / f"{model}.fmu").exists():
            pytest.exit(f"dist/{model}.fmu is missing: run ./build_fmu.sh first", returncode=2)
    found = []
    for fmu in sorted(DIST.glob("*.fmu")):
        with zipfile.ZipFile(fmu) as z:
            xml = z.read("modelDescription.xml")
            for name in z.namelist():
                if name.endswith(".so"):
                    found.append((fmu.name, name, z.read(name), xml))
    return found


SHIPPED = _shipped_binaries()


@pytest.fixture(scope="module", params=SHIPPED, ids=[f"{f}:{n}" for f, n, _, _ in SHIPPED])
def binary(request, tmp_path_factory):
    fmu, name, data, xml = request.param
    folder = tmp_path_factory.mktemp("so")
    path = folder / pathlib.Path(name).name
    path.write_bytes(data)
    (folder / "modelDescription.xml").write_bytes(xml)
    return path


def _version(text: str) -> tuple[int, ...]:
    return tuple(int(p) for p in text.split("."))


def test_dist_holds_a_linux64_binary_of_each_model():
    names = {(f, n) for f, n, _, _ in SHIPPED}
    for model in MODELS:
        assert (f"{model}.fmu", f"binaries/linux64/{model}.so") in names


def test_no_glibc_symbol_version_newer_than_2_17(binary):
    # The version needs section lists every version the loader must find; the dynamic symbols
    # say which function asked for it.
    needs = set(re.findall(r"Name: GLIBC_([0-9.]+)", readelf("--version-info", str(binary))))
    assert needs, "no GLIBC version needs at all: not a dynamically linked glibc binary?"
    too_new = sorted(v for v in needs if _version(v) > GLIBC_FLOOR)
    symbols = [
        m.group(0)
        for m in re.finditer(r"\S+@GLIBC_([0-9.]+)", readelf("--dyn-syms", str(binary)))
        if _version(m.group(1)) > GLIBC_FLOOR
    ]
    assert not too_new, f"{binary.name} needs GLIBC {', '.join(too_new)} (floor 2.17): {symbols}"


def test_needs_only_the_c_runtime_and_no_search_path(binary):
    dynamic = readelf("--dynamic", str(binary))
    needed = set(re.findall(r"\(NEEDED\)\s+Shared library: \[([^\]]+)\]", dynamic))
    assert needed, "no NEEDED entry: not a dynamically linked binary?"
    assert needed <= ALLOWED_NEEDED, f"{binary.name} needs {sorted(needed - ALLOWED_NEEDED)}"
    assert "(RPATH)" not in dynamic and "(RUNPATH)" not in dynamic, dynamic


def _defined_dynamic_symbols(path: pathlib.Path) -> list[str]:
    """The symbols the binary offers other objects: defined, global or weak, not hidden."""
    names = []
    for line in readelf("--dyn-syms", str(path)).splitlines():
        fields = line.split()
        # Num: Value Size Type Bind Vis Ndx Name
        if len(fields) < 8 or not fields[0].endswith(":") or not fields[0][:-1].isdigit():
            continue
        kind, bind, vis, ndx, name = fields[3], fields[4], fields[5], fields[6], fields[7]
        if ndx == "UND" or bind not in ("GLOBAL", "WEAK", "UNIQUE") or kind in ("SECTION", "FILE"):
            continue
        if vis in ("HIDDEN", "INTERNAL"):
            continue
        names.append(name.split("@")[0])
    return names


def test_exports_exactly_the_fmi2_functions_the_xml_promises(binary):
    promised = fmi2_exports.functions(fmi2_exports.interfaces(binary.parent / "modelDescription.xml"))
    exported = _defined_dynamic_symbols(binary)
    extra = sorted(set(exported) - set(promised))
    missing = sorted(set(promised) - set(exported))
    assert not extra and not missing, f"{binary.name}: exports {extra} beyond the list, lacks {missing}"
    assert len(exported) == len(set(exported)) == len(promised)


@pytest.mark.parametrize("model", MODELS)
def test_each_xml_promises_the_interfaces_its_model_offers(model):
    """The plant and the actuator are Co-Simulation and Model Exchange, the controller
    Co-Simulation alone."""
    xml = ROOT / "modelDescription" / f"{model}.xml"
    offered = {"CompliantMechanism": ["co-simulation", "model-exchange"],
               "FeedbackLinearizingController": ["co-simulation"],
               "ElectromagneticActuator": ["co-simulation", "model-exchange"]}[model]
    assert fmi2_exports.interfaces(xml) == offered


def test_the_function_list_is_the_one_fmpy_resolves_for_co_simulation():
    import fmpy.fmi2

    fmpy_names = {n for cls in (fmpy.fmi2._FMU2, fmpy.fmi2.FMU2Slave) for n in vars(cls) if n.startswith("fmi2")}
    listed = fmi2_exports.functions(["co-simulation"])
    assert len(listed) == 34 and set(listed) == fmpy_names, set(listed) ^ fmpy_names


@pytest.mark.parametrize("fmt", fmi2_exports.FORMATS)
def test_every_export_control_file_names_the_list_alone(fmt):
    names = fmi2_exports.functions()
    text = fmi2_exports.render(fmt, names)
    if fmt == "version-script":
        globals_, _, locals_ = text.partition("local:")
        assert re.findall(r"^\s+(\w+);$", globals_, re.M) == names
        assert locals_.split() == ["*;", "};"]
    elif fmt == "def":
        lines = text.splitlines()
        assert lines[0] == "EXPORTS" and [ln.strip() for ln in lines[1:]] == names
    else:  # Mach-O names carry the C underscore
        assert text.splitlines() == [f"_{n}" for n in names]


@pytest.mark.parametrize("model", MODELS)
def test_the_rust_suites_load_the_binary_the_fmu_ships(model, tmp_path):
    # Where tests/common/mod.rs looks: $FMU_LIB_DIR, else the target dir's release folder.
    target = pathlib.Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target"))
    folder = pathlib.Path(os.environ.get("FMU_LIB_DIR", target / "release"))
    lib = folder / f"lib{MODELS[model]}.so"
    assert lib.is_file(), f"{lib} is missing: ./build_fmu.sh leaves it there for cargo test"
    stripped = tmp_path / lib.name
    subprocess.run(["strip", "--strip-debug", "-o", str(stripped), str(lib)], check=True)
    with zipfile.ZipFile(DIST / f"{model}.fmu") as z:
        shipped = z.read(f"binaries/linux64/{model}.so")
    assert stripped.read_bytes() == shipped, f"{lib} is not the build in dist/{model}.fmu: rerun ./build_fmu.sh"


# ---- merging several platforms' FMUs ----


def _fake_platform_fmu(tmp_path, model, xml: bytes, platform: str, payload: bytes) -> pathlib.Path:
    """An FMU as another machine's build would give it: the XML and one (fake) binary."""
    folder = tmp_path / platform
    folder.mkdir()
    (folder / "modelDescription.xml").write_bytes(xml)
    binary = folder / f"{model}{fmu_package.PLATFORMS[platform]}"
    binary.write_bytes(payload)
    return fmu_package.pack(folder / "modelDescription.xml", {platform: binary}, folder / f"{model}.fmu")


def _merge(*args) -> subprocess.CompletedProcess:
    return subprocess.run([*PACKAGE, "merge", *map(str, args)], capture_output=True, text=True)


def _xml(fmu) -> bytes:
    with zipfile.ZipFile(fmu) as z:
        return z.read("modelDescription.xml")


def _plant_run(fmu):
    force = np.array([(0.0, 116.61e-6), (2e-6, 116.61e-6)], dtype=[("time", float), ("F", float)])
    return simulate_fmu(str(fmu), stop_time=2e-6, output_interval=2e-8, input=force, start_values={"c": 2e-5})


def test_merge_of_three_platforms_validates_and_still_simulates_on_linux64(plant_fmu, tmp_path):
    model = "CompliantMechanism"
    xml = _xml(plant_fmu)
    win = _fake_platform_fmu(tmp_path, model, xml, "win64", b"MZ not really a DLL")
    mac = _fake_platform_fmu(tmp_path, model, xml, "darwin64", b"\xcf\xfa\xed\xfe not really a dylib")
    merged = tmp_path / f"{model}.fmu"
    done = _merge("-o", merged, plant_fmu, win, mac)
    assert done.returncode == 0, done.stderr
    assert "darwin64, linux64, win64" in done.stdout

    assert validate_fmu(str(merged)) == []
    assert sorted(supported_platforms(str(merged))) == ["darwin64", "linux64", "win64"]
    with zipfile.ZipFile(merged) as z, zipfile.ZipFile(plant_fmu) as original:
        assert z.namelist()[0] == "modelDescription.xml"
        assert z.read("modelDescription.xml") == xml
        assert z.read(f"binaries/linux64/{model}.so") == original.read(f"binaries/linux64/{model}.so")
        assert z.read(f"binaries/win64/{model}.dll") == b"MZ not really a DLL"
    a, b = _plant_run(plant_fmu), _plant_run(merged)
    assert len(a) == 101 and all(np.array_equal(a[n], b[n]) for n in a.dtype.names)
    assert a["x"][-1] > 0


def test_merge_output_is_reproducible_and_independent_of_input_order(plant_fmu, tmp_path):
    xml = _xml(plant_fmu)
    win = _fake_platform_fmu(tmp_path, "CompliantMechanism", xml, "win64", b"MZ")
    one, two = tmp_path / "one.fmu", tmp_path / "two.fmu"
    assert _merge("-o", one, plant_fmu, win).returncode == 0
    assert _merge("-o", two, win, plant_fmu).returncode == 0
    assert one.read_bytes() == two.read_bytes()


def test_merge_takes_the_documentation_of_the_first_input_that_has_one(plant_fmu, tmp_path):
    """Each platform's build documents its own run (a plot, reference results that may differ in
    libm's last bits): the merge takes documentation/ whole from the first input that has one."""
    win = _fake_platform_fmu(tmp_path, "CompliantMechanism", _xml(plant_fmu), "win64", b"MZ")
    fmu_package.document(win, {"index.html": b"<p>the win64 build</p>", "other.png": b"\x89PNG"})
    with zipfile.ZipFile(plant_fmu) as z:
        linux_docs = {n: z.read(n) for n in z.namelist() if n.startswith("documentation/")}
    assert "documentation/index.html" in linux_docs
    for first, second, docs in ((plant_fmu, win, linux_docs),
                                (win, plant_fmu, {"documentation/index.html": b"<p>the win64 build</p>",
                                                  "documentation/other.png": b"\x89PNG"})):
        merged = tmp_path / "merged.fmu"
        done = _merge("-o", merged, first, second)
        assert done.returncode == 0, done.stderr
        with zipfile.ZipFile(merged) as z:
            assert {n: z.read(n) for n in z.namelist() if n.startswith("documentation/")} == docs
        assert sorted(supported_platforms(str(merged))) == ["linux64", "win64"]


def test_merge_into_one_of_its_inputs(plant_fmu, tmp_path):
    own = tmp_path / "CompliantMechanism.fmu"
    shutil.copy(plant_fmu, own)
    win = _fake_platform_fmu(tmp_path, "CompliantMechanism", _xml(plant_fmu), "win64", b"MZ")
    assert _merge("-o", own, own, win).returncode == 0
    assert sorted(supported_platforms(str(own))) == ["linux64", "win64"]


@pytest.mark.parametrize(
    "edit, where",
    [
        (lambda x: x.replace(b'version="0.1.0"', b'version="0.1.1"', 1), "line "),
        (lambda x: x + b"\n", "lines"),  # one byte more: still not byte-identical
    ],
    ids=["changed attribute", "trailing newline"],
)
def test_merge_refuses_model_descriptions_that_differ(plant_fmu, tmp_path, edit, where):
    xml = _xml(plant_fmu)
    other = edit(xml)
    assert other != xml
    win = _fake_platform_fmu(tmp_path, "CompliantMechanism", other, "win64", b"MZ")
    merged = tmp_path / "merged.fmu"
    done = _merge("-o", merged, plant_fmu, win)
    assert done.returncode == 1
    assert "refusing to merge" in done.stderr and "modelDescription.xml differs" in done.stderr, done.stderr
    assert str(win) in done.stderr and where in done.stderr, done.stderr
    assert not merged.exists()
    with pytest.raises(fmu_package.PackagingError, match="byte-identical model description"):
        fmu_package.merge([pathlib.Path(plant_fmu), win], merged)


def test_merge_refuses_two_different_binaries_for_one_platform(plant_fmu, tmp_path):
    xml = _xml(plant_fmu)
    other = tmp_path / "other"
    other.mkdir()
    rebuilt = _fake_platform_fmu(other, "CompliantMechanism", xml, "linux64", b"\x7fELF another build")
    done = _merge("-o", tmp_path / "merged.fmu", plant_fmu, rebuilt)
    assert done.returncode == 1
    assert "binaries/linux64/CompliantMechanism.so" in done.stderr and "different contents" in done.stderr


def test_merge_refuses_a_folder_that_is_no_fmi2_platform(plant_fmu, tmp_path):
    bad = tmp_path / "bad.fmu"
    with zipfile.ZipFile(bad, "w") as z:
        z.writestr("modelDescription.xml", _xml(plant_fmu))
        z.writestr("binaries/windows64/CompliantMechanism.dll", b"MZ")
    done = _merge("-o", tmp_path / "merged.fmu", plant_fmu, bad)
    assert done.returncode == 1 and "'windows64' is not an FMI 2.0 platform folder" in done.stderr


def test_pack_names_the_binary_after_the_model_identifier(tmp_path):
    lib = tmp_path / "libcompliant_mechanism.so"
    lib.write_bytes(b"\x7fELF")
    out = tmp_path / "x.fmu"
    done = subprocess.run(
        [*PACKAGE, "pack", "--model-description", str(ROOT / "modelDescription" / "CompliantMechanism.xml"),
         "--binary", f"linux64={lib}", "-o", str(out)],
        capture_output=True, text=True,
    )
    assert done.returncode == 0, done.stderr
    with zipfile.ZipFile(out) as z:
        assert z.namelist() == ["modelDescription.xml", "binaries/linux64/CompliantMechanism.so"]
    wrong = subprocess.run(
        [*PACKAGE, "pack", "--model-description", str(ROOT / "modelDescription" / "CompliantMechanism.xml"),
         "--binary", f"win64={lib}", "-o", str(tmp_path / "y.fmu")],
        capture_output=True, text=True,
    )
    assert wrong.returncode == 1 and "is not a .dll file" in wrong.stderr
