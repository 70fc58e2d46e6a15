"""Writes FMU archives, on any platform with Python 3: no shell, no zip tool.

  pack   a modelDescription.xml and one binary per platform -> <modelIdentifier>.fmu
  merge  FMUs of one model built on several machines (linux64, win64, darwin64 ...) -> one FMU
         with all their binaries; refused unless every modelDescription.xml is byte-identical;
         documentation/ is the first input's that has one (each build's plot and reference
         results may differ in libm's last bits)

Usage:
  python scripts/fmu_package.py pack --model-description modelDescription/M.xml \\
      --binary linux64=target/release/libm.so [--binary win64=...] -o dist/M.fmu
  python scripts/fmu_package.py merge -o dist/M.fmu linux/M.fmu windows/M.fmu macos/M.fmu

`document` (a function, used by scripts/build_reference.py) replaces an FMU's documentation/
folder: FMI 2.0 section 2.3 gives it to documentation, with index.html as its entry point.

The archive: modelDescription.xml at the root, binaries/<platform>/<modelIdentifier>.<ext>
(FMI 2.0 section 2.3: .so on linux32/linux64, .dll on win32/win64, .dylib on darwin32/darwin64),
entries in a fixed order with a fixed timestamp, so the same inputs give the same bytes.
"""

from __future__ import annotations

import argparse
import os
import pathlib
import sys
import tempfile
import xml.etree.ElementTree as ET
import zipfile

MODEL_DESCRIPTION = "modelDescription.xml"
DOCUMENTATION = "documentation/"
# The platform folders FMI 2.0 defines and the extension of a binary in each.
PLATFORMS = {
    "linux32": ".so",
    "linux64": ".so",
    "win32": ".dll",
    "win64": ".dll",
    "darwin32": ".dylib",
    "darwin64": ".dylib",
}
_TIMESTAMP = (1980, 1, 1, 0, 0, 0)  # the earliest a zip can store: reproducible archives


class PackagingError(Exception):
    """A request that would give an invalid or inconsistent FMU; the message says why."""


def model_identifiers(model_description: bytes, origin: str) -> list[str]:
    """The modelIdentifier of each interface the XML declares (CoSimulation, ModelExchange)."""
    try:
        root = ET.fromstring(model_description)
    except ET.ParseError as e:
        raise PackagingError(f"{origin}: {MODEL_DESCRIPTION} is not well-formed XML: {e}") from None
    ids = [
        element.get("modelIdentifier")
        for element in (root.find("CoSimulation"), root.find("ModelExchange"))
        if element is not None
    ]
    if not ids or any(not i for i in ids):
        raise PackagingError(f"{origin}: {MODEL_DESCRIPTION} declares no interface with a modelIdentifier")
    return sorted(set(ids))


def _platform_binaries(entries: dict[str, bytes]) -> dict[str, list[str]]:
    found: dict[str, list[str]] = {}
    for name in entries:
        parts = name.split("/")
        if len(parts) >= 3 and parts[0] == "binaries" and parts[2]:
            found.setdefault(parts[1], []).append(name)
    return found


def _check_complete(entries: dict[str, bytes], origin: str) -> None:
    """Every platform folder holds <modelIdentifier><ext> for each interface's identifier."""
    identifiers = model_identifiers(entries[MODEL_DESCRIPTION], origin)
    platforms = _platform_binaries(entries)
    if not platforms:
        raise PackagingError(f"{origin}: no binaries/<platform>/ folder")
    for platform, names in sorted(platforms.items()):
        if platform not in PLATFORMS:
            raise PackagingError(
                f"{origin}: binaries/{platform}/: '{platform}' is not an FMI 2.0 platform folder "
                f"({', '.join(PLATFORMS)})"
            )
        for identifier in identifiers:
            expected = f"binaries/{platform}/{identifier}{PLATFORMS[platform]}"
            if expected not in entries:
                raise PackagingError(f"{origin}: {expected} is missing (binaries/{platform}/ holds {', '.join(sorted(names))})")


def _write(entries: dict[str, bytes], out: pathlib.Path) -> None:
    """The archive, written next to `out` and moved over it only once complete."""
    order = [MODEL_DESCRIPTION] + sorted(n for n in entries if n != MODEL_DESCRIPTION)
    out.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{out.name}.", dir=out.parent)
    try:
        with os.fdopen(fd, "wb") as f, zipfile.ZipFile(f, "w", zipfile.ZIP_DEFLATED) as z:
            for name in order:
                info = zipfile.ZipInfo(name, date_time=_TIMESTAMP)
                info.compress_type = zipfile.ZIP_DEFLATED
                executable = name.startswith("binaries/")
                info.external_attr = (0o100755 if executable else 0o100644) << 16
                z.writestr(info, entries[name])
        os.replace(tmp, out)
    except BaseException:
        os.unlink(tmp)
        raise


def pack(model_description: pathlib.Path, binaries: dict[str, pathlib.Path], out: pathlib.Path) -> pathlib.Path:
    """An FMU of the model description and one binary per platform, named after the model."""
    xml = model_description.read_bytes()
    identifiers = model_identifiers(xml, str(model_description))
    if len(identifiers) != 1:
        raise PackagingError(
            f"{model_description}: the interfaces name different modelIdentifiers "
            f"({', '.join(identifiers)}); pack takes one binary per platform"
        )
    identifier = identifiers[0]
    if not binaries:
        raise PackagingError("pack: no --binary PLATFORM=FILE given")
    entries = {MODEL_DESCRIPTION: xml}
    for platform, path in sorted(binaries.items()):
        if platform not in PLATFORMS:
            raise PackagingError(f"pack: '{platform}' is not an FMI 2.0 platform ({', '.join(PLATFORMS)})")
        if path.suffix != PLATFORMS[platform]:
            raise PackagingError(f"pack: {path} is not a {PLATFORMS[platform]} file, as {platform} needs")
        entries[f"binaries/{platform}/{identifier}{PLATFORMS[platform]}"] = path.read_bytes()
    _check_complete(entries, str(out))
    _write(entries, out)
    return out


