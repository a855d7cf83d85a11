//! An SSP read into an [`Experiment`].
//!
//! The system tree is flattened: a component at `sub/comp` becomes the instance
//! `sub-comp` (instance names may not hold dots). A component input is traced
//! back through system connectors to the component output that drives it; the
//! unit conversion and linear transformation of each connection on the way are
//! composed (one connection keeps its own conversion, gain and offset exactly).
//! Parameter values are applied lowest level first, so that a system's bindings
//! override its elements' and a later binding an earlier one, as the standard
//! says; a value given to a system connector reaches the connectors it feeds.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use cosim_core::description::{
    BaseType, BaseUnit, Causality, Initial, ModelDescription, VariableKind,
};
use cosim_core::experiment::{
    ConnectionSpec, Experiment, InstanceSpec, OrderedMap, Value, did_you_mean,
};
use serde::Deserialize;

use crate::schema::{self, parse_boolean, parse_double};
use crate::xml::{self, Document, Element, SSC, SSD, SSM, SSV};
use crate::{ANNOTATION_TYPE, SspError};

/// What [`read`] gives: the experiment and what the reader ignored on the way
/// (parameters that name no variable, a missing stop time or step), to show.
#[derive(Debug, Clone)]
pub struct Imported {
    pub experiment: Experiment,
    pub warnings: Vec<String>,
}

/// Reads an `.ssp` (unpacked into `cache_dir`), an unpacked SSP folder or an
/// `.ssd`, with every FMU's model description, into an experiment.
pub fn read(path: &Path, cache_dir: &Path) -> Result<Imported, SspError> {
    read_with_descriptions(path, cache_dir).map(|(imported, _)| imported)
}

/// [`read`], then the experiment checked against the FMUs' model descriptions as
/// a run would (names, types, units, start values, times, what to record): what
/// `cosim ssp check` reports.
pub fn check(path: &Path, cache_dir: &Path) -> Result<Imported, SspError> {
    let (imported, descriptions) = read_with_descriptions(path, cache_dir)?;
    let map: std::collections::BTreeMap<String, &ModelDescription> =
        descriptions.iter().map(|(n, md)| (n.clone(), md)).collect();
    imported
        .experiment
        .resolve(&map)
        .map_err(|e| SspError::file(path, e.to_string()))?;
    Ok(imported)
}

fn read_with_descriptions(
    path: &Path,
    cache_dir: &Path,
) -> Result<(Imported, Vec<(String, ModelDescription)>), SspError> {
    let path = std::path::absolute(path).unwrap_or_else(|_| path.to_path_buf());
    let mut unpacked = None;
    let ssd_file = if path.is_dir() {
        path.join("SystemStructure.ssd")
    } else if path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("ssd"))
    {
        path.clone()
    } else {
        let dir = cosim_core::fmu::unpack_package(
            &path,
            &cache_dir.join("ssp"),
            cosim_core::fmu::Limits::default(),
            "SystemStructure.ssd",
        )
        .map_err(|e| match e {
            cosim_core::fmu::ArchiveError::MissingModelDescription { nested, .. } => {
                SspError::file(
                    &path,
                    format!(
                        "the archive has no SystemStructure.ssd at its root{}; an .ssp is a ZIP with \
                         SystemStructure.ssd at the top",
                        nested.map(|n| format!(" (there is one at {n})")).unwrap_or_default()
                    ),
                )
            }
            other => SspError::file(&path, other.to_string()),
        })?;
        unpacked = Some(dir.clone());
        dir.join("SystemStructure.ssd")
    };
    if !ssd_file.is_file() {
        return Err(SspError::file(
            &path,
            "there is no SystemStructure.ssd in this folder; give an .ssp, an .ssd or a folder holding \
             SystemStructure.ssd",
        ));
    }
    let shown = Shown {
        archive: path.clone(),
        unpacked,
    };
    let mut doc = xml::read_file(&ssd_file).map_err(|e| shown.error(e))?;
    doc.file = shown.name(&ssd_file);
    schema::check(&doc)?;
    if !doc.root.is(SSD, "SystemStructureDescription") {
        return Err(doc.error(
            &doc.root,
            format!(
                "this is an <{}>, not a system: an .ssd's root is ssd:SystemStructureDescription (check \
                 an .ssv or .ssm with `cosim ssp check`)",
                doc.root.qname()
            ),
        ));
    }
    let base = ssd_file.parent().unwrap_or(Path::new(".")).to_path_buf();
    let mut reader = Reader {
        doc: &doc,
        shown: path.clone(),
        files: shown,
        base,
        cache_dir: cache_dir.to_path_buf(),
        nodes: Vec::new(),
        edges: Vec::new(),
        units: HashMap::new(),
        warnings: Vec::new(),
        values: Vec::new(),
    };
    let imported = reader.experiment()?;
    let descriptions = reader
        .nodes
        .into_iter()
        .filter_map(|n| Some((instance_name(&n.path), n.fmu?.2)))
        .collect();
    Ok((imported, descriptions))
}

/// How messages name the files of an SSP: inside an `.ssp`, as
/// `X.ssp!/resources/a.ssv` rather than the unpacked copy in the cache.
#[derive(Debug, Clone)]
struct Shown {
    archive: PathBuf,
    unpacked: Option<PathBuf>,
}

impl Shown {
    fn name(&self, file: &Path) -> PathBuf {
        match self
            .unpacked
            .as_deref()
            .and_then(|u| file.strip_prefix(u).ok())
        {
            Some(inside) => {
                PathBuf::from(format!("{}!/{}", self.archive.display(), inside.display()))
            }
            None => file.to_path_buf(),
        }
    }

    fn error(&self, mut e: SspError) -> SspError {
        e.file = self.name(&e.file);
        e
    }

    /// Reads and checks one of the SSP's XML files.
    fn read(&self, file: &Path) -> Result<Document, SspError> {
        let mut doc = xml::read_file(file).map_err(|e| self.error(e))?;
        doc.file = self.name(file);
        schema::check(&doc)?;
        Ok(doc)
    }
}

/// A component or system, by its path of names below the root system.
#[derive(Debug)]
struct Node<'d> {
    path: Vec<String>,
    element: &'d Element,
    /// Connector name -> its element.
    connectors: Vec<(String, &'d Element)>,
    /// For components: the FMU and its description.
    fmu: Option<(PathBuf, PathBuf, ModelDescription)>,
    /// For systems: the names of its elements.
    children: Vec<String>,
}

impl Node<'_> {
    fn is_component(&self) -> bool {
        self.fmu.is_some()
    }

    fn connector(&self, name: &str) -> Option<&Element> {
        self.connectors
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, e)| *e)
    }
}

/// A connector: its owner's path and its name.
type End = (Vec<String>, String);

/// `y = x factor + offset`.
type Affine = (f64, f64);

#[derive(Debug)]
struct Edge<'d> {
    from: End,
    to: End,
    /// Factor and offset of a LinearTransformation.
    linear: Option<(f64, f64)>,
    suppress_units: bool,
    element: &'d Element,
}

/// A value for a connector, and where it was given (file, line, column).
#[derive(Debug, Clone)]
struct Given {
    end: End,
    value: Value,
    /// The value's unit: the connector's when it has one (the value is
    /// converted to it), else the unit the value was given in.
    unit: Option<String>,
    at: SspError,
}

