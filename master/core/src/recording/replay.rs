//! The offline side: a slave that answers with a recording, and the pacer that
//! steps a run as the recording did.

use std::path::PathBuf;
use std::sync::{Arc, Mutex, MutexGuard};

use super::{Recording, RecordingError, Variables};
use crate::algorithm::RunError;
use crate::realtime::{Pacer, PacingSummary, StepStart};
use crate::slave::{Slave, SlaveError, SlaveResult, StateId, StepOutcome};
use crate::system::PortType;
use crate::time::{TICKS_PER_SECOND, TimeGrid};

/// Where a value a replayed instance is asked for comes from.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Slot {
    /// A recorded output: column in the recording's row.
    Output(usize),
    /// An input: index into the inputs the master has set.
    Input(usize),
}

/// The first input that differed from the recording.
#[derive(Debug, Clone, PartialEq)]
pub struct InputDifference {
    /// The step (`None`: at initialization).
    pub step: Option<u64>,
    pub time: f64,
    pub variable: String,
    pub recorded: f64,
    pub replayed: f64,
}

/// How a replay's inputs compared with the recording.
#[derive(Debug, Clone, PartialEq)]
pub struct ReplayReport {
    pub instance: String,
    pub recording: PathBuf,
    /// Steps replayed, of those recorded.
    pub steps: u64,
    pub recorded_steps: u64,
    /// Input values compared (inputs x (steps + initialization)).
    pub compared: u64,
    /// Steps (and initialization) at which some input differed.
    pub differing_steps: u64,
    pub first_difference: Option<InputDifference>,
    /// Largest |replayed - recorded| of any input (0 when identical).
    pub max_deviation: f64,
}

impl ReplayReport {
    /// Whether every input was bit-identical to the recorded one.
    pub fn identical(&self) -> bool {
        self.first_difference.is_none()
    }

    pub fn report(&self) -> String {
        let head = format!(
            "  replay of '{}' ({} of {} recorded steps, {}):",
            self.instance,
            self.steps,
            self.recorded_steps,
            self.recording.display()
        );
        match &self.first_difference {
            None => format!(
                "{head} its inputs were identical to the recorded ones at every step ({} values compared): the replay reproduced the run\n",
                self.compared
            ),
            Some(d) => format!(
                "{head} its inputs DIFFER from the recorded ones: first at {} (t = {} s), input '{}': recorded {:?}, replayed {:?}; {} of {} steps differ, max deviation {:e}\n",
                d.step
                    .map_or("initialization".to_string(), |k| format!("step {k}")),
                d.time,
                d.variable,
                d.recorded,
                d.replayed,
                self.differing_steps,
                self.steps + 1,
                self.max_deviation
            ),
        }
    }
}

#[derive(Debug)]
struct Check {
    instance: String,
    recording: PathBuf,
    recorded_steps: u64,
    input_names: Vec<String>,
    steps: u64,
    compared: u64,
    differing_steps: u64,
    first: Option<(Option<u64>, f64, usize, f64, f64)>,
    max_deviation: f64,
}

/// Shared between a [`ReplaySlave`] in the system and whoever reports on it.
#[derive(Debug, Clone)]
pub struct ReplayHandle(Arc<Mutex<Check>>);

impl ReplayHandle {
    fn lock(&self) -> MutexGuard<'_, Check> {
        self.0.lock().unwrap_or_else(|e| e.into_inner())
    }

    pub fn report(&self) -> ReplayReport {
        let c = self.lock();
        ReplayReport {
            instance: c.instance.clone(),
            recording: c.recording.clone(),
            steps: c.steps,
            recorded_steps: c.recorded_steps,
            compared: c.compared,
            differing_steps: c.differing_steps,
            first_difference: c
                .first
                .map(|(step, time, i, recorded, replayed)| InputDifference {
                    step,
                    time,
                    variable: c.input_names[i].clone(),
                    recorded,
                    replayed,
                }),
            max_deviation: c.max_deviation,
        }
    }
}

