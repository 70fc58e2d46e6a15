"""The functions an FMU binary exports, from the one list in fmus/linker/fmi2_functions.txt, and
the export control file each platform's linker reads to export those and nothing else:

- Linux (ELF): a version script (`-Wl,--version-script=FILE`): the names global, all else local;
- Windows (PE, MSVC link.exe / lld-link): a module-definition file (`/DEF:FILE`), EXPORTS list;
- macOS (Mach-O, ld64): an exported-symbols list (`-Wl,-exported_symbols_list,FILE`), one name
  a line with the C underscore prefix.

Usage (as a script): python scripts/fmi2_exports.py {version-script|def|exported-symbols} OUT
  [--model-description XML]    (the XML decides which interfaces' functions; default: CS)
"""

from __future__ import annotations

import argparse
import pathlib
import sys
import xml.etree.ElementTree as ET

ROOT = pathlib.Path(__file__).resolve().parent.parent
FUNCTION_LIST = ROOT / "fmus" / "linker" / "fmi2_functions.txt"

# The element of a model description that declares an interface -> its section in the list.
INTERFACE_SECTIONS = {"CoSimulation": "co-simulation", "ModelExchange": "model-exchange"}
FORMATS = ("version-script", "def", "exported-symbols")


def sections(path: pathlib.Path = FUNCTION_LIST) -> dict[str, list[str]]:
    """The list's sections ([common], [co-simulation], ...) and their names, in file order."""
    result: dict[str, list[str]] = {}
    current = None
    for number, raw in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        if line.startswith("[") and line.endswith("]"):
            current = line[1:-1]
            result.setdefault(current, [])
        elif current is None:
            raise ValueError(f"{path}:{number}: a name before the first [section]")
        elif not line.isidentifier():
            raise ValueError(f"{path}:{number}: {line!r} is not a C identifier")
        else:
            result[current].append(line)
    return result


def interfaces(model_description: pathlib.Path) -> list[str]:
    """The interfaces (list sections) a modelDescription.xml declares, e.g. ['co-simulation']."""
    root = ET.parse(model_description).getroot()
    if root.get("fmiVersion") != "2.0":
        raise ValueError(f"{model_description}: fmiVersion is {root.get('fmiVersion')!r}, not '2.0'")
    found = [section for tag, section in INTERFACE_SECTIONS.items() if root.find(tag) is not None]
    if not found:
        raise ValueError(f"{model_description}: declares neither CoSimulation nor ModelExchange")
    return found


def functions(interface_sections: list[str] | None = None) -> list[str]:
    """The common functions and those of the given interfaces (default: Co-Simulation)."""
    table = sections()
    wanted = ["common", *(interface_sections or ["co-simulation"])]
    missing = [s for s in wanted if s not in table]
    if missing:
        raise ValueError(f"{FUNCTION_LIST} has no section {', '.join(missing)}")
    names = [name for s in wanted for name in table[s]]
    if len(set(names)) != len(names):
        raise ValueError(f"{FUNCTION_LIST}: a name is listed twice")
    return names


def render(fmt: str, names: list[str]) -> str:
    """The text of an export control file in the given format."""
    if fmt == "version-script":
        body = "".join(f"    {n};\n" for n in names)
        return f"{{\n  global:\n{body}  local:\n    *;\n}};\n"
    if fmt == "def":
        # No LIBRARY line: the linker names the DLL after its output file.
        return "EXPORTS\n" + "".join(f"    {n}\n" for n in names)
    if fmt == "exported-symbols":
        return "".join(f"_{n}\n" for n in names)
    raise ValueError(f"unknown format {fmt!r}: one of {', '.join(FORMATS)}")


def write(fmt: str, out: pathlib.Path, names: list[str]) -> pathlib.Path:
    """Writes the file only when its text changes (so a rebuild is not forced for nothing)."""
    text = render(fmt, names)
    out.parent.mkdir(parents=True, exist_ok=True)
    if not out.exists() or out.read_text(encoding="utf-8") != text:
        out.write_text(text, encoding="utf-8", newline="\n")
    return out


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("format", choices=FORMATS)
    parser.add_argument("out", type=pathlib.Path)
    parser.add_argument("--model-description", type=pathlib.Path)
    args = parser.parse_args(argv)
    kinds = interfaces(args.model_description) if args.model_description else None
    write(args.format, args.out, functions(kinds))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
