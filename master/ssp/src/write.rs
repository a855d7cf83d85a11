//! An [`Experiment`] written as a self-contained `.ssp`.
//!
//! The archive holds `SystemStructure.ssd`, every FMU under `resources/` (once
//! each, however many instances use it), one `resources/<instance>.ssv` per
//! instance with parameters, and, when the experiment has signal sources, the
//! signals FMU: each source becomes an instance of it (`signal-<instance>-<input>`),
//! connected to the input the source drove, after the other instances (so that a
//! Gauss-Seidel order still gives the consumers the value at the step's start).
//! A connection with a unit conversion is written as one LinearTransformation of
//! the composed factor and offset with suppressUnitConversion="true": the master
//! applies exactly those two numbers either way (cosim-core's wiring), so the
//! exported system gives the same results bit for bit.

use std::fmt::Write as _;
use std::io::Write as _;
use std::path::{Path, PathBuf};

use cosim_core::description::{BaseType, Causality, ModelDescription, VariableKind};
use cosim_core::experiment::{AlgorithmName, Experiment, Fmu, Isolation, RealTimeMode, Value};

use crate::schema::{self, format_double};
use crate::xml::{self, SSC, SSD, SSV, escape};
use crate::{ANNOTATION_NS, ANNOTATION_TYPE, SspError};

/// Where export finds what it needs.
#[derive(Debug, Clone)]
pub struct ExportOptions {
    /// The signals FMU (target/fmus/signals.fmu), needed when the experiment has
    /// signal sources.
    pub signals_fmu: Option<PathBuf>,
    /// Where FMUs are unpacked to read their model descriptions.
    pub cache_dir: PathBuf,
}

/// What [`export`] wrote.
#[derive(Debug, Clone)]
pub struct Exported {
    /// Component names, in order (the signal instances last).
    pub components: Vec<String>,
    /// How many signal sources became signals FMU instances.
    pub signals: usize,
    /// The archive's entries.
    pub entries: Vec<String>,
}

struct Component {
    name: String,
    /// The archive entry of its FMU.
    source: String,
    md: ModelDescription,
    /// Variables to declare as connectors.
    connectors: Vec<String>,
    parameters: Vec<(String, Value)>,
    settings: toml::Table,
}

fn fail(exp: &Experiment, message: impl Into<String>) -> SspError {
    SspError::file(exp.file(), message)
}

