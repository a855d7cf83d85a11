"""SSP 1.0 export checked against fmpy, the reference Python importer, and the
SSP 1.0 schemas it ships (fmpy/ssp/schema, validated with lxml).

* `cosim ssp export` of experiments/jump.toml and experiments/musculotendon_gait.toml
  gives an archive fmpy reads with validation, every .ssv valid on its own;
* fmpy's SSP simulation of the archive agrees with `cosim run` of it, within what
  the two loops' one difference allows (see test_fmpy_simulates_the_ssp_like_cosim);
* malformed SSDs are refused by both the XSDs and `cosim ssp check`, at the same
  line; an exported SSD is accepted by both;
* `cosim run` of the experiment and of its SSP give the same CSV, bit for bit.

Run after packaging (scripts/test.sh does both): the FMUs, the signals FMU among
them, are read from $FMU_DIR (default: target/fmus of the workspace); the
experiments name their FMUs in target/fmus.
"""

import csv
import os
import re
import subprocess
import time
import tomllib
import zipfile
from pathlib import Path

import numpy as np
import pytest
from lxml import etree

import fmpy.ssp.simulation as fmpy_simulation
from fmpy import read_model_description
from fmpy.ssp.ssd import Parameter, ParameterSet, find_components, read_ssd

from conftest import cosim_binary

ROOT = Path(__file__).resolve().parents[2]
FMU_DIR = Path(os.environ.get("FMU_DIR", ROOT / "target" / "fmus"))
SCHEMA_DIR = Path(fmpy_simulation.__file__).parent / "schema"
NS = {"ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
      "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
      "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues"}
EXPERIMENTS = {"jump": "jump.toml", "gait": "musculotendon_gait.toml"}


def signals_fmu():
    path = FMU_DIR / "signals.fmu"
    if not path.exists():
        pytest.fail(f"{path} missing; run `cargo run -p fmu-package` first")
    return path


def cosim(tmp, *args, expect=0):
    run = subprocess.run([str(cosim_binary()), "--cache", str(Path(tmp) / "cache"), *map(str, args)],
                         capture_output=True, text=True)
    if expect is not None:
        assert run.returncode == expect, f"cosim {' '.join(map(str, args))}: exit {run.returncode}\n{run.stderr}"
    return run


def schema_errors(schema, doc):
    """None when `doc` is valid, else the schema's messages with line:col."""
    if schema.validate(doc):
        return None
    return "\n".join(f"{e.line}:{e.column}: {e.message}" for e in schema.error_log)


def read_csv(path):
    """A results file as (column names without their " [unit]", float rows)."""
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    names = [re.sub(r" \[.*\]$", "", h) for h in rows[0]]
    return names, np.array([[float(x) for x in r] for r in rows[1:]])


class Exported:
    """An experiment exported to tmp as an SSP, and what was run from it."""

    def __init__(self, name, tmp):
        self.name, self.tmp = name, tmp
        self.toml = ROOT / "experiments" / EXPERIMENTS[name]
        with open(self.toml, "rb") as f:
            self.settings = tomllib.load(f)
        self.ssp = tmp / f"{name}.ssp"
        cosim(tmp, "ssp", "export", self.toml, "-o", self.ssp, "--signals-fmu", signals_fmu(), "--quiet")
        with zipfile.ZipFile(self.ssp) as z:
            self.entries = z.namelist()
            self.ssd_text = z.read("SystemStructure.ssd")
            self.ssvs = {n: z.read(n) for n in self.entries if n.endswith(".ssv")}
        self._csv = None

    def cosim_csv(self):
        """`cosim run` of the SSP (once)."""
        if self._csv is None:
            self._csv = self.tmp / "cosim.csv"
            cosim(self.tmp, "run", self.ssp, "-o", self._csv, "--quiet")
        return self._csv


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    done = {}

    def get(name):
        if name not in done:
            done[name] = Exported(name, tmp_path_factory.mktemp(name))
        return done[name]

    return get


# -- 1. fmpy reads the exported SSPs, validating them ----------------------------------------