struct Reader<'d> {
    doc: &'d Document,
    /// The file the user named (messages about the whole SSP name it).
    shown: PathBuf,
    files: Shown,
    /// Relative URIs in the SSD start here.
    base: PathBuf,
    cache_dir: PathBuf,
    nodes: Vec<Node<'d>>,
    edges: Vec<Edge<'d>>,
    /// Unit name -> definition, from the SSD's ssc:Units.
    units: HashMap<String, BaseUnit>,
    warnings: Vec<String>,
    /// Parameter values in the order they apply (later ones win).
    values: Vec<Given>,
}

/// The annotation's settings: the experiment file's keys that SSP has no place for.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct Settings {
    name: Option<String>,
    step: Option<f64>,
    algorithm: Option<cosim_core::experiment::AlgorithmName>,
    algorithm_options: Option<cosim_core::experiment::AlgorithmOptions>,
    record: Option<cosim_core::experiment::RecordSpec>,
    #[serde(default)]
    metrics: OrderedMap<String>,
    realtime: Option<cosim_core::experiment::RealTimeSpec>,
    step_timeout: Option<f64>,
}

/// An instance's settings in its component's annotation.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct InstanceSettings {
    step: Option<f64>,
    time_scale: Option<f64>,
    hardware: Option<bool>,
    isolation: Option<cosim_core::experiment::Isolation>,
}

fn instance_name(path: &[String]) -> String {
    path.join("-")
}

fn show(path: &[String]) -> String {
    if path.is_empty() {
        "the root system".into()
    } else {
        format!("\"{}\"", path.join("."))
    }
}

fn kind_name(v: &VariableKind) -> &'static str {
    match v {
        VariableKind::Real { .. } => "Real",
        VariableKind::Integer { .. } => "Integer",
        VariableKind::Boolean { .. } => "Boolean",
        VariableKind::String { .. } => "String",
        VariableKind::Enumeration { .. } => "Enumeration",
    }
}

fn causality_kind(c: Causality) -> &'static str {
    match c {
        Causality::Input => "input",
        Causality::Output => "output",
        Causality::Parameter => "parameter",
        Causality::CalculatedParameter => "calculatedParameter",
        Causality::Local => "local",
        Causality::Independent => "independent",
    }
}

impl<'d> Reader<'d> {
    fn err(&self, e: &Element, message: impl Into<String>) -> SspError {
        self.doc.error(e, message)
    }

    fn experiment(&mut self) -> Result<Imported, SspError> {
        let root = &self.doc.root;
        if let Some(units) = root.child(SSD, "Units") {
            self.units = units_of(units);
        }
        let system = root
            .child(SSD, "System")
            .expect("the schema check requires one ssd:System");
        self.system(system, Vec::new())?;
        self.check_edges()?;

        // Times and the settings.
        let mut settings = Settings::default();
        let mut start = 0.0;
        let mut stop = None;
        if let Some(de) = root.child(SSD, "DefaultExperiment") {
            if let Some(t) = de.attr("startTime") {
                start = parse_double(t.trim()).unwrap_or(0.0);
            }
            stop = de.attr("stopTime").and_then(|t| parse_double(t.trim()));
            if let Some(a) = self.our_annotation(de.child(SSD, "Annotations")) {
                settings = self.settings(a)?;
            }
        }
        let oms_step = self.oms_step(system);
        let times_at = root.child(SSD, "DefaultExperiment").unwrap_or(root);
        let stop = match stop {
            Some(s) => s,
            None => {
                self.warnings.push(format!(
                    "{}: the SSD gives no stop time (ssd:DefaultExperiment stopTime); using start + 1 s (set \
                     another with --set stop=...)",
                    self.shown.display()
                ));
                start + 1.0
            }
        };
        if !(start.is_finite() && stop.is_finite() && stop > start) {
            return Err(self.err(
                times_at,
                format!(
                    "startTime {start} and stopTime {stop}: a run needs finite times with stopTime after startTime"
                ),
            ));
        }
        let step = match settings.step.or(oms_step) {
            Some(step) => {
                if let Err(why) = cosim_core::time::TimeGrid::new(start, stop, step) {
                    return Err(self.err(
                        times_at,
                        format!("the communication step {step} s does not fit: {why}"),
                    ));
                }
                step
            }
            None => {
                // A thousand steps, on the master's nanosecond grid; the whole span
                // in one step if a thousandth is not a whole number of ns.
                let span = stop - start;
                let ns = ((span * 1e9 / 1000.0).round()).max(1.0);
                let step = [ns / 1e9, span]
                    .into_iter()
                    .find(|&h| cosim_core::time::TimeGrid::new(start, stop, h).is_ok())
                    .ok_or_else(|| {
                        self.err(
                            times_at,
                            format!(
                                "the span from {start} s to {stop} s is not a whole number of nanoseconds, the \
                                 master's clock; give times on it"
                            ),
                        )
                    })?;
                self.warnings.push(format!(
                    "{}: the SSD gives no communication step (SSP 1.0 has no place for it); using {step} s \
                     (set another with --set step=...)",
                    self.shown.display()
                ));
                step
            }
        };
        let name = settings
            .name
            .clone()
            .or_else(|| root.attr("name").map(str::to_string));
        let mut exp = Experiment::new(start, stop, step).from_file(&self.shown);
        if let Some(name) = &name {
            exp = exp.named(name);
        }
        if let Some(a) = settings.algorithm {
            exp = exp.algorithm(a);
        }
        if let Some(o) = settings.algorithm_options.take() {
            exp = exp.algorithm_options(o);
        }
        exp.record = settings.record.take();
        exp.metrics = std::mem::take(&mut settings.metrics);
        exp.realtime = settings.realtime.take();
        exp.step_timeout = settings.step_timeout;

        // Instances, in document order.
        for node in self.nodes.iter().filter(|n| n.is_component()) {
            let (fmu, _, _) = node.fmu.as_ref().expect("a component");
            let mut spec = InstanceSpec::fmu(fmu.as_path());
            if let Some(a) = self.our_annotation(node.element.child(SSD, "Annotations")) {
                let s: InstanceSettings = self.toml(a)?;
                if let Some(step) = s.step {
                    spec = spec.step(step);
                }
                if let Some(scale) = s.time_scale {
                    spec = spec.time_scale(scale);
                }
                if let Some(h) = s.hardware {
                    spec = spec.hardware(h);
                }
                if let Some(i) = s.isolation {
                    spec = spec.isolation(i);
                }
            }
            let name = instance_name(&node.path);
            if exp.instances.get(&name).is_some() {
                return Err(self.err(
                    node.element,
                    format!(
                        "two components flatten to the instance name \"{name}\" (nested names are joined with \
                         '-'); rename one"
                    ),
                ));
            }
            exp = exp.instance(&name, spec);
        }
        if exp.instances.is_empty() {
            return Err(self.err(
                system,
                "the system has no components (ssd:Component with an FMU); there is nothing to simulate",
            ));
        }

        // Connections: every component input traced to its source.
        let mut connections = Vec::new();
        for k in 0..self.nodes.len() {
            if !self.nodes[k].is_component() {
                continue;
            }
            let names: Vec<String> = self.nodes[k]
                .connectors
                .iter()
                .map(|(n, _)| n.clone())
                .collect();
            for c in names {
                let end: End = (self.nodes[k].path.clone(), c.clone());
                if let Some(spec) = self.trace(&end)? {
                    connections.push(spec);
                }
            }
        }
        for c in connections {
            exp = exp.connection(c);
        }

        // Parameters.
        self.bindings(system, &[])?;
        self.propagate_system_values()?;
        let values = std::mem::take(&mut self.values);
        for g in values {
            let node = self.node(&g.end.0).expect("values are for known elements");
            let (_, _, md) = node.fmu.as_ref().expect("values reach components");
            let v = md.variable(&g.end.1).expect("checked when given");
            let value = self.convert_value(&g, v, md)?;
            let name = instance_name(&g.end.0);
            let spec = exp
                .instances
                .get_mut(&name)
                .expect("every component is an instance");
            spec.parameters.insert(g.end.1.clone(), value);
        }
        for w in &self.warnings {
            tracing::warn!("{w}");
        }
        Ok(Imported {
            experiment: exp,
            warnings: std::mem::take(&mut self.warnings),
        })
    }