/// Writes `exp` as an `.ssp` at `out` (written to a temporary file beside it
/// and renamed, so that a failed export leaves no half-written archive).
pub fn export(exp: &Experiment, out: &Path, options: &ExportOptions) -> Result<Exported, SspError> {
    if !exp.companions.is_empty() {
        return Err(fail(
            exp,
            "the experiment starts programs beside its FMUs ([[companions]]); an SSP carries FMUs only, so it \
             cannot be exported: run the companion (e.g. the robot emulator) yourself, or export an offline \
             variant of the experiment",
        ));
    }
    // The FMUs, each once.
    let mut files: Vec<(PathBuf, String)> = Vec::new();
    let mut components: Vec<Component> = Vec::new();
    for (name, spec) in exp.instances.iter() {
        let Fmu::File(file) = &spec.fmu else {
            return Err(fail(
                exp,
                format!(
                    "instance \"{name}\" is a model linked into this program, not an FMU file; an SSP needs FMUs: \
                     package it (cargo run -p fmu-package) and name the .fmu"
                ),
            ));
        };
        let path = exp.dir().join(file);
        let (_, md) = cosim_core::fmu::load_description(&path, &options.cache_dir)
            .map_err(|e| fail(exp, format!("instance \"{name}\": {e}")))?;
        let source = entry_for(&mut files, &path);
        let mut settings = toml::Table::new();
        if let Some(step) = spec.step {
            settings.insert("step".into(), toml::Value::Float(step));
        }
        if spec.time_scale != 1.0 {
            settings.insert("time_scale".into(), toml::Value::Float(spec.time_scale));
        }
        if spec.hardware {
            settings.insert("hardware".into(), toml::Value::Boolean(true));
        }
        if spec.isolation == Isolation::Process {
            settings.insert("isolation".into(), toml::Value::String("process".into()));
        }
        let mut parameters = Vec::new();
        for (variable, value) in spec.parameters.iter() {
            let Some(v) = md.variable(variable) else {
                return Err(fail(
                    exp,
                    format!(
                        "instance \"{name}\": parameter \"{variable}\" is not a variable of {}{}",
                        path.display(),
                        cosim_core::experiment::did_you_mean(
                            variable,
                            md.variables.iter().map(|v| v.name.as_str())
                        )
                    ),
                ));
            };
            parameters.push((v.name.clone(), value.clone()));
        }
        // Every output (other tools record connectors), the inputs something
        // drives (the standard needs connectors only for what is connected, and
        // fmpy's reader fails on an input connector without a connection) and the
        // parameters given values.
        let driven = |v: &str| {
            let full = format!("{name}.{v}");
            exp.connections.iter().any(|c| c.to == full) || exp.sources.iter().any(|s| s.to == full)
        };
        let connectors = md
            .variables
            .iter()
            .filter(|v| match v.causality {
                Causality::Output => true,
                Causality::Input => driven(&v.name),
                Causality::Parameter => parameters.iter().any(|(n, _)| *n == v.name),
                _ => false,
            })
            .map(|v| v.name.clone())
            .collect();
        components.push(Component {
            name: name.to_string(),
            source,
            md,
            connectors,
            parameters,
            settings,
        });
    }

    // What a run of the experiment would refuse is refused here too, before
    // anything is written (and before its own import would refuse it).
    let descriptions: std::collections::BTreeMap<String, &ModelDescription> =
        components.iter().map(|c| (c.name.clone(), &c.md)).collect();
    let resolved = exp.resolve(&descriptions).map_err(|e| {
        fail(
            exp,
            format!("the experiment cannot run, so it is not exported: {e}"),
        )
    })?;

    // Connections (as written), then the sources as signals instances.
    struct Wire {
        from: (String, String),
        to: (String, String),
        linear: Option<(f64, f64)>,
        suppress_units: bool,
    }
    let split = |name: &str| -> (String, String) {
        let (i, v) = name.split_once('.').unwrap_or((name, ""));
        (i.to_string(), v.to_string())
    };
    let mut wires: Vec<Wire> = Vec::new();
    for c in &exp.connections {
        let (linear, suppress_units) = match c.conversion {
            Some(conv) => (
                Some((conv.factor * c.gain, conv.offset * c.gain + c.offset)),
                true,
            ),
            None if c.gain != 1.0 || c.offset != 0.0 => (Some((c.gain, c.offset)), false),
            None => (None, false),
        };
        wires.push(Wire {
            from: split(&c.from),
            to: split(&c.to),
            linear,
            suppress_units,
        });
    }
    let mut signals = 0;
    if !exp.sources.is_empty() {
        let signals_fmu = options.signals_fmu.as_ref().ok_or_else(|| {
            fail(
                exp,
                "the experiment has signal sources, which become instances of the signals FMU, but none was \
                 found; build it (cargo run -p fmu-package writes target/fmus/signals.fmu) or name it with \
                 --signals-fmu",
            )
        })?;
        let (_, smd) = cosim_core::fmu::load_description(signals_fmu, &options.cache_dir)
            .map_err(|e| fail(exp, format!("the signals FMU: {e}")))?;
        if smd.model_identifier() != Some("signals") {
            return Err(fail(
                exp,
                format!(
                    "{} is not the signals FMU (its model identifier is {:?}); give target/fmus/signals.fmu",
                    signals_fmu.display(),
                    smd.model_identifier()
                ),
            ));
        }
        // Everything export writes for a signal instance must be this FMU's.
        let wanted = [
            ("y", Causality::Output),
            ("y_integer", Causality::Output),
            ("y_boolean", Causality::Output),
            ("kind", Causality::Parameter),
            ("table", Causality::Parameter),
            ("hold", Causality::Parameter),
        ];
        let missing = |n: &str, causality: Causality| {
            fail(
                exp,
                format!(
                    "{} has no {} \"{n}\": it is not the signals FMU this cosim writes for; build it again \
                     (cargo run -p fmu-package) or name the current one with --signals-fmu",
                    signals_fmu.display(),
                    if causality == Causality::Output {
                        "output"
                    } else {
                        "parameter"
                    }
                ),
            )
        };
        let has = |n: &str, causality: Causality| {
            smd.variable(n).is_some_and(|v| v.causality == causality)
        };
        if let Some((n, c)) = wanted.into_iter().find(|(n, c)| !has(n, *c)) {
            return Err(missing(n, c));
        }
        let source = entry_for(&mut files, signals_fmu);
        // The resolved sources: their tables read, and held or interpolated as
        // the master decided for their inputs.
        for s in &resolved.sources {
            let (instance, variable) = split(&s.name);
            let output = match s.target.base_type {
                BaseType::Real => "y",
                BaseType::Integer => "y_integer",
                BaseType::Boolean => "y_boolean",
                BaseType::String => {
                    return Err(fail(
                        exp,
                        format!(
                            "source for \"{}\": a String input driven by a table of texts cannot be exported (the \
                             signals FMU gives numbers); set the text as a parameter instead",
                            s.name
                        ),
                    ));
                }
            };
            let parameters = signal_parameters(&s.signal);
            if let Some((n, _)) = parameters
                .iter()
                .find(|(n, _)| !has(n, Causality::Parameter))
            {
                return Err(missing(n, Causality::Parameter));
            }
            let mut name = format!("signal-{instance}-{}", sanitize(&variable));
            while components.iter().any(|c| c.name == name) {
                name.push('_');
            }
            let mut connectors = vec!["y".to_string()];
            if output != "y" {
                connectors.push(output.to_string());
            }
            connectors.extend(parameters.iter().map(|(n, _)| n.clone()));
            wires.push(Wire {
                from: (name.clone(), output.to_string()),
                to: (instance, variable),
                linear: None,
                suppress_units: false,
            });
            components.push(Component {
                name,
                source: source.clone(),
                md: smd.clone(),
                connectors,
                parameters,
                settings: toml::Table::new(),
            });
            signals += 1;
        }
    }

    // The settings SSP has no place for.
    let mut settings = toml::Table::new();
    if let Some(name) = &exp.name {
        settings.insert("name".into(), toml::Value::String(name.clone()));
    }
    settings.insert("step".into(), toml::Value::Float(exp.step));
    settings.insert(
        "algorithm".into(),
        toml::Value::String(exp.algorithm.as_str().into()),
    );
    let o = &exp.algorithm_options;
    let mut options_table = toml::Table::new();
    // Gauss-Seidel steps the signal instances after every other instance, so that a consumer still reads the value at its step's start, as
    // it read the source's; the others keep the order they had (the derived one
    // when none was given: with the signals instances, which read nothing, the
    // derived order would put them first).
    let sequential = matches!(exp.algorithm, AlgorithmName::GaussSeidel);
    let order = o.order.clone().or_else(|| {
        (sequential && signals > 0).then(|| {
            let names: Vec<&str> = exp.instances.keys().collect();
            let index = |name: &str| {
                names
                    .iter()
                    .position(|n| *n == name.split('.').next().unwrap_or(""))
            };
            let edges: Vec<(usize, usize)> = exp
                .connections
                .iter()
                .filter_map(|c| Some((index(&c.to)?, index(&c.from)?)))
                .collect();
            cosim_core::algorithm::gauss_seidel::order_of(names.len(), |i, j| {
                edges.contains(&(i, j))
            })
            .into_iter()
            .map(|k| names[k].to_string())
            .collect()
        })
    });
    if let Some(order) = &order {
        let mut order: Vec<toml::Value> = order.iter().cloned().map(toml::Value::String).collect();
        // The signals step after every other instance.
        order.extend(
            components
                .iter()
                .skip(exp.instances.len())
                .map(|c| toml::Value::String(c.name.clone())),
        );
        options_table.insert("order".into(), toml::Value::Array(order));
    }
    if let Some(x) = o.tolerance {
        options_table.insert("tolerance".into(), toml::Value::Float(x));
    }
    if let Some(x) = o.max_iterations {
        options_table.insert("max_iterations".into(), toml::Value::Integer(i64::from(x)));
    }
    if let Some(x) = o.min_step {
        options_table.insert("min_step".into(), toml::Value::Float(x));
    }
    if let Some(x) = o.max_step {
        options_table.insert("max_step".into(), toml::Value::Float(x));
    }
    if let Some(p) = o.parallel {
        let text = format!("{p:?}").to_lowercase();
        options_table.insert("parallel".into(), toml::Value::String(text));
    }
    if !options_table.is_empty() {
        settings.insert(
            "algorithm_options".into(),
            toml::Value::Table(options_table),
        );
    }
    let mut record = toml::Table::new();
    // The names the master records, as an explicit list in its order: a glob (or
    // no list: every output) would also match the signal instances after import.
    let own = &components[..exp.instances.len()];
    let recordable =
        |v: &&cosim_core::description::ScalarVariable| v.kind.base_type() != BaseType::String;
    let mut patterns: Vec<String> = Vec::new();
    let mut add = |name: String| {
        if !patterns.contains(&name) {
            patterns.push(name);
        }
    };
    match exp.record.as_ref().and_then(|r| r.variables.as_ref()) {
        Some(list) => {
            for p in list {
                if !cosim_core::experiment::is_glob(p) {
                    add(p.clone());
                    continue;
                }
                for c in own {
                    for v in c.md.variables.iter().filter(recordable) {
                        let name = format!("{}.{}", c.name, v.name);
                        if cosim_core::experiment::glob_match(p, &name) {
                            add(name);
                        }
                    }
                }
            }
        }
        None => {
            for c in own {
                for v in c.md.variables.iter().filter(recordable) {
                    if v.causality == Causality::Output {
                        add(format!("{}.{}", c.name, v.name));
                    }
                }
            }
        }
    }
    record.insert(
        "variables".into(),
        toml::Value::Array(patterns.into_iter().map(toml::Value::String).collect()),
    );
    if let Some(r) = &exp.record
        && r.decimation != 1
    {
        record.insert(
            "decimation".into(),
            toml::Value::Integer(i64::try_from(r.decimation).unwrap_or(i64::MAX)),
        );
    }
    settings.insert("record".into(), toml::Value::Table(record));
    if !exp.metrics.is_empty() {
        let mut m = toml::Table::new();
        for (k, v) in exp.metrics.iter() {
            m.insert(k.to_string(), toml::Value::String(v.clone()));
        }
        settings.insert("metrics".into(), toml::Value::Table(m));
    }
    if let Some(rt) = &exp.realtime {
        let mut t = toml::Table::new();
        t.insert(
            "mode".into(),
            toml::Value::String(
                match rt.mode {
                    RealTimeMode::Paced => "paced",
                    RealTimeMode::Measured => "measured",
                }
                .into(),
            ),
        );
        t.insert("slowdown".into(), toml::Value::Float(rt.slowdown));
        t.insert("busy_wait".into(), toml::Value::Float(rt.busy_wait));
        if let Some(x) = &rt.on_missed {
            t.insert("on_missed".into(), toml::Value::String(x.clone()));
        }
        for (k, x) in [
            ("tolerance", rt.tolerance),
            ("max_step", rt.max_step),
            ("max_missed", rt.max_missed),
        ] {
            if let Some(x) = x {
                t.insert(k.into(), toml::Value::Float(x));
            }
        }
        t.insert("pin_cpu".into(), toml::Value::Boolean(rt.pin_cpu));
        t.insert(
            "realtime_class".into(),
            toml::Value::Boolean(rt.realtime_class),
        );
        settings.insert("realtime".into(), toml::Value::Table(t));
    }
    if let Some(t) = exp.step_timeout {
        settings.insert("step_timeout".into(), toml::Value::Float(t));
    }

    // The documents.
    let name = exp
        .name
        .clone()
        .filter(|n| !n.is_empty())
        .or_else(|| {
            exp.file()
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
        })
        .filter(|n| !n.is_empty())
        .unwrap_or_else(|| "system".into());
    let mut ssvs: Vec<(String, String)> = Vec::new();
    let mut ssd = String::new();
    let _ = writeln!(ssd, r#"<?xml version="1.0" encoding="UTF-8"?>"#);
    let _ = writeln!(
        ssd,
        r#"<ssd:SystemStructureDescription xmlns:ssc="{SSC}" xmlns:ssd="{SSD}" name="{}" version="1.0" generationTool="cosim {}">"#,
        escape(&name),
        env!("CARGO_PKG_VERSION")
    );
    let _ = writeln!(ssd, r#"  <ssd:System name="{}">"#, escape(&name));
    let _ = writeln!(ssd, "    <ssd:Elements>");
    let mut units: Vec<String> = Vec::new();
    for c in &components {
        let _ = writeln!(
            ssd,
            r#"      <ssd:Component name="{}" type="application/x-fmu-sharedlibrary" source="{}" implementation="CoSimulation">"#,
            escape(&c.name),
            escape(&c.source)
        );
        if !c.connectors.is_empty() {
            let _ = writeln!(ssd, "        <ssd:Connectors>");
            for n in &c.connectors {
                let v = c.md.variable(n).expect("connectors are variables");
                let kind = match v.causality {
                    Causality::Input => "input",
                    Causality::Output => "output",
                    _ => "parameter",
                };
                let ty = match &v.kind {
                    VariableKind::Real { unit: Some(u), .. } => {
                        if !units.contains(u) {
                            units.push(u.clone());
                        }
                        format!(r#"<ssc:Real unit="{}"/>"#, escape(u))
                    }
                    VariableKind::Real { .. } => "<ssc:Real/>".into(),
                    VariableKind::Integer { .. } => "<ssc:Integer/>".into(),
                    VariableKind::Boolean { .. } => "<ssc:Boolean/>".into(),
                    VariableKind::String { .. } => "<ssc:String/>".into(),
                    // Its type is the FMU's (an ssc:Enumeration would need the
                    // enumeration repeated in the SSD).
                    VariableKind::Enumeration { .. } => String::new(),
                };
                let _ = writeln!(
                    ssd,
                    r#"          <ssd:Connector name="{}" kind="{kind}">{ty}</ssd:Connector>"#,
                    escape(n)
                );
            }
            let _ = writeln!(ssd, "        </ssd:Connectors>");
        }
        if !c.parameters.is_empty() {
            let file = format!("resources/{}.ssv", c.name);
            let _ = writeln!(
                ssd,
                r#"        <ssd:ParameterBindings><ssd:ParameterBinding source="{}"/></ssd:ParameterBindings>"#,
                escape(&file)
            );
            ssvs.push((file, parameter_set(exp, c)?));
        }
        if !c.settings.is_empty() {
            let _ = writeln!(
                ssd,
                "        <ssd:Annotations>{}</ssd:Annotations>",
                annotation("Instance", &c.settings)
            );
        }
        let _ = writeln!(ssd, "      </ssd:Component>");
    }
    let _ = writeln!(ssd, "    </ssd:Elements>");
    if !wires.is_empty() {
        let _ = writeln!(ssd, "    <ssd:Connections>");
        for w in &wires {
            let _ = write!(
                ssd,
                r#"      <ssd:Connection startElement="{}" startConnector="{}" endElement="{}" endConnector="{}""#,
                escape(&w.from.0),
                escape(&w.from.1),
                escape(&w.to.0),
                escape(&w.to.1)
            );
            if w.suppress_units {
                ssd.push_str(r#" suppressUnitConversion="true""#);
            }
            match w.linear {
                Some((f, o)) => {
                    let _ = writeln!(
                        ssd,
                        r#"><ssc:LinearTransformation factor="{}" offset="{}"/></ssd:Connection>"#,
                        format_double(f),
                        format_double(o)
                    );
                }
                None => ssd.push_str("/>\n"),
            }
        }
        let _ = writeln!(ssd, "    </ssd:Connections>");
    }
    // OMSimulator reads its master's step from its own annotation.
    let _ = writeln!(
        ssd,
        r#"    <ssd:Annotations><ssc:Annotation type="org.openmodelica"><oms:Annotations xmlns:oms="https://raw.githubusercontent.com/OpenModelica/OMSimulator/master/schema/oms.xsd"><oms:SimulationInformation><oms:FixedStepMaster description="oms-ma" stepSize="{}"/></oms:SimulationInformation></oms:Annotations></ssc:Annotation></ssd:Annotations>"#,
        format_double(exp.step)
    );
    let _ = writeln!(ssd, "  </ssd:System>");
    let defined: Vec<(String, cosim_core::description::BaseUnit)> = units
        .iter()
        .filter_map(|u| {
            components
                .iter()
                .find_map(|c| c.md.unit(u).and_then(|d| d.base_unit))
                .map(|b| (u.clone(), b))
        })
        .collect();
    if !defined.is_empty() {
        let _ = writeln!(ssd, "  <ssd:Units>");
        for (u, b) in &defined {
            let mut attrs = String::new();
            for (k, x) in [
                ("kg", b.kg),
                ("m", b.m),
                ("s", b.s),
                ("A", b.a),
                ("K", b.k),
                ("mol", b.mol),
                ("cd", b.cd),
                ("rad", b.rad),
            ] {
                if x != 0 {
                    let _ = write!(attrs, r#" {k}="{x}""#);
                }
            }
            if b.factor != 1.0 && b.factor != 0.0 {
                let _ = write!(attrs, r#" factor="{}""#, format_double(b.factor));
            }
            if b.offset != 0.0 {
                let _ = write!(attrs, r#" offset="{}""#, format_double(b.offset));
            }
            let _ = writeln!(
                ssd,
                r#"    <ssc:Unit name="{}"><ssc:BaseUnit{attrs}/></ssc:Unit>"#,
                escape(u)
            );
        }
        let _ = writeln!(ssd, "  </ssd:Units>");
    }
    let _ = writeln!(
        ssd,
        r#"  <ssd:DefaultExperiment startTime="{}" stopTime="{}"><ssd:Annotations>{}</ssd:Annotations></ssd:DefaultExperiment>"#,
        format_double(exp.start),
        format_double(exp.stop),
        annotation("Experiment", &settings)
    );
    let _ = writeln!(ssd, "</ssd:SystemStructureDescription>");

    // XML 1.0 cannot hold C0 control characters (but tab, newline and carriage
    // return) nor U+FFFE/U+FFFF, escaped or not.
    let documents = std::iter::once(("SystemStructure.ssd", &ssd))
        .chain(ssvs.iter().map(|(f, t)| (f.as_str(), t)));
    for (file, text) in documents {
        let bad = |c: char| {
            (c < ' ' && !matches!(c, '\t' | '\n' | '\r')) || c == '\u{fffe}' || c == '\u{ffff}'
        };
        if let Some(c) = text.chars().find(|&c| bad(c)) {
            return Err(fail(
                exp,
                format!(
                    "a name or value holds the character U+{:04X}, which XML cannot hold ({file}); remove it",
                    u32::from(c)
                ),
            ));
        }
    }
    // Every document written is read back and checked against the schema rules.
    for (file, text) in std::iter::once(("SystemStructure.ssd".to_string(), &ssd))
        .chain(ssvs.iter().map(|(f, t)| (f.clone(), t)))
    {
        let doc = xml::parse(text, Path::new(&file))?;
        schema::check(&doc).map_err(|e| {
            fail(
                exp,
                format!("internal error: the exported {file} breaks the SSP schema: {e}"),
            )
        })?;
    }

    let entries = write_archive(out, &ssd, &ssvs, &files)
        .map_err(|e| SspError::file(out, format!("cannot write the SSP: {e}")))?;
    Ok(Exported {
        components: components.into_iter().map(|c| c.name).collect(),
        signals,
        entries,
    })
}

/// The archive entry of an FMU file, adding it to `files` once.
fn entry_for(files: &mut Vec<(PathBuf, String)>, path: &Path) -> String {
    let canonical = std::fs::canonicalize(path).unwrap_or_else(|_| path.to_path_buf());
    if let Some((_, e)) = files.iter().find(|(p, _)| *p == canonical) {
        return e.clone();
    }
    let stem = path
        .file_stem()
        .map_or("model".into(), |s| sanitize(&s.to_string_lossy()));
    let mut entry = format!("resources/{stem}.fmu");
    let mut k = 2;
    while files.iter().any(|(_, e)| *e == entry) {
        entry = format!("resources/{stem}_{k}.fmu");
        k += 1;
    }
    files.push((canonical, entry.clone()));
    entry
}

/// A name made of letters, digits, '_' and '-' only.
fn sanitize(s: &str) -> String {
    s.chars()
        .map(|c| {
            if c.is_alphanumeric() || c == '-' || c == '_' {
                c
            } else {
                '_'
            }
        })
        .collect()
}

/// An ssc:Annotation of our type around `settings` as TOML text.
fn annotation(element: &str, settings: &toml::Table) -> String {
    // A table of strings, numbers, booleans and tables always serializes.
    let text = toml::to_string(settings).expect("a TOML table serializes");
    format!(
        r#"<ssc:Annotation type="{ANNOTATION_TYPE}"><bc:{element} xmlns:bc="{ANNOTATION_NS}">{}</bc:{element}></ssc:Annotation>"#,
        escape_text(&text)
    )
}

/// Element text, escaped (newlines kept: the TOML needs them).
fn escape_text(text: &str) -> String {
    text.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

/// The signals FMU's parameters for one source (the signals crate's own list,
/// so the instance computes what the source did).
fn signal_parameters(signal: &cosim_core::experiment::Signal) -> Vec<(String, Value)> {
    use signals::shape::Parameter;
    signal
        .shape()
        .parameters()
        .into_iter()
        .map(|(name, p)| {
            let value = match p {
                Parameter::Integer(i) => Value::Integer(i),
                Parameter::Real(x) => Value::Real(x),
                Parameter::Boolean(b) => Value::Boolean(b),
                Parameter::String(s) => Value::String(s),
            };
            (name.to_string(), value)
        })
        .collect()
}

/// An instance's parameters as an ssv:ParameterSet.
fn parameter_set(exp: &Experiment, c: &Component) -> Result<String, SspError> {
    let mut s = String::new();
    let _ = writeln!(s, r#"<?xml version="1.0" encoding="UTF-8"?>"#);
    let _ = writeln!(
        s,
        r#"<ssv:ParameterSet xmlns:ssc="{SSC}" xmlns:ssv="{SSV}" version="1.0" name="{}">"#,
        escape(&c.name)
    );
    let _ = writeln!(s, "  <ssv:Parameters>");
    for (name, value) in &c.parameters {
        let v = c.md.variable(name).expect("checked");
        let enumeration_items = |declared: &str| c.md.enumeration_items(declared).to_vec();
        let element = match (&v.kind, value) {
            (VariableKind::Real { unit, .. }, Value::Real(_) | Value::Integer(_)) => {
                let x = match value {
                    Value::Real(x) => *x,
                    Value::Integer(i) => f64::from(*i),
                    _ => unreachable!(),
                };
                match unit {
                    Some(u) => format!(
                        r#"<ssv:Real value="{}" unit="{}"/>"#,
                        format_double(x),
                        escape(u)
                    ),
                    None => format!(r#"<ssv:Real value="{}"/>"#, format_double(x)),
                }
            }
            (VariableKind::Integer { .. }, Value::Integer(i)) => {
                format!(r#"<ssv:Integer value="{i}"/>"#)
            }
            (VariableKind::Enumeration { declared_type, .. }, Value::String(item)) => {
                if !enumeration_items(declared_type)
                    .iter()
                    .any(|(n, _)| n == item)
                {
                    return Err(fail(
                        exp,
                        format!(
                            "instance \"{}\": \"{item}\" is not an item of {declared_type} (parameter \"{name}\")",
                            c.name
                        ),
                    ));
                }
                format!(r#"<ssv:Enumeration value="{}"/>"#, escape(item))
            }
            // An item given by its number is written by its name (ssv:Enumeration
            // holds names; a strict importer may refuse an ssv:Integer for it).
            (VariableKind::Enumeration { declared_type, .. }, Value::Integer(i)) => {
                match enumeration_items(declared_type)
                    .iter()
                    .find(|(_, v)| v == i)
                {
                    Some((item, _)) => format!(r#"<ssv:Enumeration value="{}"/>"#, escape(item)),
                    None => format!(r#"<ssv:Integer value="{i}"/>"#),
                }
            }
            (VariableKind::Boolean { .. }, Value::Boolean(b)) => {
                format!(r#"<ssv:Boolean value="{b}"/>"#)
            }
            (VariableKind::String { .. }, Value::String(t)) => {
                format!(r#"<ssv:String value="{}"/>"#, escape(t))
            }
            (_, value) => {
                return Err(fail(
                    exp,
                    format!(
                        "instance \"{}\": parameter \"{name}\" = {value:?} does not fit the FMU's variable (run \
                         cosim validate to see why)",
                        c.name
                    ),
                ));
            }
        };
        let _ = writeln!(
            s,
            r#"    <ssv:Parameter name="{}">{element}</ssv:Parameter>"#,
            escape(name)
        );
    }
    let _ = writeln!(s, "  </ssv:Parameters>");
    let _ = writeln!(s, "</ssv:ParameterSet>");
    Ok(s)
}

/// Tells apart the temporary files of exports running at once in one process.
static TEMPORARY: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);

/// Writes the archive to a temporary file beside `out`, then renames it.
fn write_archive(
    out: &Path,
    ssd: &str,
    ssvs: &[(String, String)],
    files: &[(PathBuf, String)],
) -> std::io::Result<Vec<String>> {
    let dir = out
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    std::fs::create_dir_all(dir)?;
    let tmp = dir.join(format!(
        ".{}.{}.{}.partial",
        out.file_name()
            .map_or("ssp".into(), |n| n.to_string_lossy().into_owned()),
        std::process::id(),
        TEMPORARY.fetch_add(1, std::sync::atomic::Ordering::Relaxed)
    ));
    let result = (|| {
        let file = std::fs::File::create(&tmp)?;
        let mut zip = zip::ZipWriter::new(std::io::BufWriter::new(file));
        let deflated = zip::write::SimpleFileOptions::default()
            .compression_method(zip::CompressionMethod::Deflated);
        let stored = zip::write::SimpleFileOptions::default()
            .compression_method(zip::CompressionMethod::Stored);
        let mut entries = Vec::new();
        zip.start_file("SystemStructure.ssd", deflated)?;
        zip.write_all(ssd.as_bytes())?;
        entries.push("SystemStructure.ssd".to_string());
        for (name, text) in ssvs {
            zip.start_file(name.as_str(), deflated)?;
            zip.write_all(text.as_bytes())?;
            entries.push(name.clone());
        }
        for (path, name) in files {
            if path.is_dir() {
                // An unpacked FMU: zipped into the entry.
                let mut inner = zip::ZipWriter::new(std::io::Cursor::new(Vec::new()));
                add_dir(&mut inner, path, path, deflated)?;
                let bytes = inner.finish()?.into_inner();
                zip.start_file(name.as_str(), stored)?;
                zip.write_all(&bytes)?;
            } else {
                zip.start_file(name.as_str(), stored)?;
                let mut f = std::fs::File::open(path)?;
                std::io::copy(&mut f, &mut zip)?;
            }
            entries.push(name.clone());
        }
        let mut w = zip.finish()?;
        w.flush()?;
        w.get_ref().sync_all()?;
        Ok::<_, std::io::Error>(entries)
    })();
    match result.and_then(|entries| std::fs::rename(&tmp, out).map(|()| entries)) {
        Ok(entries) => Ok(entries),
        Err(e) => {
            let _ = std::fs::remove_file(&tmp);
            Err(e)
        }
    }
}

fn add_dir<W: std::io::Write + std::io::Seek>(
    zip: &mut zip::ZipWriter<W>,
    root: &Path,
    dir: &Path,
    options: zip::write::SimpleFileOptions,
) -> std::io::Result<()> {
    let mut entries: Vec<_> = std::fs::read_dir(dir)?.collect::<Result<_, _>>()?;
    entries.sort_by_key(|e| e.file_name());
    for e in entries {
        let path = e.path();
        let rel = path
            .strip_prefix(root)
            .map_err(std::io::Error::other)?
            .to_string_lossy()
            .replace('\\', "/");
        if path.is_dir() {
            zip.add_directory(rel.as_str(), options)?;
            add_dir(zip, root, &path, options)?;
        } else {
            zip.start_file(rel.as_str(), options)?;
            let mut f = std::fs::File::open(&path)?;
            std::io::copy(&mut f, zip)?;
        }
    }
    Ok(())
}
