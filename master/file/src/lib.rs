//! # cosim-file: experiment files
//!
//! TOML read into a [`cosim_core::Experiment`] (the schema is the serde attributes
//! of its types, `docs/experiment-format.md`) and an optional `[sweep]`
//! ([`sweep`]); `--set NAME=VALUE` text ([`apply_set`]).
//!
//! A file may extend another: `extends = "rh_common.toml"` (relative to the file)
//! takes that file's experiment and changes it by this one's keys. Tables merge key
//! by key (`[instances.jumper] step = ...` changes one key of the base's jumper);
//! `[[connections]]` and `[[sources]]` entries replace the base's entry that drives
//! the same input (`to`) and are otherwise added; every other value replaces the
//! base's. Relative paths in the base stay relative to the base's folder.
//!
//! Every error names the file and, for syntax and schema errors, the line and
//! column, in whichever file of an `extends` chain the problem is.

// Errors carry their context (paths, names, messages): their size does not matter.
#![allow(clippy::result_large_err)]

pub mod sweep;

use std::path::{Path, PathBuf};

use cosim_core::experiment::{Experiment, ExperimentError, Value};
use serde::Deserialize;
use toml::Spanned;
use toml::de::{DeString, DeTable, DeValue};

use crate::sweep::SweepSpec;

/// An experiment file: the experiment and its sweep.
#[derive(Debug, Clone)]
pub struct ExperimentFile {
    pub experiment: Experiment,
    pub sweep: Option<SweepSpec>,
}

/// Applies a `--set NAME=VALUE` to an experiment: the value is parsed as a boolean,
/// an integer, a float or else a string ([`Value::parse_override`]); `start=`,
/// `stop=` and `step=` set the times. Messages name it as `--set`.
pub fn apply_set(exp: &mut Experiment, spec: &str) -> Result<(), ExperimentError> {
    let fail = |message: String| ExperimentError::Override {
        file: exp.file().to_path_buf(),
        spec: spec.to_string(),
        origin: "--set".into(),
        message,
    };
    let Some((name, text)) = spec.split_once('=') else {
        return Err(fail(
            "expected NAME=VALUE, e.g. --set jumper.hip.fmax=80 or --set stop=0.5".into(),
        ));
    };
    let (name, text) = (name.trim(), text.trim());
    if text.is_empty() {
        return Err(fail(format!(
            "no value after \"{name}=\"; give one, e.g. {name}=1.0"
        )));
    }
    exp.set_from(name, Value::parse_override(text), "--set")
}

/// Reads and parses an experiment file (and the files it extends). Relative paths
/// in it (FMUs, tables, output) are taken relative to its directory.
///
/// An SSP (`.ssp`, `.ssd`, or a folder holding `SystemStructure.ssd`) is read
/// with [`cosim_ssp::read`] instead; what it ignored is logged as warnings.
pub fn load(path: &Path) -> Result<ExperimentFile, ExperimentError> {
    if cosim_ssp::is_ssp(path) {
        return load_ssp(path).map(|experiment| ExperimentFile {
            experiment,
            sweep: None,
        });
    }
    let text = read(path)?;
    from_toml(&text, path)
}

/// An SSP read into an experiment ([`cosim_ssp::read`], FMUs unpacked into the
/// master's cache); its errors keep their file, line and column.
pub fn load_ssp(path: &Path) -> Result<Experiment, ExperimentError> {
    load_ssp_in(path, &cosim_core::default_cache_dir())
}

/// [`load_ssp`] with the FMUs unpacked into `cache_dir`.
pub fn load_ssp_in(path: &Path, cache_dir: &Path) -> Result<Experiment, ExperimentError> {
    cosim_ssp::read(path, cache_dir)
        .map(|imported| imported.experiment)
        .map_err(|e| match e.position {
            Some((line, column)) => ExperimentError::Syntax {
                file: e.file,
                line,
                column,
                message: e.message,
            },
            None => ExperimentError::Invalid {
                file: e.file,
                message: e.message,
            },
        })
}

/// Reads an experiment file and gives its experiment (its sweep, if any, ignored).
pub fn load_experiment(path: &Path) -> Result<Experiment, ExperimentError> {
    load(path).map(|f| f.experiment)
}

fn read(path: &Path) -> Result<String, ExperimentError> {
    std::fs::read_to_string(path).map_err(|source| ExperimentError::Read {
        file: path.to_path_buf(),
        source,
    })
}