@pytest.mark.parametrize("name", EXPERIMENTS)
def test_fmpy_reads_and_validates_the_exported_ssp(exported, name):
    e = exported(name)
    # read_ssd validates SystemStructure.ssd, and each .ssv it reaches through a
    # parameter binding, against the SSP 1.0 XSDs; it raises with the messages.
    ssd = read_ssd(str(e.ssp), validate=True)
    # Every .ssv on its own, in case a binding did not lead read_ssd to it.
    ssv_schema = etree.XMLSchema(file=str(SCHEMA_DIR / "SystemStructureParameterValues.xsd"))
    assert e.ssvs, "the experiment has parameters"
    for entry, text in e.ssvs.items():
        doc = etree.fromstring(text).getroottree()
        assert schema_errors(ssv_schema, doc) is None, f"{entry}:\n{schema_errors(ssv_schema, doc)}"
    ssd_schema = etree.XMLSchema(file=str(SCHEMA_DIR / "SystemStructureDescription.xsd"))
    doc = etree.fromstring(e.ssd_text).getroottree()
    assert schema_errors(ssd_schema, doc) is None, schema_errors(ssd_schema, doc)
    # What fmpy read: the instances, then one signals instance per source, each
    # FMU in the archive, every .ssv bound to an instance.
    components = find_components(ssd.system)
    assert [c.name for c in components[:len(e.settings["instances"])]] == list(e.settings["instances"])
    assert len(components) == len(e.settings["instances"]) + len(e.settings["sources"])
    for c in components:
        assert c.source in e.entries, c
    bound = {b.source for c in components for b in c.parameterBindings}
    assert bound == set(e.ssvs)


# -- 2. fmpy simulates the SSP as cosim does ---------------------------------------------------

def parameter_set(ssd, ssp, tmp):
    """The SSD's parameter values as fmpy's set_parameters takes them: one object
    with `.parameters`, each named "<instance>.<variable>" (fmpy ignores the SSD's
    parameter bindings when it simulates; read_ssd keeps each binding's values,
    read from its .ssv).

    fmpy's set_value passes each value as the .ssv's text to float(), int() or
    `!= 0.0`: an ssv:Boolean "false" would be set true, an ssv:Enumeration's item
    name fails in int(). The values here are typed as SSP 1.0 defines the
    literals (xs:boolean; an Enumeration value names an item of the FMU's type),
    which patches nothing of fmpy."""
    parameters = []
    with zipfile.ZipFile(ssp) as z:
        for c in find_components(ssd.system):
            md = None
            for b in c.parameterBindings:
                assert b.prefix is None and b.parameterMapping == [], b
                for values in b.parameterValues:
                    for p in values.parameters:
                        value = p.value
                        if p.type == "Boolean":
                            assert value in ("true", "false", "1", "0"), p
                            value = value in ("true", "1")
                        elif p.type == "Integer":
                            value = int(value)
                        elif p.type == "Real":
                            value = float(value)
                        elif p.type == "Enumeration":
                            if md is None:
                                md = read_model_description(z.extract(c.source, tmp / "fmus"))
                            variable = next(v for v in md.modelVariables if v.name == p.name)
                            value = next(int(i.value) for i in variable.declaredType.items if i.name == value)
                        parameters.append(Parameter(name=f"{c.name}.{p.name}", type=p.type, value=value))
    return ParameterSet(parameters=parameters)


