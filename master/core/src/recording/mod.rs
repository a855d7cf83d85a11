//! Record and replay of hardware instances.
//!
//! An instance marked `hardware = true` (a robot adapter) is wrapped in a
//! [`Recorded`] slave for the run: after every `doStep` it reads all of the
//! instance's outputs (what came back from the hardware) and pushes them, with the
//! step's `t`, `h`, the call's wall-clock start and end, and the inputs the master
//! had set for that step, into a ring allocated before the run. A writer thread
//! spills them, as they are, to `X.<instance>.recording.csv.partial` beside the
//! results `X.csv` as the run goes, however long it is
//! ([`crate::Session::run_files_beside`]); after the run (also a failed one) they
//! are formatted into `X.<instance>.recording.csv`.
//!
//! `cosim run --replay <instance>=<file>` swaps the instance for a [`ReplaySlave`]:
//! it is not instantiated; it answers every get with the recorded outputs of the
//! step it is at, and compares the inputs it is given with the recorded ones. The
//! run takes its steps from the recording ([`ReplaySchedule`], no pacing), so a
//! measured-interval run replays with the same variable steps. A deterministic model
//! given identical replies produces identical inputs: a replay whose inputs were all
//! identical reproduced the run.
//!
//! # File format (version 1)
//! ```text
//! # cosim-recording version=1 experiment="rh_emulator" instance="robot" guid="{...}" start=0.0 steps=200 run="completed"
//! step,t_s,h_s,wall_start_ns,wall_end_ns,output:wrench.fx,...,input:target.x,...
//! init,0.0,0.0,-1520,-1100,<outputs after initialization>,<inputs>
//! 0,0.0,0.001,12000,96000,<outputs after step 0>,<inputs sent for step 0>
//! ```
//! `t_s` and `h_s` are the step's start and length in experiment time; the wall
//! times are of the instance's `doStep` call (`init`: of exitInitializationMode),
//! in ns since the run's start (the first step's start; the telemetry's origin).
//! Reals are written in their shortest form that reads back bit-exactly, Integers
//! as integers, Booleans as 0 or 1. `steps` is the number of step lines (a file with
//! fewer was cut short); `run` is `"completed"` or `"failed"`. `truncated=N` (in
//! files of cosims that kept recordings in memory) says N steps beyond the buffer
//! were not kept.

mod recorder;
mod replay;

pub use recorder::{Recorded, RecordingHandle};
pub use replay::{InputDifference, ReplayHandle, ReplayReport, ReplaySchedule, ReplaySlave};

use std::path::{Path, PathBuf};

use crate::description::{BaseType, Causality, ModelDescription, VariableKind};
use crate::system::PortType;
use crate::time::{TICKS_PER_SECOND, to_ticks};

/// The recording of `instance` for the results file `results`:
/// `X.csv` -> `X.<instance>.recording.csv`.
pub fn recording_path(results: &Path, instance: &str) -> PathBuf {
    results.with_extension(format!("{instance}.recording.csv"))
}

/// Which run and which FMU a recording is of.
#[derive(Debug, Clone, PartialEq)]
pub struct Identity {
    /// The experiment's name (else its file's stem).
    pub experiment: String,
    pub instance: String,
    /// The FMU's GUID: a replay against another FMU is refused.
    pub guid: String,
    /// The run's start time (s).
    pub start: f64,
}

/// A variable a recording holds.
#[derive(Debug, Clone, PartialEq)]
pub struct Variable {
    /// Its name within the instance.
    pub name: String,
    pub vr: u32,
    pub kind: PortType,
    /// Inputs: the value before the master sets one (the modelDescription's start).
    pub start: f64,
}

/// What a recording of one instance holds: every output (plus any other variable
/// the results record) and every input, in modelDescription order.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Variables {
    pub outputs: Vec<Variable>,
    pub inputs: Vec<Variable>,
}

fn port_type(b: BaseType) -> Option<PortType> {
    match b {
        BaseType::Real => Some(PortType::Real),
        BaseType::Integer => Some(PortType::Integer),
        BaseType::Boolean => Some(PortType::Boolean),
        BaseType::String => None,
    }
}

fn start_value(kind: &VariableKind) -> f64 {
    match kind {
        VariableKind::Real { start, .. } => start.unwrap_or(0.0),
        VariableKind::Integer { start, .. } | VariableKind::Enumeration { start, .. } => {
            start.map_or(0.0, f64::from)
        }
        VariableKind::Boolean { start, .. } => start.map_or(0.0, |b| b as u8 as f64),
        VariableKind::String { .. } => 0.0,
    }
}