    /// Reads a system and everything in it into `nodes`.
    fn system(&mut self, s: &'d Element, path: Vec<String>) -> Result<(), SspError> {
        let connectors = self.connectors(s)?;
        let index = self.nodes.len();
        self.nodes.push(Node {
            path: path.clone(),
            element: s,
            connectors,
            fmu: None,
            children: Vec::new(),
        });
        let mut children: Vec<String> = Vec::new();
        if let Some(elements) = s.child(SSD, "Elements") {
            for e in &elements.children {
                let name = e.attr("name").unwrap_or_default().to_string();
                if children.contains(&name) {
                    return Err(self.err(
                        e,
                        format!(
                            "a second element named \"{name}\" in {}; element names are unique within a system",
                            show(&path)
                        ),
                    ));
                }
                let valid = !name.is_empty()
                    && name
                        .chars()
                        .all(|c| c.is_alphanumeric() || c == '_' || c == '-');
                if !valid {
                    return Err(self.err(
                        e,
                        format!(
                            "element name \"{name}\": this master names an instance after its element, and \
                             instance names take letters, digits, '_' and '-' only (a dot would start a \
                             variable's name); rename the element"
                        ),
                    ));
                }
                children.push(name.clone());
                let mut sub = path.clone();
                sub.push(name.clone());
                match e.name.as_str() {
                    "Component" => self.component(e, sub)?,
                    "System" => self.system(e, sub)?,
                    _ => {
                        return Err(self.err(
                            e,
                            format!(
                                "ssd:SignalDictionaryReference \"{name}\": signal dictionaries are not supported by \
                                 this master; connect the components directly"
                            ),
                        ));
                    }
                }
            }
        }
        self.nodes[index].children = children.clone();
        if let Some(d) = s.child(SSD, "SignalDictionaries") {
            return Err(self.err(
                d,
                "ssd:SignalDictionaries are not supported by this master; connect the components directly",
            ));
        }
        if let Some(cs) = s.child(SSD, "Connections") {
            for c in cs.children(SSD, "Connection") {
                let end = |element: Option<&str>, connector: &str| -> Result<End, SspError> {
                    let mut p = path.clone();
                    if let Some(el) = element {
                        if !children.iter().any(|n| n == el) {
                            return Err(self.err(
                                c,
                                format!(
                                    "the connection names the element \"{el}\", which {} does not have{}",
                                    show(&path),
                                    did_you_mean(el, children.iter().map(String::as_str))
                                ),
                            ));
                        }
                        p.push(el.to_string());
                    }
                    Ok((p, connector.to_string()))
                };
                let from = end(
                    c.attr("startElement"),
                    c.attr("startConnector").unwrap_or_default(),
                )?;
                let to = end(
                    c.attr("endElement"),
                    c.attr("endConnector").unwrap_or_default(),
                )?;
                let mut transformation = None;
                for t in &c.children {
                    match (t.ns.as_str(), t.name.as_str()) {
                        (SSC, "LinearTransformation") => {
                            let (f, o) = linear(t);
                            if !(f.is_finite() && o.is_finite()) {
                                return Err(self.err(
                                    t,
                                    "the LinearTransformation's factor and offset must be finite numbers",
                                ));
                            }
                            transformation = Some((f, o));
                        }
                        (SSC, n) if n.ends_with("MappingTransformation") => {
                            return Err(self.err(
                                t,
                                format!(
                                    "ssc:{n} on a connection is not supported: this master transforms only Real \
                                     values (gain and offset); map the values inside a component instead"
                                ),
                            ));
                        }
                        _ => {}
                    }
                }
                let suppress_units = c
                    .attr("suppressUnitConversion")
                    .and_then(|v| parse_boolean(v.trim()))
                    .unwrap_or(false);
                // Start and end do not say which way values flow (the standard):
                // the connectors' kinds do. A system's own inputs and parameters
                // give values to its elements, its outputs take them; an element's
                // outputs give, its inputs and parameters take.
                let gives = |end: &End| -> Option<bool> {
                    let kind = self.node(&end.0)?.connector(&end.1)?.attr("kind")?;
                    Some(match (end.0 == path, kind) {
                        (true, k) => matches!(k, "input" | "parameter"),
                        (false, k) => matches!(k, "output" | "calculatedParameter"),
                    })
                };
                let (from, to) = match (gives(&from), gives(&to)) {
                    (Some(false), Some(true)) => (to, from),
                    (Some(a), Some(b)) if a == b => {
                        return Err(self.err(
                            c,
                            format!(
                                "the connection joins connector \"{}\" of {} and connector \"{}\" of {}, which \
                                 both {} values (by their kinds); a connection joins a connector that gives values \
                                 to one that takes them",
                                from.1,
                                show(&from.0),
                                to.1,
                                show(&to.0),
                                if a { "give" } else { "take" }
                            ),
                        ));
                    }
                    _ => (from, to),
                };
                self.edges.push(Edge {
                    from,
                    to,
                    linear: transformation,
                    suppress_units,
                    element: c,
                });
            }
        }
        Ok(())
    }