def fmpy_run(e, monkeypatch):
    """fmpy's simulate_ssp of the exported SSP: fmpy reads neither the SSD's
    DefaultExperiment nor its parameter bindings, so the stop time is the SSD's,
    the step the experiment file's, and the parameters are passed in."""
    root = etree.fromstring(e.ssd_text)
    default = root.find("ssd:DefaultExperiment", NS)
    start, stop = float(default.get("startTime", "0")), float(default.get("stopTime"))
    assert (start, stop) == (e.settings.get("start", 0.0), e.settings["stop"])
    step = e.settings["step"]
    ssd = read_ssd(str(e.ssp), validate=True)
    parameters = parameter_set(ssd, e.ssp, e.tmp)
    # fmpy's set_value cannot set a String variable (it raises "Unsupported type:
    # String"); the signals FMU's `table` parameter is one (the gait's table
    # sources). Extended here for Type String with fmi2SetString, and for that
    # alone: nothing else of fmpy is patched.
    original = fmpy_simulation.set_value

    def set_value(component, name, value):
        variable = component.variables[name]
        if variable.type == "String":
            component.fmu.setString([variable.valueReference], [value])
        else:
            original(component, name, value)

    monkeypatch.setattr(fmpy_simulation, "set_value", set_value)
    began = time.perf_counter()
    result = fmpy_simulation.simulate_ssp(str(e.ssp), start_time=start, stop_time=stop, step_size=step,
                                          parameter_set=parameters)
    print(f"{e.name}: fmpy simulate_ssp {time.perf_counter() - began:.1f} s")
    return result, start, stop, step


def connector_kinds(e):
    """"<instance>.<connector>" -> kind, of the exported SSD."""
    root = etree.fromstring(e.ssd_text)
    return {f"{c.get('name')}.{k.get('name')}": k.get("kind")
            for c in root.iterfind("ssd:System/ssd:Elements/ssd:Component", NS)
            for k in c.iterfind("ssd:Connectors/ssd:Connector", NS)}


def aligned(e, result, start, step):
    """Our rows and fmpy's at the same times, as (names both record, times,
    ours, fmpy's): row k at t_k + h, t_k = start + k h, for every step k.

    fmpy's row labelled t_k holds its connectors after the step from t_k with
    the connections applied: an output at t_k + h, and an input holding the
    output connected to it, at t_k + h (what the FMU steps from t_k + h with).
    Our row at t holds outputs at t, and an input as the FMU held it over the
    step that ended at t: the output at t - h. So fmpy's row k is our row at
    t_k + h for an output, at t_k + 2h for an input (NaN for fmpy's last row:
    the run ends before)."""
    names, ours = read_csv(e.cosim_csv())
    n = len(ours) - 1
    np.testing.assert_allclose(ours[:, 0], start + step * np.arange(n + 1), rtol=0, atol=1e-9)
    # fmpy's time is a running sum of h: on the grid still, one row per step.
    k = np.rint((result["time"] - start) / step).astype(int)
    np.testing.assert_allclose(result["time"], start + step * k, rtol=0, atol=1e-9)
    assert np.array_equal(k[:n], np.arange(n)), "fmpy steps once per grid time"
    kinds = connector_kinds(e)
    # fmpy records parameter connectors too, but never reads them (0.0 throughout).
    common = [c for c in names[1:] if kinds.get(c) in ("input", "output")]
    assert all(c in result.dtype.names for c in common)
    mine = []
    for c in common:
        column = ours[:, names.index(c)]
        mine.append(column[1:] if kinds[c] == "output" else np.append(column[2:], np.nan))
    theirs = np.column_stack([result[c][:n].astype(float) for c in common])
    return common, start + step * np.arange(1, n + 1), np.column_stack(mine), theirs


def relative_differences(common, ours, theirs):
    """|ours - fmpy's| / the column's peak |ours|, row by row; each column's
    largest printed (pytest -s shows them)."""
    peak = np.nanmax(np.abs(ours), axis=0)
    peak[peak == 0] = 1.0
    relative = np.abs(ours - theirs) / peak
    for c, r, p in zip(common, np.nanmax(relative, axis=0), peak):
        print(f"  {c}: max |diff| / peak {r:.3g} (peak {p:.4g})")
    return relative


@pytest.mark.parametrize("name", EXPERIMENTS)
def test_fmpy_simulates_the_ssp_like_cosim(exported, name, monkeypatch):
    """The two loops are the same Jacobi iteration but for fmpy's first step:
    fmpy starts every connector at 0.0 and sets the inputs from those in the
    first step, where cosim gives each input its source's value or the output
    it is connected to after initialization. What that one step changes is
    what may differ (measured with the FMUs of this repository)."""
    e = exported(name)
    result, start, stop, step = fmpy_run(e, monkeypatch)
    common, t, ours, theirs = aligned(e, result, start, step)
    assert np.all(np.isfinite(theirs))
    relative = relative_differences(common, ours, theirs)
    column = {c: j for j, c in enumerate(common)}
    if name == "gait":
        check_gait(common, t, relative)
    else:
        check_jump(common, t, ours, theirs, relative, column, step)