impl Variables {
    /// Every Real, Integer and Boolean output and input of `description`, plus the
    /// variables named in `also` (recorded in the results though not outputs).
    pub fn of(description: &ModelDescription, also: &[&str]) -> Variables {
        let mut v = Variables::default();
        for sv in &description.variables {
            let Some(kind) = port_type(sv.kind.base_type()) else {
                continue;
            };
            let var = Variable {
                name: sv.name.clone(),
                vr: sv.value_reference,
                kind,
                start: start_value(&sv.kind),
            };
            match sv.causality {
                Causality::Output => v.outputs.push(var),
                Causality::Input => v.inputs.push(var),
                _ if also.contains(&sv.name.as_str()) => v.outputs.push(var),
                _ => {}
            }
        }
        v
    }

    pub(crate) fn width(&self) -> usize {
        self.outputs.len() + self.inputs.len()
    }
}

/// Why a recording cannot be read or replayed.
#[derive(Debug, thiserror::Error)]
pub enum RecordingError {
    #[error("{}: {source}", file.display())]
    Io {
        file: PathBuf,
        source: std::io::Error,
    },
    /// Something in the file is wrong: where and what.
    #[error("{}:{line}: {}{message}", file.display(), column.as_ref().map_or(String::new(), |(c, n)| format!("column {c} ({n}): ")))]
    Malformed {
        file: PathBuf,
        line: usize,
        /// 1-based column and its header name.
        column: Option<(usize, String)>,
        message: String,
    },
    /// The file is fine but does not fit this run (another FMU, another instance,
    /// shorter than the run).
    #[error("{}: {message}", file.display())]
    Mismatch { file: PathBuf, message: String },
}

const MAGIC: &str = "# cosim-recording";
const VERSION: u32 = 1;
pub(crate) const FIXED: [&str; 5] = ["step", "t_s", "h_s", "wall_start_ns", "wall_end_ns"];

/// `"text"` with `\` and `"` escaped.
pub(crate) fn quoted(s: &str) -> String {
    format!("\"{}\"", s.replace('\\', "\\\\").replace('"', "\\\""))
}

/// The `key=value` fields of the first line (values quoted or bare).
fn parse_fields(text: &str) -> Result<Vec<(String, String)>, String> {
    let mut out = Vec::new();
    let mut chars = text.chars().peekable();
    loop {
        while chars.peek() == Some(&' ') {
            chars.next();
        }
        if chars.peek().is_none() {
            return Ok(out);
        }
        let key: String = chars.by_ref().take_while(|&c| c != '=').collect();
        if key.is_empty() || key.contains(' ') {
            return Err(format!("expected key=value, found \"{key}\""));
        }
        let mut value = String::new();
        if chars.peek() == Some(&'"') {
            chars.next();
            loop {
                match chars.next() {
                    Some('\\') => value.extend(chars.next()),
                    Some('"') => break,
                    Some(c) => value.push(c),
                    None => return Err(format!("the value of {key} has no closing quote")),
                }
            }
        } else {
            while let Some(&c) = chars.peek() {
                if c == ' ' {
                    break;
                }
                value.push(c);
                chars.next();
            }
        }
        out.push((key, value));
    }
}

/// A recording read from its file.
#[derive(Debug, Clone, PartialEq)]
pub struct Recording {
    pub file: PathBuf,
    pub identity: Identity,
    /// `"completed"` or `"failed"`.
    pub run: String,
    /// Output and input names, in column order.
    pub outputs: Vec<String>,
    pub inputs: Vec<String>,
    /// Outputs then inputs after initialization.
    init: Vec<f64>,
    t: Vec<f64>,
    h_ticks: Vec<i64>,
    /// Outputs then inputs, per step.
    values: Vec<f64>,
}

/// Line number (1-based) of step `k` in the file.
fn line_of_step(k: usize) -> usize {
    k + 4
}

impl Recording {
    /// Reads and checks a recording file; errors say the line and column.
    pub fn read(path: &Path) -> Result<Recording, RecordingError> {
        let text = std::fs::read_to_string(path).map_err(|source| RecordingError::Io {
            file: path.to_owned(),
            source,
        })?;
        Recording::parse(&text, path)
    }