    fn connectors(&self, e: &'d Element) -> Result<Vec<(String, &'d Element)>, SspError> {
        let mut out: Vec<(String, &'d Element)> = Vec::new();
        if let Some(cs) = e.child(SSD, "Connectors") {
            for c in cs.children(SSD, "Connector") {
                let name = c.attr("name").unwrap_or_default().to_string();
                if c.attr("kind") == Some("inout") {
                    return Err(self.err(
                        c,
                        format!(
                            "connector \"{name}\" has kind=\"inout\", which the standard gives signal dictionary \
                             references only; use input, output or parameter"
                        ),
                    ));
                }
                if out.iter().any(|(n, _)| *n == name) {
                    return Err(self.err(
                        c,
                        format!("a second connector named \"{name}\"; connector names are unique per element"),
                    ));
                }
                out.push((name, c));
            }
        }
        Ok(out)
    }

    /// Resolves a URI of the SSD (relative to it, or file:) to a path.
    fn resolve_uri(&self, e: &Element, uri: &str, base: &Path) -> Result<PathBuf, SspError> {
        let uri = uri.trim();
        if let Some(scheme) = uri.split_once(':').map(|(s, _)| s).filter(|s| {
            s.len() > 1
                && s.chars()
                    .all(|c| c.is_ascii_alphanumeric() || "+-.".contains(c))
        }) {
            if scheme.eq_ignore_ascii_case("file") {
                let rest = &uri[5..];
                let Some(authority_and_path) = rest.strip_prefix("//") else {
                    // file:path (no authority): a path, relative to the base when not absolute.
                    return Ok(base.join(percent_decode(rest)));
                };
                let (host, path) = match authority_and_path.find('/') {
                    Some(k) => authority_and_path.split_at(k),
                    None => (authority_and_path, ""),
                };
                if !(host.is_empty() || host.eq_ignore_ascii_case("localhost")) {
                    return Err(self.err(
                        e,
                        format!(
                            "\"{uri}\" names the host \"{host}\": only local files (file:///path) are read"
                        ),
                    ));
                }
                return Ok(PathBuf::from(percent_decode(path)));
            }
            return Err(self.err(
                e,
                format!(
                    "\"{uri}\": {scheme}: URIs are not fetched by this master (no network access during a run); \
                     put the file in the SSP's resources/ and refer to it relatively"
                ),
            ));
        }
        if uri.starts_with('/') {
            return Ok(PathBuf::from(percent_decode(uri)));
        }
        Ok(base.join(percent_decode(uri)))
    }

    fn component(&mut self, e: &'d Element, path: Vec<String>) -> Result<(), SspError> {
        let name = e.attr("name").unwrap_or_default();
        let kind = e.attr("type").unwrap_or("application/x-fmu-sharedlibrary");
        if kind != "application/x-fmu-sharedlibrary" {
            let why = match kind {
                "application/x-ssp-definition" | "application/x-ssp-package" => {
                    "a component that is itself an SSD/SSP is not supported; put its system into this SSD as an \
                     ssd:System"
                }
                _ => "only FMUs (application/x-fmu-sharedlibrary) can be components here",
            };
            return Err(self.err(
                e,
                format!("component \"{name}\" has type=\"{kind}\": {why}"),
            ));
        }
        if e.attr("implementation") == Some("ModelExchange") {
            return Err(self.err(
                e,
                format!(
                    "component \"{name}\" asks for implementation=\"ModelExchange\"; this master runs FMUs for \
                     co-simulation: use CoSimulation (or any) and an FMU that supports it"
                ),
            ));
        }
        let source = e.attr("source").unwrap_or_default();
        let fmu = self.resolve_uri(e, source, &self.base.clone())?;
        if !fmu.exists() {
            return Err(self.err(
                e,
                format!(
                    "component \"{name}\": its FMU \"{source}\" is not there ({}); SSPs carry their FMUs in \
                     resources/",
                    self.files.name(&fmu).display()
                ),
            ));
        }
        let (dir, md) = cosim_core::fmu::load_description(&fmu, &self.cache_dir)
            .map_err(|err| self.err(e, format!("component \"{name}\": {err}")))?;
        let connectors = self.connectors(e)?;
        self.nodes.push(Node {
            path,
            element: e,
            connectors,
            fmu: Some((fmu, dir, md)),
            children: Vec::new(),
        });
        // Before the connections, which read the connectors' kinds.
        self.check_connectors(self.nodes.len() - 1)
    }

    fn node(&self, path: &[String]) -> Option<&Node<'d>> {
        self.nodes.iter().find(|n| n.path == path)
    }

    /// A component's connectors against its FMU: names, kinds and types.
    fn check_connectors(&self, k: usize) -> Result<(), SspError> {
        let node = &self.nodes[k];
        let Some((_, _, md)) = &node.fmu else {
            return Ok(());
        };
        for (name, c) in &node.connectors {
            let Some(v) = md.variable(name) else {
                return Err(self.err(
                    c,
                    format!(
                        "connector \"{name}\" of component {}: the FMU has no variable of that name{}",
                        show(&node.path),
                        did_you_mean(name, md.variables.iter().map(|v| v.name.as_str()))
                    ),
                ));
            };
            let kind = c.attr("kind").unwrap_or_default();
            let ok = match kind {
                "input" => v.causality == Causality::Input,
                "output" => v.causality == Causality::Output,
                "parameter" => v.causality == Causality::Parameter,
                "calculatedParameter" => v.causality == Causality::CalculatedParameter,
                _ => false,
            };
            if !ok {
                return Err(self.err(
                    c,
                    format!(
                        "connector \"{name}\" of component {} has kind=\"{kind}\", but the FMU's variable is {}; \
                         the kind must match the causality (FMI 2.0)",
                        show(&node.path),
                        causality_kind(v.causality)
                    ),
                ));
            }
            if let Some(t) = c.children.iter().find(|t| t.ns == SSC) {
                let matches = match t.name.as_str() {
                    "Real" => matches!(v.kind, VariableKind::Real { .. }),
                    "Integer" => matches!(v.kind, VariableKind::Integer { .. }),
                    "Boolean" => matches!(v.kind, VariableKind::Boolean { .. }),
                    "String" => matches!(v.kind, VariableKind::String { .. }),
                    "Enumeration" => matches!(v.kind, VariableKind::Enumeration { .. }),
                    _ => false,
                };
                if !matches {
                    return Err(self.err(
                        t,
                        format!(
                            "connector \"{name}\" of component {} is declared ssc:{}, but the FMU's variable is {}",
                            show(&node.path),
                            t.name,
                            kind_name(&v.kind)
                        ),
                    ));
                }
                // A component's connector is its variable: a unit the variable
                // does not have would convert values that are not in it.
                if let (Some(declared), Some(own)) = (t.attr("unit"), v.kind.unit())
                    && declared != own
                {
                    return Err(self.err(
                        t,
                        format!(
                            "connector \"{name}\" of component {} says unit=\"{declared}\", but the FMU's variable \
                             is in \"{own}\"; a component's connector has its variable's unit (convert on the \
                             connection instead)",
                            show(&node.path)
                        ),
                    ));
                }
            }
        }
        Ok(())
    }

    /// Every connection's ends are declared connectors of their elements.
    fn check_edges(&self) -> Result<(), SspError> {
        for e in &self.edges {
            for (end, which) in [(&e.from, "starts"), (&e.to, "ends")] {
                let node = self
                    .node(&end.0)
                    .expect("edge ends are checked against the elements");
                if node.connector(&end.1).is_none() {
                    return Err(self.err(
                        e.element,
                        format!(
                            "the connection {which} at connector \"{}\" of {}, which it does not declare{}; every \
                             connector a connection uses needs an ssd:Connector",
                            end.1,
                            show(&end.0),
                            did_you_mean(&end.1, node.connectors.iter().map(|(n, _)| n.as_str()))
                        ),
                    ));
                }
            }
        }
        Ok(())
    }

    /// The declared unit of a connector: its ssc:Real unit, else its variable's.
    fn unit_of(&self, end: &End) -> Option<String> {
        let node = self.node(&end.0)?;
        if let Some(u) = node
            .connector(&end.1)
            .and_then(|c| c.child(SSC, "Real"))
            .and_then(|r| r.attr("unit"))
        {
            return Some(u.to_string());
        }
        let (_, _, md) = node.fmu.as_ref()?;
        md.variable(&end.1)?.kind.unit().map(str::to_string)
    }

    /// A unit's definition: the SSD's, else any FMU's that declares it.
    fn unit_definition(&self, unit: &str) -> Option<BaseUnit> {
        if let Some(b) = self.units.get(unit) {
            return Some(*b);
        }
        self.nodes
            .iter()
            .filter_map(|n| n.fmu.as_ref())
            .find_map(|(_, _, md)| md.unit(unit).and_then(|u| u.base_unit))
    }

    /// The conversion from unit `a` to unit `b`: `y = x factor + offset`.
    fn conversion(&self, a: &str, b: &str) -> Result<(f64, f64), String> {
        self.conversion_in(a, b, &HashMap::new())
    }