/// A hardware instance replayed from its recording: gets return the recorded
/// outputs of the step it is at (after initialization: those recorded then);
/// inputs it is given are kept and compared with the recorded ones at every step;
/// parameters are accepted and ignored (no FMU is instantiated). Its state is the
/// step it is at and its inputs, so it can save and restore it.
pub struct ReplaySlave {
    name: String,
    recording: Arc<Recording>,
    /// Sorted by value reference, per type.
    real: Vec<(u32, Slot)>,
    integer: Vec<(u32, Slot)>,
    boolean: Vec<(u32, Slot)>,
    /// Recording column of each input, and its value as set.
    input_columns: Vec<usize>,
    inputs: Vec<f64>,
    /// The recorded row the outputs come from (`None`: initialization).
    at: Option<usize>,
    next: usize,
    check: ReplayHandle,
    saved: Vec<(Option<usize>, usize, Vec<f64>)>,
}

impl ReplaySlave {
    /// Replays `recording` as instance `name`, whose `variables` come from its
    /// modelDescription; every variable must have its column in the recording.
    pub fn new(
        name: &str,
        recording: Arc<Recording>,
        variables: &Variables,
    ) -> Result<(ReplaySlave, ReplayHandle), RecordingError> {
        let missing = |what: &str, v: &str| RecordingError::Mismatch {
            file: recording.file.clone(),
            message: format!(
                "it has no column for {what} '{v}' of instance '{name}' (it has {} outputs and {} inputs): it was made with another FMU or another [record] list; record the run again",
                recording.outputs.len(),
                recording.inputs.len()
            ),
        };
        let (mut real, mut integer, mut boolean) = (Vec::new(), Vec::new(), Vec::new());
        let mut add = |kind: PortType, vr: u32, slot: Slot| match kind {
            PortType::Real => real.push((vr, slot)),
            PortType::Integer => integer.push((vr, slot)),
            PortType::Boolean => boolean.push((vr, slot)),
            PortType::String => {} // never: Variables::of has none
        };
        for v in &variables.outputs {
            let c = recording
                .outputs
                .iter()
                .position(|n| *n == v.name)
                .ok_or_else(|| missing("output", &v.name))?;
            check_kind(&recording, c, v.kind, &v.name)?;
            add(v.kind, v.vr, Slot::Output(c));
        }
        let n_out = recording.outputs.len();
        let mut input_columns = Vec::new();
        for (j, v) in variables.inputs.iter().enumerate() {
            let c = recording
                .inputs
                .iter()
                .position(|n| *n == v.name)
                .ok_or_else(|| missing("input", &v.name))?;
            input_columns.push(n_out + c);
            add(v.kind, v.vr, Slot::Input(j));
        }
        for t in [&mut real, &mut integer, &mut boolean] {
            t.sort_unstable_by_key(|&(vr, _)| vr);
        }
        let check = ReplayHandle(Arc::new(Mutex::new(Check {
            instance: name.to_owned(),
            recording: recording.file.clone(),
            recorded_steps: recording.steps() as u64,
            input_names: variables.inputs.iter().map(|v| v.name.clone()).collect(),
            steps: 0,
            compared: 0,
            differing_steps: 0,
            first: None,
            max_deviation: 0.0,
        })));
        let slave = ReplaySlave {
            name: name.to_owned(),
            inputs: variables.inputs.iter().map(|v| v.start).collect(),
            recording,
            real,
            integer,
            boolean,
            input_columns,
            at: None,
            next: 0,
            check: check.clone(),
            saved: Vec::new(),
        };
        Ok((slave, check))
    }

    fn err(&self, function: &str, message: String) -> SlaveError {
        SlaveError::new(&self.name, function, "replay", message)
    }