    /// Parses recording text; `file` names it in messages.
    pub fn parse(text: &str, file: &Path) -> Result<Recording, RecordingError> {
        let bad = |line: usize, column: Option<(usize, String)>, message: String| {
            RecordingError::Malformed {
                file: file.to_owned(),
                line,
                column,
                message,
            }
        };
        let (first, body) = text.split_once('\n').unwrap_or((text, ""));
        let first = first.strip_suffix('\r').unwrap_or(first);
        let Some(rest) = first.strip_prefix(MAGIC) else {
            return Err(bad(
                1,
                None,
                format!(
                    "not a cosim hardware recording: its first line must start with \"{MAGIC}\" (it is what `cosim run` writes beside the results as X.<instance>.recording.csv)"
                ),
            ));
        };
        let fields = parse_fields(rest).map_err(|e| bad(1, None, e))?;
        let field = |key: &str| -> Result<&str, RecordingError> {
            fields
                .iter()
                .find(|(k, _)| k == key)
                .map(|(_, v)| v.as_str())
                .ok_or_else(|| bad(1, None, format!("the first line has no {key}=...")))
        };
        let version: u32 = field("version")?
            .parse()
            .map_err(|_| bad(1, None, "version is not a number".into()))?;
        if version != VERSION {
            return Err(bad(
                1,
                None,
                format!(
                    "recording version {version}: this cosim reads version {VERSION}; replay it with the cosim that recorded it"
                ),
            ));
        }
        let start: f64 = field("start")?
            .parse()
            .map_err(|_| bad(1, None, "start is not a number".into()))?;
        let declared: usize = field("steps")?
            .parse()
            .map_err(|_| bad(1, None, "steps is not a whole number".into()))?;
        let identity = Identity {
            experiment: field("experiment")?.to_owned(),
            instance: field("instance")?.to_owned(),
            guid: field("guid")?.to_owned(),
            start,
        };
        let run = field("run")?.to_owned();

        // The rest is CSV (the csv crate: quoted fields may hold commas and line
        // breaks); its line numbers count from the file's second line.
        let mut csv = csv::ReaderBuilder::new()
            .has_headers(false)
            .flexible(true)
            .from_reader(body.as_bytes());
        let mut records = csv.records();
        let line_of = |r: &csv::StringRecord| r.position().map_or(0, |p| p.line() as usize) + 1;
        let csv_error = |e: csv::Error| {
            let line = e.position().map_or(0, |p| p.line() as usize) + 1;
            bad(line, None, e.to_string())
        };
        let header: Vec<String> = match records.next() {
            Some(r) => r.map_err(csv_error)?.iter().map(str::to_owned).collect(),
            None => return Err(bad(2, None, "the file ends before its header line".into())),
        };
        for (i, name) in FIXED.iter().enumerate() {
            if header.get(i).map(String::as_str) != Some(*name) {
                return Err(bad(
                    2,
                    Some((i + 1, header.get(i).cloned().unwrap_or_default())),
                    format!("the header must begin with {}", FIXED.join(",")),
                ));
            }
        }
        let (mut outputs, mut inputs) = (Vec::new(), Vec::new());
        for (i, name) in header.iter().enumerate().skip(FIXED.len()) {
            if let Some(n) = name.strip_prefix("output:") {
                if !inputs.is_empty() {
                    return Err(bad(
                        2,
                        Some((i + 1, name.clone())),
                        "outputs must come before inputs".into(),
                    ));
                }
                outputs.push(n.to_owned());
            } else if let Some(n) = name.strip_prefix("input:") {
                inputs.push(n.to_owned());
            } else {
                return Err(bad(
                    2,
                    Some((i + 1, name.clone())),
                    "a value column must be named output:<variable> or input:<variable>".into(),
                ));
            }
        }
        let width = outputs.len() + inputs.len();
        let column = |i: usize| Some((i + 1, header[i].clone()));
        let real = |line: usize, i: usize, s: &str| -> Result<f64, RecordingError> {
            s.parse::<f64>()
                .map_err(|_| bad(line, column(i), format!("\"{s}\" is not a number")))
        };
        let integer = |line: usize, i: usize, s: &str| -> Result<i64, RecordingError> {
            s.parse::<i64>()
                .map_err(|_| bad(line, column(i), format!("\"{s}\" is not a whole number")))
        };
        let mut init = Vec::with_capacity(width);
        let (mut t, mut h_ticks) = (Vec::new(), Vec::new());
        let mut values = Vec::with_capacity(width * declared.min(1 << 22));
        let mut ticks = 0i64;
        let mut saw_init = false;
        let mut line_number = 2;
        for record in records {
            let record = record.map_err(csv_error)?;
            line_number = line_of(&record);
            let f: Vec<&str> = record.iter().collect();
            if f.len() != header.len() {
                return Err(bad(
                    line_number,
                    None,
                    format!(
                        "{} fields, but the header has {}{}",
                        f.len(),
                        header.len(),
                        if f.len() < header.len() {
                            ": the line was cut short"
                        } else {
                            ""
                        }
                    ),
                ));
            }
            integer(line_number, 3, f[3])?;
            integer(line_number, 4, f[4])?;
            let row_values = f[FIXED.len()..]
                .iter()
                .enumerate()
                .map(|(j, s)| real(line_number, FIXED.len() + j, s));
            if !saw_init {
                if f[0] != "init" {
                    return Err(bad(
                        line_number,
                        column(0),
                        format!(
                            "the first data line must be step \"init\", not \"{}\"",
                            f[0]
                        ),
                    ));
                }
                for v in row_values {
                    init.push(v?);
                }
                saw_init = true;
                continue;
            }
            let k = t.len();
            if f[0] != k.to_string() {
                return Err(bad(
                    line_number,
                    column(0),
                    format!("step \"{}\" where step {k} was expected", f[0]),
                ));
            }
            let tk = real(line_number, 1, f[1])?;
            let hk = real(line_number, 2, f[2])?;
            let h = to_ticks(hk).filter(|&h| h > 0).ok_or_else(|| {
                bad(
                    line_number,
                    column(2),
                    format!("h = {hk} s is not a positive whole number of nanoseconds"),
                )
            })?;
            let expected = start + ticks as f64 / TICKS_PER_SECOND as f64;
            if tk.to_bits() != expected.to_bits() {
                return Err(bad(
                    line_number,
                    column(1),
                    format!(
                        "t = {tk:?} s does not follow from the steps before (start {start:?} s plus their lengths is {expected:?} s): the file was edited"
                    ),
                ));
            }
            ticks += h;
            t.push(tk);
            h_ticks.push(h);
            for v in row_values {
                values.push(v?);
            }
        }
        if !saw_init {
            return Err(bad(
                line_number + 1,
                None,
                "the file ends before its \"init\" line".into(),
            ));
        }
        if t.len() != declared {
            return Err(bad(
                line_number + 1,
                None,
                format!(
                    "the file ends after {} of its {declared} steps: it was cut short",
                    t.len()
                ),
            ));
        }
        Ok(Recording {
            file: file.to_owned(),
            identity,
            run,
            outputs,
            inputs,
            init,
            t,
            h_ticks,
            values,
        })
    }