    /// [`Self::conversion`] with the definitions in `local` (a parameter set's)
    /// taking precedence.
    fn conversion_in(
        &self,
        a: &str,
        b: &str,
        local: &HashMap<String, BaseUnit>,
    ) -> Result<(f64, f64), String> {
        let def = |u: &str| local.get(u).copied().or_else(|| self.unit_definition(u));
        let (Some(ua), Some(ub)) = (def(a), def(b)) else {
            return Err(format!(
                "the units differ (\"{a}\" and \"{b}\") and neither the SSD's ssc:Units nor the FMUs define \
                 {}; define them (ssc:Unit with ssc:BaseUnit) or set suppressUnitConversion=\"true\" with a \
                 LinearTransformation",
                if self.unit_definition(a).is_none() {
                    a
                } else {
                    b
                }
            ));
        };
        let dims = |u: &BaseUnit| [u.kg, u.m, u.s, u.a, u.k, u.mol, u.cd, u.rad];
        if dims(&ua) != dims(&ub) {
            return Err(format!(
                "the units \"{a}\" and \"{b}\" measure different quantities (their SI base units differ); \
                 connect matching quantities or set suppressUnitConversion=\"true\" with a LinearTransformation"
            ));
        }
        let f = |x: f64| if x == 0.0 { 1.0 } else { x };
        let factor = f(ua.factor) / f(ub.factor);
        let offset = (ua.offset - ub.offset) / f(ub.factor);
        if !(factor.is_finite() && offset.is_finite()) {
            return Err(format!(
                "the definitions of \"{a}\" and \"{b}\" give the conversion x {factor} + {offset}, which is not \
                 finite; check their ssc:BaseUnit factor and offset"
            ));
        }
        Ok((factor, offset))
    }

    /// The connection that drives component connector `end`, traced back through
    /// system connectors; `None` when nothing drives it.
    fn trace(&self, end: &End) -> Result<Option<ConnectionSpec>, SspError> {
        let mut chain: Vec<&Edge<'d>> = Vec::new();
        let mut at = end.clone();
        loop {
            let incoming: Vec<&Edge<'d>> = self.edges.iter().filter(|e| e.to == at).collect();
            match incoming.as_slice() {
                [] => return Ok(None),
                [e] => {
                    if chain.len() > self.edges.len() {
                        return Err(self.err(
                            e.element,
                            "the connections form a loop through system connectors",
                        ));
                    }
                    chain.push(e);
                    let source = self.node(&e.from.0);
                    match source {
                        Some(n) if n.is_component() => {
                            at = e.from.clone();
                            break;
                        }
                        Some(n) => {
                            if n.connector(&e.from.1).is_none() {
                                return Err(self.err(
                                    e.element,
                                    format!(
                                        "the connection starts at connector \"{}\" of {}, which has no such connector",
                                        e.from.1,
                                        show(&n.path)
                                    ),
                                ));
                            }
                            at = e.from.clone();
                        }
                        None => unreachable!("edge ends are checked against the elements"),
                    }
                }
                [a, b, ..] => {
                    return Err(self.err(
                        b.element,
                        format!(
                            "connector \"{}\" of {} is driven twice: by this connection and by the one at line {}, \
                             column {}; a connector takes one value",
                            at.1,
                            show(&at.0),
                            a.element.line,
                            a.element.column
                        ),
                    ));
                }
            }
        }
        chain.reverse(); // source first
        let first = chain[0];
        let last = *chain.last().expect("one edge at least");
        let src_node = self.node(&at.0).expect("a component");
        let dst_node = self.node(&end.0).expect("a component");
        let (_, _, src_md) = src_node.fmu.as_ref().expect("a component");
        let (_, _, dst_md) = dst_node.fmu.as_ref().expect("a component");
        let Some(sv) = src_md.variable(&at.1) else {
            return Err(self.err(
                first.element,
                format!(
                    "the connection starts at \"{}\" of component {}, which is not one of its connectors{}",
                    at.1,
                    show(&at.0),
                    did_you_mean(&at.1, src_node.connectors.iter().map(|(n, _)| n.as_str()))
                ),
            ));
        };
        let dv = dst_md
            .variable(&end.1)
            .expect("connector names are checked");
        if sv.causality != Causality::Output {
            return Err(self.err(
                first.element,
                format!(
                    "the connection starts at \"{}\" of component {}, which is {}; a connection runs from an output",
                    at.1,
                    show(&at.0),
                    causality_kind(sv.causality)
                ),
            ));
        }
        if dv.causality != Causality::Input {
            let hint = if dv.causality == Causality::Parameter {
                "; parameters are given values through ssd:ParameterBindings, not connections from outputs"
            } else {
                ""
            };
            return Err(self.err(
                last.element,
                format!(
                    "the connection ends at \"{}\" of component {}, which is {}; a connection drives an input{hint}",
                    end.1,
                    show(&end.0),
                    causality_kind(dv.causality)
                ),
            ));
        }
        if sv.kind.base_type() != dv.kind.base_type() || sv.kind.base_type() == BaseType::String {
            return Err(self.err(
                last.element,
                format!(
                    "the connection from \"{}\" of {} ({}) to \"{}\" of {} ({}): {}",
                    at.1,
                    show(&at.0),
                    kind_name(&sv.kind),
                    end.1,
                    show(&end.0),
                    kind_name(&dv.kind),
                    if sv.kind.base_type() == BaseType::String {
                        "String variables cannot be connected (FMI 2.0 co-simulation exchanges Real, Integer \
                         and Boolean values); set the string as a parameter"
                    } else {
                        "the types differ; connect variables of the same type"
                    }
                ),
            ));
        }
        let real = sv.kind.base_type() == BaseType::Real;
        // Each stage: unit conversion, then linear transformation. A system
        // connector without a unit carries the unit of what feeds it.
        let mut unit = self.unit_of(&at);
        let mut stages: Vec<(Option<Affine>, Option<Affine>)> = Vec::new();
        for e in &chain {
            let to_is_system = self.node(&e.to.0).is_some_and(|n| !n.is_component());
            let to_unit = self
                .unit_of(&e.to)
                .or_else(|| if to_is_system { unit.clone() } else { None });
            let conversion = if e.suppress_units || !real {
                None
            } else {
                match (&unit, &to_unit) {
                    (Some(a), Some(b)) if a != b => Some(
                        self.conversion(a, b)
                            .map_err(|why| self.err(e.element, why))?,
                    ),
                    _ => None,
                }
            };
            unit = to_unit;
            if e.linear.is_some() && !real {
                return Err(self.err(
                    e.element,
                    format!(
                        "a LinearTransformation on a connection of {} values; this master transforms Real values only",
                        sv.kind.base_type().name()
                    ),
                ));
            }
            stages.push((conversion, e.linear));
        }
        let active: Vec<_> = stages
            .iter()
            .filter(|(c, l)| c.is_some() || l.is_some())
            .collect();
        let from = format!("{}.{}", instance_name(&at.0), at.1);
        let to = format!("{}.{}", instance_name(&end.0), end.1);
        let mut spec = ConnectionSpec::new(&from, &to);
        match active.as_slice() {
            [] => {}
            [(c, l)] => {
                if let Some((f, o)) = c {
                    spec = spec.conversion(*f, *o);
                }
                if let Some((g, o)) = l {
                    spec = spec.gain(*g).offset(*o);
                }
            }
            _ => {
                // Through several transforming connections: one affine map.
                let (mut a, mut b) = (1.0, 0.0);
                for (c, l) in &stages {
                    for (f, o) in c.iter().chain(l.iter()) {
                        a *= f;
                        b = b * f + o;
                    }
                }
                spec = spec.gain(a).offset(b);
            }
        }
        // The two variables' units differ and the SSD says how to map them
        // (suppressed conversions, a composed chain): an identity conversion tells
        // the master the mapping is meant, and leaves the numbers as they are
        // (it applies x * (1 * gain) + (0 * gain + offset)).
        if spec.conversion.is_none()
            && let (Some(a), Some(b)) = (sv.kind.unit(), dv.kind.unit())
            && a != b
        {
            spec = spec.conversion(1.0, 0.0);
        }
        Ok(Some(spec))
    }

