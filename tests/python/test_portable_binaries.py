"""The packaged binaries load where users are: every linux64 binary needs no
glibc symbol newer than 2.17 (RHEL/CentOS 7 and later), carries no symbol table
and no path of the machine that built it; every win64 DLL imports only DLLs that
every 64-bit Windows has (no MinGW runtime DLL beside it).

Read with pyelftools and pefile, not with the toolchain that built them. Run
after packaging (scripts/test.sh does both).
"""

import os
import zipfile
from pathlib import Path

import pefile
import pytest
from elftools.elf.elffile import ELFFile
from elftools.elf.gnuversions import GNUVerNeedSection

ROOT = Path(__file__).resolve().parents[2]
FMU_DIR = Path(os.environ.get("FMU_DIR", ROOT / "target" / "fmus"))
FMUS = sorted(FMU_DIR.glob("*.fmu"))
GLIBC_BASELINE = (2, 17)
# What the DLLs may import: Windows' own system DLLs (msvcrt is the C runtime
# every Windows ships; bcryptprimitives has ProcessPrng since Windows 8).
WINDOWS_SYSTEM_DLLS = {"kernel32.dll", "msvcrt.dll", "ntdll.dll", "userenv.dll", "ws2_32.dll",
                       "bcryptprimitives.dll", "api-ms-win-core-synch-l1-2-0.dll"}
BUILD_PATHS = [str(ROOT), str(Path.home()), "/root/", "/home/"]


def _binaries(suffix):
    for fmu in FMUS:
        with zipfile.ZipFile(fmu) as z:
            for name in z.namelist():
                if name.startswith("binaries/") and name.endswith(suffix):
                    yield fmu.stem, name, z.read(name)


def test_every_fmu_has_both_platforms():
    assert FMUS, f"no .fmu files in {FMU_DIR}; run `cargo run -p fmu-package` first"
    for fmu in FMUS:
        with zipfile.ZipFile(fmu) as z:
            names = set(z.namelist())
        assert f"binaries/linux64/{fmu.stem}.so" in names
        assert f"binaries/win64/{fmu.stem}.dll" in names, fmu.name


@pytest.mark.parametrize("model,name,data", list(_binaries(".so")), ids=lambda x: str(x)[:40])
def test_linux_binaries_need_glibc_2_17_at_most_and_carry_no_build_paths(model, name, data, tmp_path):
    path = tmp_path / "lib.so"
    path.write_bytes(data)
    with open(path, "rb") as f:
        elf = ELFFile(f)
        versions = set()
        for section in elf.iter_sections():
            if isinstance(section, GNUVerNeedSection):
                for verneed, aux in section.iter_versions():
                    for v in aux:
                        if v.name.startswith("GLIBC_"):
                            versions.add(tuple(int(p) for p in v.name[6:].split(".")))
        assert versions, f"{name}: no GLIBC symbol versions at all"
        highest = max(versions)
        assert highest <= GLIBC_BASELINE, f"{name} needs GLIBC_{'.'.join(map(str, highest))}"
        assert elf.get_section_by_name(".symtab") is None, f"{name} is not stripped"
    for p in BUILD_PATHS:
        assert p.encode() not in data, f"{name} embeds the build path {p}"


@pytest.mark.parametrize("model,name,data", list(_binaries(".dll")), ids=lambda x: str(x)[:40])
def test_windows_binaries_import_only_system_dlls(model, name, data):
    pe = pefile.PE(data=data)
    assert pe.FILE_HEADER.Machine == pefile.MACHINE_TYPE["IMAGE_FILE_MACHINE_AMD64"], name
    imported = {entry.dll.decode().lower() for entry in pe.DIRECTORY_ENTRY_IMPORT}
    assert imported <= WINDOWS_SYSTEM_DLLS, f"{name} imports {sorted(imported - WINDOWS_SYSTEM_DLLS)}"
    exported = {e.name.decode() for e in pe.DIRECTORY_ENTRY_EXPORT.symbols if e.name}
    assert {"fmi2Instantiate", "fmi2DoStep", "fmi2GetReal"} <= exported, name
    assert all(e.startswith("fmi2") for e in exported), sorted(e for e in exported if not e.startswith("fmi2"))
    for p in BUILD_PATHS:
        assert p.encode() not in data, f"{name} embeds the build path {p}"