    fn value(&self, table: &[(u32, Slot)], vr: u32, function: &str) -> SlaveResult<f64> {
        let i = table
            .binary_search_by_key(&vr, |&(v, _)| v)
            .map_err(|_| {
                self.err(
                    function,
                    format!(
                        "value reference {vr} is not in the recording: a replay knows the instance's outputs and inputs only"
                    ),
                )
            })?;
        Ok(match table[i].1 {
            Slot::Output(c) => self.recording.row(self.at)[c],
            Slot::Input(j) => self.inputs[j],
        })
    }

    fn get<T>(
        &self,
        table: &[(u32, Slot)],
        vrs: &[u32],
        out: &mut [T],
        function: &str,
        convert: impl Fn(f64) -> T,
    ) -> SlaveResult<()> {
        for (o, &vr) in out.iter_mut().zip(vrs) {
            *o = convert(self.value(table, vr, function)?);
        }
        Ok(())
    }

    /// Sets inputs (other variables, such as parameters, are ignored).
    fn set(
        table: &[(u32, Slot)],
        inputs: &mut [f64],
        vrs: &[u32],
        values: impl Iterator<Item = f64>,
    ) {
        for (&vr, x) in vrs.iter().zip(values) {
            if let Ok(i) = table.binary_search_by_key(&vr, |&(v, _)| v)
                && let Slot::Input(j) = table[i].1
            {
                inputs[j] = x;
            }
        }
    }

    /// Compares the inputs with those recorded at `row` (`None`: initialization).
    fn compare(&self, row: Option<usize>, time: f64) {
        let recorded = self.recording.row(row);
        let mut c = self.check.lock();
        let mut differs = false;
        for (j, (&x, &col)) in self.inputs.iter().zip(&self.input_columns).enumerate() {
            let r = recorded[col];
            let same = x.to_bits() == r.to_bits() || (x.is_nan() && r.is_nan());
            if !same {
                differs = true;
                let d = (x - r).abs();
                c.max_deviation = c
                    .max_deviation
                    .max(if d.is_nan() { f64::INFINITY } else { d });
                if c.first.is_none() {
                    c.first = Some((row.map(|k| k as u64), time, j, r, x));
                }
            }
        }
        c.compared += self.inputs.len() as u64;
        if differs {
            c.differing_steps += 1;
        }
        if row.is_some() {
            c.steps += 1;
        }
    }
}

fn check_kind(
    recording: &Recording,
    column: usize,
    kind: PortType,
    name: &str,
) -> Result<(), RecordingError> {
    if kind == PortType::Real {
        return Ok(());
    }
    for k in std::iter::once(None).chain((0..recording.steps()).map(Some)) {
        let x = recording.row(k)[column];
        let ok = match kind {
            PortType::Integer => x.fract() == 0.0,
            _ => x == 0.0 || x == 1.0,
        };
        if !ok {
            return Err(RecordingError::Malformed {
                file: recording.file.clone(),
                line: recording.line(k),
                column: Some((6 + column, format!("output:{name}"))),
                message: format!(
                    "{x} is not a {} value, but '{name}' is {}",
                    if kind == PortType::Integer {
                        "whole"
                    } else {
                        "0 or 1"
                    },
                    if kind == PortType::Integer {
                        "an Integer"
                    } else {
                        "a Boolean"
                    }
                ),
            });
        }
    }
    Ok(())
}