    /// The annotation of our type among `annotations`, if any.
    fn our_annotation(&self, annotations: Option<&'d Element>) -> Option<&'d Element> {
        annotations?
            .children(SSC, "Annotation")
            .find(|a| a.attr("type") == Some(ANNOTATION_TYPE))
    }

    /// The step size of OMSimulator's annotation, when it has one.
    fn oms_step(&self, system: &Element) -> Option<f64> {
        let annotations = system.child(SSD, "Annotations")?;
        let a = annotations
            .children(SSC, "Annotation")
            .find(|a| a.attr("type") == Some("org.openmodelica"))?;
        fn find<'a>(e: &'a Element, name: &str) -> Option<&'a Element> {
            if e.name == name {
                return Some(e);
            }
            e.children.iter().find_map(|c| find(c, name))
        }
        let master = find(a, "FixedStepMaster")?;
        parse_double(master.attr("stepSize")?.trim())
    }

    fn toml<T: for<'de> Deserialize<'de>>(&self, a: &Element) -> Result<T, SspError> {
        let holder = a.children.first().unwrap_or(a);
        let text = &holder.text;
        toml::from_str(text).map_err(|e| {
            // Lines of the text, counted from where the text starts.
            let (line, column) = e
                .span()
                .map(|span| {
                    let before = text.get(..span.start).unwrap_or(text);
                    let line = before.matches('\n').count();
                    let column = before.rsplit('\n').next().map_or(0, |l| l.chars().count());
                    let (l0, c0) = holder.text_at;
                    (l0 + line, if line == 0 { c0 + column } else { column + 1 })
                })
                .unwrap_or(holder.text_at);
            SspError::at(
                &self.doc.file,
                line,
                column,
                format!(
                    "in the {ANNOTATION_TYPE} annotation (the experiment file's keys, as TOML): {}",
                    e.message()
                ),
            )
        })
    }

    fn settings(&self, a: &Element) -> Result<Settings, SspError> {
        self.toml(a)
    }

    // --- parameters --------------------------------------------------------

    /// Applies the parameter bindings of `e` (at `path`) and, first, of
    /// everything below it: higher levels override lower ones.
    fn bindings(&mut self, e: &'d Element, path: &[String]) -> Result<(), SspError> {
        if e.is(SSD, "System")
            && let Some(elements) = e.child(SSD, "Elements")
        {
            for c in &elements.children {
                let mut sub = path.to_vec();
                sub.push(c.attr("name").unwrap_or_default().to_string());
                self.bindings(c, &sub)?;
            }
        }
        let Some(bs) = e.child(SSD, "ParameterBindings") else {
            return Ok(());
        };
        for b in bs.children(SSD, "ParameterBinding") {
            self.binding(b, path)?;
        }
        Ok(())
    }

    fn binding(&mut self, b: &'d Element, path: &[String]) -> Result<(), SspError> {
        let kind = b.attr("type").unwrap_or("application/x-ssp-parameter-set");
        if kind != "application/x-ssp-parameter-set" {
            return Err(self.err(
                b,
                format!(
                    "parameter binding of type \"{kind}\": only SSP parameter sets \
                     (application/x-ssp-parameter-set, .ssv) are read"
                ),
            ));
        }
        let base = self.binding_base(b, path)?;
        let inline = b.child(SSD, "ParameterValues");
        let (values_doc, set): (Document, Element) = match (b.attr("source"), inline) {
            (Some(_), Some(v)) => {
                return Err(self.err(
                    v,
                    "the binding has both a source and inline ssd:ParameterValues; give one of them",
                ));
            }
            (Some(source), None) => {
                let file = self.resolve_uri(b, source, &base)?;
                let doc = self
                    .files
                    .read(&file)
                    .map_err(|e| self.unreadable(b, source, e))?;
                if !doc.root.is(SSV, "ParameterSet") {
                    return Err(doc.error(
                        &doc.root,
                        format!(
                            "a parameter binding's source must be an ssv:ParameterSet, not <{}>",
                            doc.root.qname()
                        ),
                    ));
                }
                let root = doc.root.clone();
                (doc, root)
            }
            (None, Some(v)) => match v.child(SSV, "ParameterSet") {
                Some(set) => (self.doc.clone(), set.clone()),
                None => return Ok(()),
            },
            (None, None) => {
                return Err(self.err(
                    b,
                    "the binding has neither a source nor inline ssd:ParameterValues; give one of them",
                ));
            }
        };
        let mapping = self.mapping(b, path)?;
        let prefix = b.attr("prefix").unwrap_or_default();
        // The values' units are the parameter set's own first (the standard).
        let local = set.child(SSV, "Units").map(units_of).unwrap_or_default();
        let parameters = set
            .child(SSV, "Parameters")
            .expect("the schema check requires ssv:Parameters");
        for p in parameters.children(SSV, "Parameter") {
            let name = format!("{prefix}{}", p.attr("name").unwrap_or_default());
            let at = values_doc.error(p, "");
            let value_el = p
                .children
                .iter()
                .find(|c| c.ns == SSV)
                .expect("the schema check requires a value");
            let (value, unit) = match parse_ssv_value(value_el) {
                Ok(v) => v,
                Err(why) => return Err(values_doc.error(value_el, why)),
            };
            // The mapping's entries for this name (several: one value for several
            // targets), else the name itself.
            let mut targets: Vec<(String, Option<&Element>, bool)> = Vec::new();
            if let Some((entries, _)) = &mapping {
                for m in entries
                    .iter()
                    .filter(|m| m.attr("source") == Some(name.as_str()))
                {
                    targets.push((
                        m.attr("target").unwrap_or_default().to_string(),
                        m.children.iter().find(|c| c.ns == SSC),
                        m.attr("suppressUnitConversion")
                            .and_then(|v| parse_boolean(v.trim()))
                            .unwrap_or(false),
                    ));
                }
            }
            if targets.is_empty() {
                targets.push((name.clone(), None, false));
            }
            for (target, transformation, suppress_units) in targets {
                let Some(end) = self.resolve_name(path, &target) else {
                    self.warnings.push(format!(
                        "{}:{}:{}: parameter \"{target}\" names no variable of {} (the standard says to ignore it)",
                        values_doc.file.display(),
                        p.line,
                        p.column,
                        show(path)
                    ));
                    continue;
                };
                // Converted to the target's unit first, then transformed (the
                // standard's order for a mapping's transformation).
                let mut value = value.clone();
                let target_unit = self.unit_of(&end);
                if let (Value::Real(x), Some(from), false) = (&value, &unit, suppress_units)
                    && let Some(to) = &target_unit
                    && from != to
                {
                    let (f, o) = self
                        .conversion_in(from, to, &local)
                        .map_err(|why| values_doc.error(value_el, why))?;
                    value = Value::Real(x * f + o);
                }
                let value_unit = target_unit.or_else(|| unit.clone());
                if let Some(t) = transformation {
                    let mdoc = &mapping.as_ref().expect("entries come from a mapping").1;
                    value = map_value(t, value).map_err(|why| mdoc.error(t, why))?;
                }
                self.values.push(Given {
                    end,
                    value,
                    unit: value_unit,
                    at: at.clone(),
                });
            }
        }
        Ok(())
    }

    /// A referenced file that could not be read: at the referring element when
    /// the error has no place in the file itself.
    fn unreadable(&self, at: &Element, source: &str, e: SspError) -> SspError {
        if e.position.is_some() {
            return e;
        }
        self.err(
            at,
            format!(
                "its source \"{source}\" ({}): {}",
                e.file.display(),
                e.message
            ),
        )
    }

    /// Where a binding's relative sources start.
    fn binding_base(&self, b: &Element, path: &[String]) -> Result<PathBuf, SspError> {
        if b.attr("sourceBase") == Some("component") {
            let node = self
                .node(path)
                .filter(|n| n.is_component())
                .ok_or_else(|| {
                    self.err(
                        b,
                        "sourceBase=\"component\" applies to bindings of components only",
                    )
                })?;
            let (_, dir, _) = node.fmu.as_ref().expect("a component");
            return Ok(dir.clone());
        }
        Ok(self.base.clone())
    }

    /// A binding's mapping entries and the document they are in.
    fn mapping(
        &self,
        b: &Element,
        path: &[String],
    ) -> Result<Option<(Vec<Element>, Document)>, SspError> {
        let Some(m) = b.child(SSD, "ParameterMapping") else {
            return Ok(None);
        };
        let kind = m
            .attr("type")
            .unwrap_or("application/x-ssp-parameter-mapping");
        if kind != "application/x-ssp-parameter-mapping" {
            return Err(self.err(
                m,
                format!("parameter mapping of type \"{kind}\": only SSP parameter mappings (.ssm) are read"),
            ));
        }
        let mapping_base = if m.attr("sourceBase") == Some("component") {
            self.binding_base(m, path)?
        } else {
            self.base.clone()
        };
        let (doc, root) = match (m.attr("source"), m.child(SSM, "ParameterMapping")) {
            (Some(source), None) => {
                let file = self.resolve_uri(m, source, &mapping_base)?;
                let doc = self
                    .files
                    .read(&file)
                    .map_err(|e| self.unreadable(m, source, e))?;
                if !doc.root.is(SSM, "ParameterMapping") {
                    return Err(doc.error(
                        &doc.root,
                        format!("a parameter mapping's source must be an ssm:ParameterMapping, not <{}>", doc.root.qname()),
                    ));
                }
                let root = doc.root.clone();
                (doc, root)
            }
            (None, Some(inline)) => (self.doc.clone(), inline.clone()),
            (Some(_), Some(_)) => {
                return Err(self.err(
                    m,
                    "the mapping has both a source and inline contents; give one",
                ));
            }
            (None, None) => return Ok(None),
        };
        let entries = root.children(SSM, "MappingEntry").cloned().collect();
        Ok(Some((entries, doc)))
    }

    /// A hierarchical name within the element at `path` -> the connector it names.
    fn resolve_name(&self, path: &[String], name: &str) -> Option<End> {
        let node = self.node(path)?;
        if node.is_component() {
            let (_, _, md) = node.fmu.as_ref()?;
            return md.variable(name).map(|_| (path.to_vec(), name.to_string()));
        }
        if node.connector(name).is_some() {
            return Some((path.to_vec(), name.to_string()));
        }
        let (head, rest) = name.split_once('.')?;
        if !node.children.iter().any(|c| c == head) {
            return None;
        }
        let mut sub = path.to_vec();
        sub.push(head.to_string());
        self.resolve_name(&sub, rest)
    }

    /// Values given to system connectors reach the component connectors they
    /// feed (through the connections, with their linear transformations).
    fn propagate_system_values(&mut self) -> Result<(), SspError> {
        let mut out = Vec::new();
        for g in std::mem::take(&mut self.values) {
            let is_component = self.node(&g.end.0).is_some_and(Node::is_component);
            if is_component {
                out.push(g);
                continue;
            }
            // (connector, value, its unit): a system connector without a unit
            // carries the unit of the value; a unit conversion on the way is
            // applied, a LinearTransformation refused.
            let mut frontier = vec![(g.end.clone(), g.value.clone(), g.unit.clone())];
            let mut reached = false;
            let mut seen: Vec<End> = Vec::new();
            while let Some((end, value, unit)) = frontier.pop() {
                if seen.contains(&end) {
                    continue;
                }
                seen.push(end.clone());
                for e in self.edges.iter().filter(|e| e.from == end) {
                    let fail = |why: String| {
                        let mut err = g.at.clone();
                        err.message = format!(
                            "the value for system connector \"{}\" of {} reaches connector \"{}\" of {} through \
                             the connection at {}:{}:{}: {why}",
                            g.end.1,
                            show(&g.end.0),
                            e.to.1,
                            show(&e.to.0),
                            self.doc.file.display(),
                            e.element.line,
                            e.element.column
                        );
                        err
                    };
                    if e.linear.is_some() {
                        return Err(fail(format!(
                            "its LinearTransformation would have to run at set-up, which this master does not do \
                             for parameters; bind the value to \"{}\" directly",
                            e.to.1
                        )));
                    }
                    let is_system = self.node(&e.to.0).is_some_and(|n| !n.is_component());
                    let to_unit = self
                        .unit_of(&e.to)
                        .or_else(|| if is_system { unit.clone() } else { None });
                    let mut value = value.clone();
                    if let (Value::Real(x), Some(a), Some(b), false) =
                        (&value, &unit, &to_unit, e.suppress_units)
                        && a != b
                    {
                        let (f, o) = self.conversion(a, b).map_err(fail)?;
                        value = Value::Real(x * f + o);
                    }
                    if self.node(&e.to.0).is_some_and(Node::is_component) {
                        reached = true;
                        out.push(Given {
                            end: e.to.clone(),
                            value,
                            unit: to_unit,
                            at: g.at.clone(),
                        });
                    } else {
                        frontier.push((e.to.clone(), value, to_unit));
                    }
                }
            }
            if !reached {
                let at = &g.at;
                self.warnings.push(format!(
                    "{}:{}:{}: the value for system connector \"{}\" of {} reaches no component (nothing is \
                     connected to it)",
                    at.file.display(),
                    at.position.map_or(0, |p| p.0),
                    at.position.map_or(0, |p| p.1),
                    g.end.1,
                    show(&g.end.0)
                ));
            }
        }
        self.values = out;
        Ok(())
    }

    /// A parameter value for variable `v`, converted to its type and unit.
    fn convert_value(
        &self,
        g: &Given,
        v: &cosim_core::description::ScalarVariable,
        md: &ModelDescription,
    ) -> Result<Value, SspError> {
        let fail = |why: String| {
            let mut e = g.at.clone();
            e.message = why;
            e
        };
        let settable = matches!(v.causality, Causality::Parameter | Causality::Input)
            || (v.variability != cosim_core::description::Variability::Constant
                && matches!(
                    v.initial.or_else(|| md_initial(v)),
                    Some(Initial::Exact | Initial::Approx)
                ));
        if !settable {
            return Err(fail(format!(
                "parameter \"{}\": the FMU's variable is {} with no start value that may be set \
                 (FMI 2.0: a parameter, an input, or initial exact/approx)",
                v.name,
                causality_kind(v.causality)
            )));
        }
        let value = match (&v.kind, &g.value) {
            (VariableKind::Real { .. }, Value::Real(x)) => Value::Real(*x),
            (VariableKind::Real { .. }, Value::Integer(i)) => Value::Real(f64::from(*i)),
            (VariableKind::Integer { .. }, Value::Integer(i)) => Value::Integer(*i),
            (VariableKind::Enumeration { .. }, Value::Integer(i)) => Value::Integer(*i),
            (VariableKind::Enumeration { declared_type, .. }, Value::String(s)) => {
                let items = md.enumeration_items(declared_type);
                if !items.iter().any(|(n, _)| n == s) {
                    return Err(fail(format!(
                        "parameter \"{}\": \"{s}\" is not an item of the Enumeration {declared_type}{} (its \
                         items: {})",
                        v.name,
                        did_you_mean(s, items.iter().map(|(n, _)| n.as_str())),
                        items
                            .iter()
                            .map(|(n, _)| n.as_str())
                            .collect::<Vec<_>>()
                            .join(", ")
                    )));
                }
                Value::String(s.clone())
            }
            (VariableKind::Boolean { .. }, Value::Boolean(b)) => Value::Boolean(*b),
            (VariableKind::String { .. }, Value::String(s)) => Value::String(s.clone()),
            (kind, value) => {
                return Err(fail(format!(
                    "parameter \"{}\": the value is {} but the FMU's variable is {}; give an ssv:{} value",
                    v.name,
                    match value {
                        Value::Real(_) => "Real",
                        Value::Integer(_) => "Integer",
                        Value::Boolean(_) => "Boolean",
                        Value::String(_) => "String or Enumeration",
                    },
                    kind_name(kind),
                    kind_name(kind)
                )));
            }
        };
        Ok(value)
    }
}