def check_gait(common, t, relative):
    """The leg has no feedback: in fmpy's first step its excitations and joint
    angles are 0 instead of the table's first row, so each muscle's activation
    starts one step behind (tibialis anterior, 0.3 excitation at t = 0: 0.0094
    of its peak 0.49 at t = 1 ms, 1.9 % of the peak, the largest difference
    measured); the activation dynamics forget that at their own rate (tens of
    ms): 2e-7 of the peak from t = 0.5 s, 6e-12 at 1 s. A difference in the
    inputs themselves (a source a step late, a table read differently) would
    not decay."""
    forces = [c for c in common if c.endswith(".force")]
    assert len(forces) == 3, common
    # Everywhere: the first step's difference, 1.9 % measured.
    assert np.nanmax(relative) < 0.025, dict(zip(common, np.nanmax(relative, axis=0)))
    # From 0.5 s on, forgotten (2e-7 measured), and at the end (6e-12 measured).
    late = relative[t >= 0.5 - 1e-9]
    assert np.nanmax(late) < 1e-5, dict(zip(common, np.nanmax(late, axis=0)))
    assert np.nanmax(relative[-1]) < 1e-9, dict(zip(common, relative[-1]))


def check_jump(common, t, ours, theirs, relative, column, step):
    """The jumper and the ground are coupled through a stiff contact. In fmpy's
    first step the ground sees the foot at x = z = pitch = 0 instead of its
    start pose and the jumper no contact force (0 instead of 0.1 N); from the
    second step on both see each other as in cosim. That leaves (measured):
    * the first two rows (t = h, 2h) off by the missing 0.1 N (0.8 % of the
      peak force), in_contact false;
    * the ground's dissipated energy (its work account, trapezoidal along
      successive poses, minus its elastic energy) 1.05e-4 J higher (0.9 % of
      its final value): the work along the foot's jump from the zero pose into
      its start pose in fmpy's second step; the offset then stays (within 5e-4
      of the final value);
    * every other column within 4.3e-4 of its peak until 0.12 s (the ground's
      fx; most within 2e-4): the start's perturbation, ~1e-8 m in the pose,
      grown through the push-off;
    * around take-off (0.139 s) and the joints' stops (0.1475 s), stiff events,
      a few rows of the contact force and the muscles' forces, velocities and
      powers off by up to 1.8 % of their peaks (the ankle extensor's shortening
      velocity at the stop);
    * the jump's metrics within 1.6e-5 (take-off velocity; height 6e-6, peak
      force 4e-7), the take-off at the same step. (For scale: delaying the
      muscles' onset by one step delays the take-off by a step and changes the
      height by 1.2e-4.)
    The bounds below are those with a margin of 2 to 10."""
    first = 2  # rows at t = h and 2h
    dissipated = column["ground.contact.dissipated_energy"]
    others = [j for j in range(len(common)) if j != dissipated]
    before = (t < 0.12) & (np.arange(len(t)) >= first)
    worst = np.nanmax(relative[before][:, others], axis=0)
    assert np.max(worst) < 2e-3, dict(zip([common[j] for j in others], worst))
    # The dissipated energy: the offset fmpy's second step adds, then the same.
    offset = theirs[first - 1, dissipated] - ours[first - 1, dissipated]
    assert 0 < offset < 0.02 * np.max(ours[:, dissipated]), offset
    drift = np.abs(theirs[first:, dissipated] - ours[first:, dissipated] - offset) / np.max(ours[:, dissipated])
    assert np.max(drift) < 2e-3, np.max(drift)
    # Through take-off and the stops, every column but that.
    worst = np.nanmax(relative[first:][:, others], axis=0)
    assert np.max(worst) < 0.03, dict(zip([common[j] for j in others], worst))
    # The jump's metrics, from the final rows.
    final = {c: (ours[-1, j], theirs[-1, j]) for c, j in column.items()}
    for metric in ("peak_force", "height", "takeoff_com_vz", "takeoff_work"):
        a, b = final[f"jumper.jump.{metric}"]
        assert a > 0 and abs(a - b) <= 2e-4 * abs(a), (metric, a, b)
    a, b = final["jumper.jump.takeoff_time"]
    assert 0.1 < a < 0.2 and abs(a - b) < step / 2, (a, b)
    assert final["jumper.jump.takeoffs"] == (1.0, 1.0)