impl Slave for ReplaySlave {
    fn name(&self) -> &str {
        &self.name
    }
    fn setup_experiment(&mut self, start: f64, _: Option<f64>, _: Option<f64>) -> SlaveResult<()> {
        let recorded = self.recording.identity.start;
        if start.to_bits() != recorded.to_bits() {
            return Err(self.err(
                "fmi2SetupExperiment",
                format!(
                    "the run starts at t = {start} s, but {} was recorded from t = {recorded} s; replay with the recorded start",
                    self.recording.file.display()
                ),
            ));
        }
        Ok(())
    }
    fn enter_initialization_mode(&mut self) -> SlaveResult<()> {
        Ok(())
    }
    fn exit_initialization_mode(&mut self) -> SlaveResult<()> {
        self.compare(None, self.recording.identity.start);
        Ok(())
    }
    fn get_real(&mut self, vrs: &[u32], out: &mut [f64]) -> SlaveResult<()> {
        self.get(&self.real, vrs, out, "fmi2GetReal", |x| x)
    }
    fn set_real(&mut self, vrs: &[u32], values: &[f64]) -> SlaveResult<()> {
        Self::set(&self.real, &mut self.inputs, vrs, values.iter().copied());
        Ok(())
    }
    fn get_integer(&mut self, vrs: &[u32], out: &mut [i32]) -> SlaveResult<()> {
        self.get(&self.integer, vrs, out, "fmi2GetInteger", |x| x as i32)
    }
    fn set_integer(&mut self, vrs: &[u32], values: &[i32]) -> SlaveResult<()> {
        Self::set(
            &self.integer,
            &mut self.inputs,
            vrs,
            values.iter().map(|&x| f64::from(x)),
        );
        Ok(())
    }
    fn get_boolean(&mut self, vrs: &[u32], out: &mut [bool]) -> SlaveResult<()> {
        self.get(&self.boolean, vrs, out, "fmi2GetBoolean", |x| x != 0.0)
    }
    fn set_boolean(&mut self, vrs: &[u32], values: &[bool]) -> SlaveResult<()> {
        Self::set(
            &self.boolean,
            &mut self.inputs,
            vrs,
            values.iter().map(|&x| x as u8 as f64),
        );
        Ok(())
    }
    fn set_string(&mut self, _: &[u32], _: &[&str]) -> SlaveResult<()> {
        Ok(())
    }
    fn do_step(&mut self, time: f64, step: f64) -> SlaveResult<StepOutcome> {
        let k = self.next;
        let rec = &self.recording;
        if k >= rec.steps() {
            return Err(self
                .err(
                    "fmi2DoStep",
                    format!(
                        "{} ends after {} steps (t = {} s): the run goes on longer than the recorded one",
                        rec.file.display(),
                        rec.steps(),
                        rec.identity.start
                            + rec.step_ends().last().copied().unwrap_or(0) as f64
                                / TICKS_PER_SECOND as f64
                    ),
                )
                .at(time));
        }
        let (t, h) = (rec.t(k), rec.h_ticks(k) as f64 / TICKS_PER_SECOND as f64);
        if time.to_bits() != t.to_bits() || step.to_bits() != h.to_bits() {
            return Err(self
                .err(
                    "fmi2DoStep",
                    format!(
                        "step {k} is asked from t = {time:?} s over {step:?} s, but was recorded from t = {t:?} s over {h:?} s ({} line {}): a replay must run the recorded steps; keep the experiment's start, step and algorithm",
                        rec.file.display(),
                        rec.line(Some(k))
                    ),
                )
                .at(time));
        }
        self.compare(Some(k), time);
        self.at = Some(k);
        self.next = k + 1;
        Ok(StepOutcome::Complete)
    }
    fn can_save_state(&self) -> bool {
        true
    }
    fn save_state(&mut self, into: Option<StateId>) -> SlaveResult<StateId> {
        match into {
            Some(id) => {
                let s = &mut self.saved[id.0];
                s.0 = self.at;
                s.1 = self.next;
                s.2.clone_from(&self.inputs);
                Ok(id)
            }
            None => {
                self.saved.push((self.at, self.next, self.inputs.clone()));
                Ok(StateId(self.saved.len() - 1))
            }
        }
    }
    fn restore_state(&mut self, id: StateId) -> SlaveResult<()> {
        let (at, next, inputs) = &self.saved[id.0];
        self.at = *at;
        self.next = *next;
        self.inputs.clone_from(inputs);
        Ok(())
    }
    fn terminate(&mut self) -> SlaveResult<()> {
        Ok(())
    }
}