/// The units an ssc:Units element defines.
fn units_of(units: &Element) -> HashMap<String, BaseUnit> {
    let mut out = HashMap::new();
    for u in units.children(SSC, "Unit") {
        let Some(name) = u.attr("name") else { continue };
        let Some(b) = u.child(SSC, "BaseUnit") else {
            continue;
        };
        let int = |k: &str| b.attr(k).and_then(|v| v.trim().parse().ok()).unwrap_or(0);
        let base = BaseUnit {
            kg: int("kg"),
            m: int("m"),
            s: int("s"),
            a: int("A"),
            k: int("K"),
            mol: int("mol"),
            cd: int("cd"),
            rad: int("rad"),
            factor: b
                .attr("factor")
                .and_then(|v| parse_double(v.trim()))
                .unwrap_or(1.0),
            offset: b
                .attr("offset")
                .and_then(|v| parse_double(v.trim()))
                .unwrap_or(0.0),
        };
        out.insert(name.to_string(), base);
    }
    out
}

/// FMI 2.0's default `initial` where the description leaves it out.
fn md_initial(v: &cosim_core::description::ScalarVariable) -> Option<Initial> {
    use cosim_core::description::Variability as V;
    match (v.causality, v.variability) {
        (Causality::Parameter, _) => Some(Initial::Exact),
        (Causality::Input, _) => None,
        (Causality::Output | Causality::Local, V::Constant) => Some(Initial::Exact),
        (Causality::Output | Causality::Local, _) => Some(Initial::Calculated),
        (Causality::CalculatedParameter, _) => Some(Initial::Calculated),
        (Causality::Independent, _) => None,
    }
}