# -- 3. The schema: the XSDs and `cosim ssp check` refuse the same SSDs, at the same line -----

VALID_SSD = """\
<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription" name="tiny" version="1.0">
  <ssd:System name="tiny">
    <ssd:Elements>
      <ssd:Component name="jumper" type="application/x-fmu-sharedlibrary" source="resources/jumper.fmu">
        <ssd:Connectors>
          <ssd:Connector name="tip.z" kind="output"><ssc:Real unit="m"/></ssd:Connector>
        </ssd:Connectors>
      </ssd:Component>
      <ssd:Component name="ground" source="resources/substrate.fmu">
        <ssd:Connectors>
          <ssd:Connector name="foot.z" kind="input"><ssc:Real unit="m"/></ssd:Connector>
        </ssd:Connectors>
      </ssd:Component>
    </ssd:Elements>
    <ssd:Connections>
      <ssd:Connection startElement="jumper" startConnector="tip.z" endElement="ground" endConnector="foot.z">
        <ssc:LinearTransformation factor="1.0" offset="0.0"/>
      </ssd:Connection>
    </ssd:Connections>
  </ssd:System>
  <ssd:DefaultExperiment startTime="0" stopTime="0.01"/>
</ssd:SystemStructureDescription>
"""


def _move_connections_first(text):
    connections = re.search(r"    <ssd:Connections>.*?</ssd:Connections>\n", text, re.S).group(0)
    text = text.replace(connections, "")
    return text.replace("    <ssd:Elements>\n", connections + "    <ssd:Elements>\n")


# name: (the SSD, a text on the line both must name)
MALFORMED = {
    "unknown attribute on ssd:Component":
        (VALID_SSD.replace('<ssd:Component name="ground"', '<ssd:Component name="ground" colour="red"'),
         '<ssd:Component name="ground"'),
    "ssd:Component without the required source":
        (VALID_SSD.replace(' source="resources/substrate.fmu"', ""), '<ssd:Component name="ground"'),
    # Connections is allowed first (Elements is optional): the Elements after it is
    # what the sequence does not allow.
    "ssd:Connections before ssd:Elements":
        (_move_connections_first(VALID_SSD), "<ssd:Elements>"),
    'kind="sideways"':
        (VALID_SSD.replace('kind="input"', 'kind="sideways"'), 'kind="sideways"'),
    "LinearTransformation factor not an xs:double":
        (VALID_SSD.replace('factor="1.0"', 'factor="1,0"'), "<ssc:LinearTransformation"),
    "a second ssd:System at the root":
        (VALID_SSD.replace("  </ssd:System>\n", '  </ssd:System>\n  <ssd:System name="again"/>\n'),
         '<ssd:System name="again"/>'),
}


@pytest.fixture(scope="module")
def ssd_folder(tmp_path_factory):
    """A folder with resources/jumper.fmu and resources/substrate.fmu, for bare SSDs."""
    folder = tmp_path_factory.mktemp("ssd")
    (folder / "resources").mkdir()
    for fmu in ("jumper", "substrate"):
        src = FMU_DIR / f"{fmu}.fmu"
        if not src.exists():
            pytest.fail(f"{src} missing; run `cargo run -p fmu-package` first")
        (folder / "resources" / f"{fmu}.fmu").write_bytes(src.read_bytes())
    return folder


@pytest.fixture(scope="module")
def ssd_schema():
    # The SSD schema imports SystemStructureCommon.xsd from its own folder.
    return etree.XMLSchema(file=str(SCHEMA_DIR / "SystemStructureDescription.xsd"))