/// One file of an `extends` chain: its text and where its spans start in the
/// chain's shared span space.
struct Part {
    file: PathBuf,
    text: String,
    offset: usize,
}

/// The files read so far, so that an error at any span is located.
struct Chain {
    parts: Vec<Part>,
}

impl Chain {
    /// Adds a file; returns its index.
    fn add(&mut self, file: PathBuf, text: String) -> usize {
        let offset = self.parts.last().map_or(0, |p| p.offset + p.text.len() + 1);
        self.parts.push(Part { file, text, offset });
        self.parts.len() - 1
    }

    /// The file, line and column (1-based, in characters) of a span start.
    fn locate(&self, at: usize) -> (PathBuf, usize, usize) {
        let part = self
            .parts
            .iter()
            .rev()
            .find(|p| p.offset <= at)
            .unwrap_or(&self.parts[0]);
        let (line, column) = line_column(&part.text, at - part.offset);
        (part.file.clone(), line, column)
    }

    /// An error whose span is in the chain's shared span space (a merged table's).
    fn syntax_error(&self, e: &toml::de::Error) -> ExperimentError {
        let at = e.span().map_or(0, |s| s.start);
        self.error_at(at, e.message())
    }

    /// An error whose span is relative to part `k`'s own text.
    fn error_in_part(&self, e: &toml::de::Error, k: usize) -> ExperimentError {
        let at = self.parts[k].offset + e.span().map_or(0, |s| s.start);
        self.error_at(at, e.message())
    }

    fn error_at(&self, at: usize, message: &str) -> ExperimentError {
        let (file, line, column) = self.locate(at);
        ExperimentError::Syntax {
            file,
            line,
            column,
            message: explain(message),
        }
    }
}

/// Parses experiment text; `file` names it in messages, its directory is where
/// relative paths start (it need not exist), and `extends` is read from there.
pub fn from_toml(text: &str, file: &Path) -> Result<ExperimentFile, ExperimentError> {
    let file = std::path::absolute(file).unwrap_or_else(|_| file.to_path_buf());
    let mut chain = Chain { parts: Vec::new() };
    chain.add(file.clone(), text.to_string());
    // Every file of the chain, child first: read them all before parsing, so that
    // the parsed tables can borrow the texts.
    let mut k = 0;
    loop {
        let part = &chain.parts[k];
        let Some((base, at)) = extends_of(&part.text)
            .map_err(|(at, message)| chain.error_at(chain.parts[k].offset + at, &message))?
        else {
            break;
        };
        let dir = part
            .file
            .parent()
            .map(Path::to_path_buf)
            .unwrap_or_default();
        let path = std::path::absolute(dir.join(&base)).unwrap_or_else(|_| dir.join(&base));
        if chain.parts.iter().any(|p| p.file == path) {
            let (f, line, column) = chain.locate(chain.parts[k].offset + at);
            return Err(ExperimentError::Syntax {
                file: f,
                line,
                column,
                message: format!(
                    "extends = \"{base}\" makes a cycle ({} is already in the chain); remove it",
                    path.display()
                ),
            });
        }
        let text = read(&path).map_err(|e| match e {
            ExperimentError::Read { source, .. } => {
                let (f, line, column) = chain.locate(chain.parts[k].offset + at);
                ExperimentError::Syntax {
                    file: f,
                    line,
                    column,
                    message: format!(
                        "extends = \"{base}\": cannot read {}: {source}",
                        path.display()
                    ),
                }
            }
            other => other,
        })?;
        k = chain.add(path, text);
    }
    // Parse each file in the shared span space, then merge from the root down.
    let mut tables = Vec::new();
    for (k, part) in chain.parts.iter().enumerate() {
        let table = DeTable::parse(&part.text).map_err(|e| chain.error_in_part(&e, k))?;
        let mut table = shift_table(table, part.offset);
        let dir = part
            .file
            .parent()
            .map(Path::to_path_buf)
            .unwrap_or_default();
        if dir != file.parent().map(Path::to_path_buf).unwrap_or_default() {
            rebase_paths(table.get_mut(), &dir);
        }
        tables.push(table);
    }
    let mut merged = tables.pop().expect("at least the file itself");
    while let Some(child) = tables.pop() {
        merge_tables(merged.get_mut(), child.into_inner(), true);
    }
    let span = merged.span();
    let mut root = merged.into_inner();
    root.remove("extends");
    let sweep = root.remove("sweep");
    let experiment: Experiment = Experiment::deserialize(toml::de::Deserializer::from(
        Spanned::new(span.clone(), root),
    ))
    .map_err(|e| chain.syntax_error(&e))?;
    let sweep = match sweep {
        None => None,
        Some(value) => {
            let mut t = DeTable::new();
            t.insert(Spanned::new(span.clone(), DeString::from("sweep")), value);
            #[derive(Deserialize)]
            #[serde(deny_unknown_fields)]
            struct Sweep {
                sweep: SweepSpec,
            }
            let s = Sweep::deserialize(toml::de::Deserializer::from(Spanned::new(span, t)))
                .map_err(|e| chain.syntax_error(&e))?;
            Some(s.sweep)
        }
    };
    let extends = chain.parts[1..].iter().map(|p| p.file.clone()).collect();
    let experiment = experiment.from_file(&file).extending(extends);
    experiment.check_instance_names()?;
    Ok(ExperimentFile { experiment, sweep })
}