/// An ssv value element -> the value and its unit.
fn parse_ssv_value(e: &Element) -> Result<(Value, Option<String>), String> {
    let v = e.attr("value").unwrap_or_default().trim();
    Ok(match e.name.as_str() {
        "Real" => (
            Value::Real(parse_double(v).ok_or("not an xs:double")?),
            e.attr("unit").map(str::to_string),
        ),
        "Integer" => (
            Value::Integer(v.parse().map_err(|_| "not an xs:int")?),
            None,
        ),
        "Boolean" => (
            Value::Boolean(parse_boolean(v).ok_or("not an xs:boolean")?),
            None,
        ),
        "String" => (
            Value::String(e.attr("value").unwrap_or_default().to_string()),
            None,
        ),
        "Enumeration" => (Value::String(v.to_string()), None),
        other => {
            return Err(format!(
                "ssv:{other} values are not supported (FMI 2.0 has no {other} variables)"
            ));
        }
    })
}

/// An ssc:LinearTransformation's factor and offset (defaults 1 and 0).
fn linear(t: &Element) -> Affine {
    let number = |name: &str, default: f64| {
        t.attr(name)
            .and_then(|v| parse_double(v.trim()))
            .unwrap_or(default)
    };
    (number("factor", 1.0), number("offset", 0.0))
}

/// Applies a mapping entry's transformation to a value.
fn map_value(t: &Element, value: Value) -> Result<Value, String> {
    let entries = || t.children(SSC, "MapEntry");
    match (t.name.as_str(), value) {
        ("LinearTransformation", Value::Real(x)) => {
            let (f, o) = linear(t);
            Ok(Value::Real(x * f + o))
        }
        ("LinearTransformation", Value::Integer(i)) => {
            let (f, o) = linear(t);
            Ok(Value::Real(f64::from(i) * f + o))
        }
        ("BooleanMappingTransformation", Value::Boolean(b)) => entries()
            .find(|m| m.attr("source").and_then(|v| parse_boolean(v.trim())) == Some(b))
            .and_then(|m| m.attr("target").and_then(|v| parse_boolean(v.trim())))
            .map(Value::Boolean)
            .ok_or_else(|| format!("no MapEntry for the value {b}")),
        ("IntegerMappingTransformation", Value::Integer(i)) => entries()
            .find(|m| m.attr("source").and_then(|s| s.trim().parse::<i32>().ok()) == Some(i))
            .and_then(|m| m.attr("target").and_then(|s| s.trim().parse().ok()))
            .map(Value::Integer)
            .ok_or_else(|| format!("no MapEntry for the value {i}")),
        ("EnumerationMappingTransformation", Value::String(s)) => entries()
            .find(|m| m.attr("source") == Some(s.as_str()))
            .and_then(|m| m.attr("target"))
            .map(|t| Value::String(t.to_string()))
            .ok_or_else(|| format!("no MapEntry for the value \"{s}\"")),
        (name, value) => Err(format!(
            "ssc:{name} does not apply to the value {value:?}; use the transformation of the value's type"
        )),
    }
}

/// Decodes %XX escapes of a URI path.
fn percent_decode(s: &str) -> String {
    let bytes = s.as_bytes();
    let mut out = Vec::with_capacity(bytes.len());
    let mut i = 0;
    while i < bytes.len() {
        if bytes[i] == b'%'
            && i + 2 < bytes.len()
            && let Ok(b) =
                u8::from_str_radix(std::str::from_utf8(&bytes[i + 1..i + 3]).unwrap_or("g"), 16)
        {
            out.push(b);
            i += 3;
            continue;
        }
        out.push(bytes[i]);
        i += 1;
    }
    String::from_utf8_lossy(&out).into_owned()
}