def document(fmu: pathlib.Path, files: dict[str, bytes]) -> pathlib.Path:
    """Makes `files` (file name -> bytes) the FMU's documentation/ folder, in place: whatever
    documentation/ held is dropped, every other entry is kept as it was."""
    for name in files:
        if not name or "/" in name or "\\" in name or name in (".", ".."):
            raise PackagingError(f"document: {name!r} is not a plain file name")
    if "index.html" not in files:
        raise PackagingError("document: documentation/ needs index.html, its entry point (FMI 2.0 section 2.3)")
    entries = {n: b for n, b in read_fmu(fmu).items() if not n.startswith(DOCUMENTATION)}
    entries.update({f"{DOCUMENTATION}{name}": data for name, data in files.items()})
    _check_complete(entries, str(fmu))
    _write(entries, fmu)
    return fmu


def read_fmu(path: pathlib.Path) -> dict[str, bytes]:
    """The files of an FMU archive (folders dropped), checked to have a model description."""
    try:
        with zipfile.ZipFile(path) as z:
            entries = {i.filename: z.read(i) for i in z.infolist() if not i.is_dir()}
    except (OSError, zipfile.BadZipFile) as e:
        raise PackagingError(f"{path}: not a readable FMU (zip) archive: {e}") from None
    if MODEL_DESCRIPTION not in entries:
        raise PackagingError(f"{path}: no {MODEL_DESCRIPTION} at the archive's root")
    return entries


def _first_difference(a: bytes, b: bytes) -> str:
    """Where two texts first differ, as 'line N: <a> / <b>' (lines cut to 100 characters)."""
    la = a.decode("utf-8", "replace").splitlines()
    lb = b.decode("utf-8", "replace").splitlines()
    for number, (x, y) in enumerate(zip(la, lb), 1):
        if x != y:
            return f"line {number}: {x.strip()[:100]!r} vs {y.strip()[:100]!r}"
    if len(la) != len(lb):
        return f"one has {len(la)} lines, the other {len(lb)}"
    return "in line endings or trailing bytes"


def merge(inputs: list[pathlib.Path], out: pathlib.Path) -> pathlib.Path:
    """One FMU with the binaries of all inputs; `out` may be one of them. Its documentation/
    folder is taken whole from the first input that has one: each platform's build writes its
    own plot and reference results, which may differ in the last bits (libm), and one FMU
    documents one run."""
    if len(inputs) < 2:
        raise PackagingError("merge: give at least two FMUs")
    archives = [(path, read_fmu(path)) for path in inputs]
    first_path, first = archives[0]
    reference = first[MODEL_DESCRIPTION]
    for path, entries in archives[1:]:
        if entries[MODEL_DESCRIPTION] != reference:
            raise PackagingError(
                f"refusing to merge: {path}'s {MODEL_DESCRIPTION} differs from {first_path}'s "
                f"({_first_difference(reference, entries[MODEL_DESCRIPTION])}); the binaries of one "
                "FMU must be built from one byte-identical model description"
            )
    merged: dict[str, bytes] = {}
    source: dict[str, pathlib.Path] = {}
    documented = next((i for i, (_, entries) in enumerate(archives)
                       if any(n.startswith(DOCUMENTATION) for n in entries)), None)
    for i, (path, entries) in enumerate(archives):
        _check_complete(entries, str(path))
        for name, data in entries.items():
            if name.startswith(DOCUMENTATION) and i != documented:
                continue
            if name in merged and merged[name] != data:
                raise PackagingError(
                    f"refusing to merge: {source[name]} and {path} both hold {name}, with different "
                    "contents; each platform's binaries must come from one build"
                )
            merged.setdefault(name, data)
            source.setdefault(name, path)
    _write(merged, out)
    return out


def platforms(path: pathlib.Path) -> list[str]:
    """The platform folders an FMU carries binaries for."""
    return sorted(_platform_binaries(read_fmu(path)))


def _binary_arg(text: str) -> tuple[str, pathlib.Path]:
    platform, sep, file = text.partition("=")
    if not sep or not file:
        raise argparse.ArgumentTypeError(f"{text!r}: expected PLATFORM=FILE, e.g. linux64=lib.so")
    return platform, pathlib.Path(file)


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="fmu_package.py", description=__doc__.split("\n\n")[0])
    commands = parser.add_subparsers(dest="command", required=True)
    p = commands.add_parser("pack", help="model description + binaries -> FMU")
    p.add_argument("--model-description", type=pathlib.Path, required=True)
    p.add_argument("--binary", type=_binary_arg, action="append", default=[], metavar="PLATFORM=FILE")
    p.add_argument("-o", "--output", type=pathlib.Path, required=True)
    m = commands.add_parser("merge", help="FMUs of one model from several platforms -> one FMU")
    m.add_argument("inputs", type=pathlib.Path, nargs="+")
    m.add_argument("-o", "--output", type=pathlib.Path, required=True)
    args = parser.parse_args(argv)
    try:
        if args.command == "pack":
            seen = [platform for platform, _ in args.binary]
            if len(set(seen)) != len(seen):
                raise PackagingError("pack: one --binary per platform")
            out = pack(args.model_description, dict(args.binary), args.output)
        else:
            out = merge(args.inputs, args.output)
    except PackagingError as e:
        print(f"fmu_package: error: {e}", file=sys.stderr)
        return 1
    print(f"wrote {out} ({', '.join(platforms(out))})")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