    /// Steps recorded.
    pub fn steps(&self) -> usize {
        self.t.len()
    }

    /// Start time (s) of step `k`.
    pub fn t(&self, k: usize) -> f64 {
        self.t[k]
    }

    /// Length of step `k` (ticks, ns).
    pub fn h_ticks(&self, k: usize) -> i64 {
        self.h_ticks[k]
    }

    /// Tick (since the start) at which each step ends.
    pub fn step_ends(&self) -> Vec<i64> {
        self.h_ticks
            .iter()
            .scan(0i64, |end, h| {
                *end += h;
                Some(*end)
            })
            .collect()
    }

    fn width(&self) -> usize {
        self.outputs.len() + self.inputs.len()
    }

    /// Outputs then inputs after step `k`, or after initialization (`None`).
    pub fn row(&self, k: Option<usize>) -> &[f64] {
        match k {
            None => &self.init,
            Some(k) => &self.values[k * self.width()..(k + 1) * self.width()],
        }
    }

    /// The file's line of step `k` (`None`: the init line).
    pub fn line(&self, k: Option<usize>) -> usize {
        k.map_or(3, line_of_step)
    }

    /// Refuses a recording of another FMU or another instance.
    pub fn check_identity(&self, instance: &str, guid: &str) -> Result<(), RecordingError> {
        let mismatch = |message: String| RecordingError::Mismatch {
            file: self.file.clone(),
            message,
        };
        if self.identity.guid != guid {
            return Err(mismatch(format!(
                "it was recorded from an FMU with GUID {}, but instance '{instance}' is an FMU with GUID {guid}: a recording replays only the FMU it was made with; replay a recording of this FMU, or point the instance at the FMU recorded",
                self.identity.guid
            )));
        }
        if self.identity.instance != instance {
            return Err(mismatch(format!(
                "it is the recording of instance '{}', not of '{instance}'; use --replay {}={}",
                self.identity.instance,
                self.identity.instance,
                self.file.display()
            )));
        }
        Ok(())
    }
}