/// The `extends = "..."` of a file, and where it is, if it has one; an error is
/// where (in the file's text) and what.
fn extends_of(text: &str) -> Result<Option<(String, usize)>, (usize, String)> {
    let table = DeTable::parse(text)
        .map_err(|e| (e.span().map_or(0, |s| s.start), e.message().to_string()))?;
    let Some(value) = table.get_ref().get("extends") else {
        return Ok(None);
    };
    match value.get_ref() {
        DeValue::String(s) => Ok(Some((s.to_string(), value.span().start))),
        _ => Err((
            value.span().start,
            "extends must be a file name in quotes, e.g. extends = \"rh_common.toml\"".into(),
        )),
    }
}

/// Moves every span of a parsed file by `by` (its place in the chain's span space).
fn shift_table(table: Spanned<DeTable<'_>>, by: usize) -> Spanned<DeTable<'_>> {
    let span = table.span();
    let shifted = shift_entries(table.into_inner(), by);
    Spanned::new(span.start + by..span.end + by, shifted)
}

fn shift_entries(table: DeTable<'_>, by: usize) -> DeTable<'_> {
    let mut out = DeTable::new();
    for (k, v) in table {
        let ks = k.span();
        out.insert(
            Spanned::new(ks.start + by..ks.end + by, k.into_inner()),
            shift_value(v, by),
        );
    }
    out
}

fn shift_value(value: Spanned<DeValue<'_>>, by: usize) -> Spanned<DeValue<'_>> {
    let span = value.span();
    let inner = match value.into_inner() {
        DeValue::Table(t) => DeValue::Table(shift_entries(t, by)),
        DeValue::Array(mut a) => {
            for item in a.iter_mut() {
                let taken = std::mem::replace(item, Spanned::new(0..0, DeValue::Boolean(false)));
                *item = shift_value(taken, by);
            }
            DeValue::Array(a)
        }
        other => other,
    };
    Spanned::new(span.start + by..span.end + by, inner)
}

/// Makes the relative paths of a base file in another folder absolute: FMUs, signal
/// tables, the output file, companion programs given with a `/`.
fn rebase_paths(root: &mut DeTable<'_>, dir: &Path) {
    let rebase = |v: &mut Spanned<DeValue<'_>>| {
        if let DeValue::String(s) = v.get_mut() {
            let p = Path::new(s.as_ref());
            if p.is_relative() {
                *s = DeString::Owned(dir.join(p).display().to_string());
            }
        }
    };
    if let Some(DeValue::Table(instances)) = root.get_mut("instances").map(Spanned::get_mut) {
        for (_, inst) in instances.iter_mut() {
            if let DeValue::Table(t) = inst.get_mut()
                && let Some(fmu) = t.get_mut("fmu")
            {
                rebase(fmu);
            }
        }
    }
    if let Some(DeValue::Array(sources)) = root.get_mut("sources").map(Spanned::get_mut) {
        for s in sources.iter_mut() {
            if let DeValue::Table(t) = s.get_mut()
                && let Some(DeValue::Table(signal)) = t.get_mut("signal").map(Spanned::get_mut)
                && let Some(file) = signal.get_mut("file")
            {
                rebase(file);
            }
        }
    }
    if let Some(DeValue::Table(record)) = root.get_mut("record").map(Spanned::get_mut)
        && let Some(output) = record.get_mut("output")
    {
        rebase(output);
    }
    if let Some(DeValue::Array(companions)) = root.get_mut("companions").map(Spanned::get_mut) {
        for c in companions.iter_mut() {
            if let DeValue::Table(t) = c.get_mut()
                && let Some(DeValue::Array(command)) = t.get_mut("command").map(Spanned::get_mut)
                && let Some(program) = command.iter_mut().next()
                && matches!(program.get_ref(), DeValue::String(s) if s.contains('/'))
            {
                rebase(program);
            }
        }
    }
}

/// The `to` of a `[[connections]]` or `[[sources]]` entry.
fn target<'a>(entry: &'a Spanned<DeValue<'_>>) -> Option<&'a str> {
    match entry.get_ref() {
        DeValue::Table(t) => match t.get("to").map(Spanned::get_ref) {
            Some(DeValue::String(s)) => Some(s.as_ref()),
            _ => None,
        },
        _ => None,
    }
}

/// Merges `child` into `base` (see the module documentation); `top` is the file's
/// top level, where `[[connections]]` and `[[sources]]` merge by input.
fn merge_tables<'i>(base: &mut DeTable<'i>, child: DeTable<'i>, top: bool) {
    for (key, value) in child {
        let name = key.get_ref().to_string();
        let keyed = top && (name == "connections" || name == "sources");
        match (base.get_mut(name.as_str()), value) {
            (Some(b), value) if keyed && matches!(value.get_ref(), DeValue::Array(_)) => {
                if let (DeValue::Array(items), DeValue::Array(new)) =
                    (b.get_mut(), value.into_inner())
                {
                    for entry in new.iter().cloned() {
                        let to = target(&entry).map(str::to_string);
                        match to.and_then(|to| items.iter().position(|e| target(e) == Some(&to))) {
                            Some(k) => items.as_mut()[k] = entry,
                            None => items.push(entry),
                        }
                    }
                }
            }
            (Some(b), value)
                if matches!(b.get_ref(), DeValue::Table(_))
                    && matches!(value.get_ref(), DeValue::Table(_)) =>
            {
                if let (DeValue::Table(bt), DeValue::Table(ct)) = (b.get_mut(), value.into_inner())
                {
                    merge_tables(bt, ct, false);
                }
            }
            (_, value) => {
                base.insert(key, value);
            }
        }
    }
}

/// 1-based line and column (in characters) of a byte offset.
fn line_column(text: &str, offset: usize) -> (usize, usize) {
    let mut offset = offset.min(text.len());
    while !text.is_char_boundary(offset) {
        offset -= 1;
    }
    let before = &text[..offset];
    let line = before.matches('\n').count() + 1;
    let column = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    (line, column)
}

/// Rewrites serde's schema messages into ones that say what to do: an unknown key or
/// value gets the nearest valid one.
fn explain(message: &str) -> String {
    use cosim_core::experiment::did_you_mean;
    // serde: "unknown field `x`, expected one of `a`, `b`" / "unknown variant `x`, expected `a` or `b`".
    let quoted: Vec<&str> = message.split('`').skip(1).step_by(2).collect();
    let rewrite = |what: &str, plural: &str| {
        let (unknown, valid) = quoted.split_first().map_or(("", &[][..]), |(u, v)| (*u, v));
        if valid.is_empty() {
            format!("unknown {what} \"{unknown}\": none are allowed here; remove it")
        } else {
            format!(
                "unknown {what} \"{unknown}\"{} (valid {plural}: {})",
                did_you_mean(unknown, valid.iter().copied()),
                valid.join(", ")
            )
        }
    };
    if message.starts_with("unknown field") {
        rewrite("key", "keys here")
    } else if message.starts_with("unknown variant") {
        rewrite("value", "values")
    } else if let Some(rest) = message.strip_prefix("missing field ") {
        format!("missing key {}; add it", rest.replace('`', "\""))
    } else {
        message.trim_end().to_string()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use cosim_core::experiment::{AlgorithmName, SignalSpec};

    const MINIMAL: &str = "stop = 1.0\nstep = 0.1\n[instances.a]\nfmu = \"a.fmu\"\n";

    fn parse(text: &str) -> Result<Experiment, ExperimentError> {
        from_toml(text, Path::new("/x/exp.toml")).map(|f| f.experiment)
    }

    #[test]
    fn minimal_file_has_defaults() {
        let e = parse(MINIMAL).unwrap();
        assert_eq!(e.start, 0.0);
        assert_eq!(e.algorithm, AlgorithmName::GaussSeidel);
        assert!(e.connections.is_empty() && e.sources.is_empty());
        assert!(e.record.is_none());
        assert_eq!(e.dir(), Path::new("/x"));
        assert!(
            from_toml(MINIMAL, Path::new("/x/exp.toml"))
                .unwrap()
                .sweep
                .is_none()
        );
    }

    #[test]
    fn line_and_column_of_errors() {
        assert_eq!(line_column("ab\ncd", 4), (2, 2));
        assert_eq!(line_column("ab", 0), (1, 1));
        let err = parse(
            "stop = 1.0\nstep = 0.1\nalgoritm = \"jacobi\"\n[instances.a]\nfmu = \"a.fmu\"\n",
        )
        .unwrap_err()
        .to_string();
        assert!(
            err.starts_with(
                "/x/exp.toml:3:1: unknown key \"algoritm\"; did you mean \"algorithm\"?"
            ),
            "{err}"
        );
    }

    #[test]
    fn signals_parse_with_defaults_and_reject_unknown_keys() {
        let text = format!(
            "{MINIMAL}[[sources]]\nto = \"a.u\"\nsignal = {{ kind = \"step\", t0 = 1, after = 2 }}\n"
        );
        let e = parse(&text).unwrap();
        assert_eq!(
            e.sources[0].signal,
            SignalSpec::Step {
                t0: 1.0,
                before: 0.0,
                after: 2.0
            }
        );
        let text = format!(
            "{MINIMAL}[[sources]]\nto = \"a.u\"\nsignal = {{ kind = \"step\", t0 = 1, after = 2, afterr = 3 }}\n"
        );
        let err = parse(&text).unwrap_err().to_string();
        assert!(
            err.contains("unknown key \"afterr\"; did you mean \"after\"?"),
            "{err}"
        );
        let text =
            format!("{MINIMAL}[[sources]]\nto = \"a.u\"\nsignal = {{ kind = \"stp\", t0 = 1 }}\n");
        let err = parse(&text).unwrap_err().to_string();
        assert!(
            err.contains("unknown value \"stp\"; did you mean \"step\"?"),
            "{err}"
        );
    }

    #[test]
    fn instance_names_without_dots() {
        let err =
            parse("stop = 1.0\nstep = 0.1\n[instances.\"a.b\"]\nfmu = \"a.fmu\"\n").unwrap_err();
        assert!(err.to_string().contains("instance name \"a.b\""), "{err}");
        let err = parse("stop = 1.0\nstep = 0.1\ninstances = {}\n").unwrap_err();
        assert!(err.to_string().contains("no instances"), "{err}");
    }

    #[test]
    fn missing_key_says_add_it() {
        let err = parse("stop = 1.0\n[instances.a]\nfmu = \"a.fmu\"\n")
            .unwrap_err()
            .to_string();
        assert!(err.contains("missing key \"step\"; add it"), "{err}");
    }

    #[test]
    fn instances_keep_file_order() {
        let e = parse("stop = 1.0\nstep = 0.1\n[instances.zeta]\nfmu = \"z.fmu\"\n[instances.alpha]\nfmu = \"a.fmu\"\n")
            .unwrap();
        assert_eq!(e.instances.keys().collect::<Vec<_>>(), ["zeta", "alpha"]);
    }

    /// A base and a file extending it, in a temporary folder (the base in `sub/`).
    fn chain(base: &str, child: &str) -> (tempfile::TempDir, PathBuf) {
        let dir = tempfile::tempdir().unwrap();
        std::fs::create_dir_all(dir.path().join("sub")).unwrap();
        std::fs::write(dir.path().join("sub/base.toml"), base).unwrap();
        let child_path = dir.path().join("child.toml");
        std::fs::write(&child_path, child).unwrap();
        (dir, child_path)
    }

    #[test]
    fn extends_merges_tables_by_key_and_connections_by_input() {
        let base = "name = \"base\"\nstop = 1.0\nstep = 0.1\nalgorithm = \"jacobi\"\n\
            [instances.a]\nfmu = \"a.fmu\"\n[instances.a.parameters]\nk = 1\nm = 2\n\
            [instances.b]\nfmu = \"/abs/b.fmu\"\n\
            [[connections]]\nfrom = \"a.y\"\nto = \"b.u\"\n\
            [[connections]]\nfrom = \"b.y\"\nto = \"a.u\"\n\
            [record]\noutput = \"out/base.csv\"\nvariables = [\"a.y\"]\n\
            [metrics]\nfirst = \"max(a.y)\"\n";
        let child = "extends = \"sub/base.toml\"\nname = \"child\"\nstep = 0.05\n\
            [instances.a]\nstep = 0.1\n[instances.a.parameters]\nm = 3\n\
            [[connections]]\nfrom = \"b.y\"\nto = \"a.u\"\ngain = 0.5\n\
            [[connections]]\nfrom = \"b.z\"\nto = \"a.v\"\n\
            [metrics]\nsecond = \"min(a.y)\"\n";
        let (dir, path) = chain(base, child);
        let e = load(&path).unwrap().experiment;
        assert_eq!(e.name.as_deref(), Some("child"));
        assert_eq!((e.stop, e.step), (1.0, 0.05));
        assert_eq!(e.algorithm, AlgorithmName::Jacobi);
        let a = e.instances.get("a").unwrap();
        assert_eq!(a.step, Some(0.1));
        let params: Vec<String> = a
            .parameters
            .iter()
            .map(|(k, v)| format!("{k}={v}"))
            .collect();
        assert_eq!(params, ["k=1", "m=3"]);
        // The base's relative paths stay relative to the base's folder.
        assert_eq!(
            a.fmu.file().unwrap(),
            dir.path().join("sub/a.fmu").as_path()
        );
        assert_eq!(
            e.instances.get("b").unwrap().fmu.file().unwrap(),
            Path::new("/abs/b.fmu")
        );
        let output = e.record.as_ref().unwrap().output.as_deref().unwrap();
        assert_eq!(Path::new(output), dir.path().join("sub/out/base.csv"));
        let c: Vec<(String, String, f64)> = e
            .connections
            .iter()
            .map(|c| (c.from.clone(), c.to.clone(), c.gain))
            .collect();
        assert_eq!(
            c,
            [
                ("a.y".into(), "b.u".into(), 1.0),
                ("b.y".into(), "a.u".into(), 0.5),
                ("b.z".into(), "a.v".into(), 1.0)
            ]
        );
        assert_eq!(e.metrics.keys().collect::<Vec<_>>(), ["first", "second"]);
        assert_eq!(e.dir(), dir.path());
    }

    #[test]
    fn errors_in_an_extended_file_name_that_file_and_line() {
        let (_dir, path) = chain(
            "stop = 1.0\nstep = 0.1\n[instances.a]\nfmu = \"a.fmu\"\nstpe = 3\n",
            "extends = \"sub/base.toml\"\nname = \"child\"\n",
        );
        let err = load(&path).unwrap_err().to_string();
        assert!(
            err.contains("sub/base.toml:5:1: unknown key \"stpe\""),
            "{err}"
        );
        let (_dir, path) = chain(
            "stop = 1.0\nstep = 0.1\n[instances.a]\nfmu = \"a.fmu\"\n",
            "extends = \"sub/base.toml\"\n\n[instances.a]\ntime_scael = 2\n",
        );
        let err = load(&path).unwrap_err().to_string();
        assert!(
            err.contains(
                "child.toml:4:1: unknown key \"time_scael\"; did you mean \"time_scale\"?"
            ),
            "{err}"
        );
        let (_dir, path) = chain("x = [", "extends = \"sub/base.toml\"\n");
        let err = load(&path).unwrap_err().to_string();
        assert!(err.contains("sub/base.toml:1:"), "{err}");
        let (_dir, path) = chain("stop = 1\n", "extends = \"sub/missing.toml\"\n");
        let err = load(&path).unwrap_err().to_string();
        assert!(
            err.contains("child.toml:1:11: extends = \"sub/missing.toml\": cannot read"),
            "{err}"
        );
    }

    #[test]
    fn an_extends_cycle_is_refused() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join("a.toml"), "extends = \"b.toml\"\n").unwrap();
        std::fs::write(dir.path().join("b.toml"), "extends = \"a.toml\"\n").unwrap();
        let err = load(&dir.path().join("a.toml")).unwrap_err().to_string();
        assert!(err.contains("makes a cycle"), "{err}");
    }
}