/// A replay's pacer: the steps of the recording, as fast as they go.
#[derive(Debug)]
pub struct ReplaySchedule {
    ends: Vec<i64>,
}

impl ReplaySchedule {
    /// The recorded steps up to the grid's stop. Every recording must have the same
    /// steps; one that ends before the stop, or whose steps do not land on it, is
    /// refused.
    pub fn new(
        recordings: &[&Recording],
        grid: &TimeGrid,
    ) -> Result<ReplaySchedule, RecordingError> {
        let end = grid.steps as i64 * grid.step_ticks;
        let mut schedule: Option<(Vec<i64>, &Recording)> = None;
        for rec in recordings {
            let mismatch = |message: String| RecordingError::Mismatch {
                file: rec.file.clone(),
                message,
            };
            if rec.identity.start.to_bits() != grid.start.to_bits() {
                return Err(mismatch(format!(
                    "it was recorded from t = {} s, but the run starts at t = {} s; replay with start = {}",
                    rec.identity.start, grid.start, rec.identity.start
                )));
            }
            let mut ends = rec.step_ends();
            let last = ends.last().copied().unwrap_or(0);
            let at = |ticks: i64| grid.at_ticks(ticks);
            if last < end {
                let whole = last > 0 && last % grid.step_ticks == 0;
                return Err(mismatch(format!(
                    "it is shorter than the run: its {} steps end at t = {} s, but the run goes to stop = {} s (the recorded run {}){}",
                    rec.steps(),
                    at(last),
                    grid.stop(),
                    if rec.run == "completed" {
                        "was shorter".to_string()
                    } else {
                        "failed there".to_string()
                    },
                    if whole {
                        format!("; replay the part recorded with --set stop={}", at(last))
                    } else {
                        String::new()
                    }
                )));
            }
            let Ok(n) = ends.binary_search(&end) else {
                return Err(mismatch(format!(
                    "no recorded step ends at the run's stop = {} s (they end at ..., {} s, {} s, ...); replay with the recorded stop",
                    grid.stop(),
                    at(ends[ends.partition_point(|&e| e < end).saturating_sub(1)]),
                    at(ends[ends.partition_point(|&e| e < end)])
                )));
            };
            ends.truncate(n + 1);
            match &schedule {
                None => schedule = Some((ends, rec)),
                Some((first, other)) => {
                    if *first != ends {
                        let k = first
                            .iter()
                            .zip(&ends)
                            .position(|(a, b)| a != b)
                            .unwrap_or(0);
                        return Err(mismatch(format!(
                            "its steps differ from those of {} (first at step {k}): recordings replayed together must come from one run",
                            other.file.display()
                        )));
                    }
                }
            }
        }
        let (ends, _) = schedule.ok_or_else(|| RecordingError::Mismatch {
            file: PathBuf::new(),
            message: "a replay needs at least one recording".into(),
        })?;
        Ok(ReplaySchedule { ends })
    }

    /// Steps the replay takes.
    pub fn steps(&self) -> usize {
        self.ends.len()
    }

    /// Whether every step is one grid step (so multi-rate instances can replay).
    pub fn is_on_grid(&self, grid: &TimeGrid) -> bool {
        self.ends
            .iter()
            .enumerate()
            .all(|(n, &e)| e == (n as i64 + 1) * grid.step_ticks)
    }
}

impl Pacer for ReplaySchedule {
    fn start(&mut self, _: &TimeGrid) {}
    fn before_step(&mut self, n: u64, _: i64, _: &TimeGrid) -> Result<StepStart, RunError> {
        let to = *self.ends.get(n as usize).ok_or_else(|| {
            RunError::Setup(format!(
                "replay: the recording has no step {n} (it has {})",
                self.ends.len()
            ))
        })?;
        Ok(StepStart { to, lateness: 0.0 })
    }
    fn after_step(&mut self, _: u64) {}
    fn summary(&mut self) -> Option<PacingSummary> {
        None
    }
}