def test_the_valid_ssd_is_accepted_by_both(ssd_folder, ssd_schema):
    path = ssd_folder / "valid.ssd"
    path.write_text(VALID_SSD)
    assert schema_errors(ssd_schema, etree.parse(str(path))) is None, schema_errors(ssd_schema, etree.parse(str(path)))
    cosim(ssd_folder, "ssp", "check", path)


@pytest.mark.parametrize("name", EXPERIMENTS)
def test_an_exported_ssd_is_accepted_by_both(exported, name, ssd_schema):
    e = exported(name)
    doc = etree.fromstring(e.ssd_text).getroottree()
    assert schema_errors(ssd_schema, doc) is None, schema_errors(ssd_schema, doc)
    cosim(e.tmp, "ssp", "check", e.ssp)
    # And each of its files on its own, as `cosim ssp check` takes them.
    unpacked = e.tmp / "unpacked"
    with zipfile.ZipFile(e.ssp) as z:
        z.extractall(unpacked)
    for entry in ["SystemStructure.ssd", *e.ssvs]:
        cosim(e.tmp, "ssp", "check", unpacked / entry)


@pytest.mark.parametrize("name", MALFORMED)
def test_a_malformed_ssd_is_refused_by_both_at_the_same_line(ssd_folder, ssd_schema, name):
    text, marker = MALFORMED[name]
    lines = [i + 1 for i, line in enumerate(text.splitlines()) if marker in line]
    assert len(lines) == 1, (marker, lines)
    line = lines[0]
    # The offending element is the first on its line: its start tag's column.
    column = 1 + len(text.splitlines()[line - 1]) - len(text.splitlines()[line - 1].lstrip())
    path = ssd_folder / (re.sub(r"\W+", "_", name) + ".ssd")
    path.write_text(text)
    doc = etree.parse(str(path))
    assert not ssd_schema.validate(doc), f"the XSD accepts {name}"
    xsd_lines = sorted({e.line for e in ssd_schema.error_log})
    assert xsd_lines == [line], (xsd_lines, [f"{e.line}:{e.column}: {e.message}" for e in ssd_schema.error_log])
    run = cosim(ssd_folder, "ssp", "check", path, expect=2)
    found = re.findall(rf"{re.escape(str(path))}:(\d+):(\d+): ", run.stderr)
    assert found, run.stderr
    assert (int(found[0][0]), int(found[0][1])) == (line, column), run.stderr


# -- 4. The round trip: the experiment and its SSP run to the same CSV -------------------------

# The sponge of jump.toml's comment: `--set` on an Enumeration by item name and a
# Real, given to `cosim run` and to `cosim ssp export` alike.
SPONGE = ["--set", "ground.preset=sponge", "--set", "jumper.tip_height0=-0.000056586"]


@pytest.mark.parametrize("name, sets", [("jump", []), ("gait", []), ("jump", SPONGE)],
                         ids=["jump", "gait", "jump-sponge"])
def test_the_experiment_and_its_ssp_give_the_same_csv(exported, name, sets, tmp_path):
    e = exported(name)
    direct = tmp_path / "direct.csv"
    cosim(tmp_path, "run", e.toml, *sets, "-o", direct, "--quiet")
    if sets:
        ssp = tmp_path / f"{name}.ssp"
        cosim(tmp_path, "ssp", "export", e.toml, *sets, "-o", ssp, "--signals-fmu", signals_fmu(), "--quiet")
        through_ssp = tmp_path / "ssp.csv"
        cosim(tmp_path, "run", ssp, "-o", through_ssp, "--quiet")
    else:
        through_ssp = e.cosim_csv()
    a = direct.read_text().splitlines()
    b = through_ssp.read_text().splitlines()
    assert a[0] == b[0], "the same columns"
    assert len(a) == len(b) == round(e.settings["stop"] / e.settings["step"]) + 2
    # Values bit for bit: the CSV holds each f64's shortest round-trip text.
    differing = [i for i, (x, y) in enumerate(zip(a, b)) if x != y]
    assert not differing, f"{len(differing)} rows differ, first {differing[0]}:\n{a[differing[0]]}\n{b[differing[0]]}"
