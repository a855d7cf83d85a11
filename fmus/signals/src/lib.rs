//! Signals FMU (fmus/signals/README.md): one signal `s(t)` per instance, a
//! constant, step, ramp, pulse train, raised-cosine pulse or table, on outputs of
//! the three numeric types. It is what the master's sources compute: cosim-core's
//! `Signal` evaluates through [`shape`], and an experiment exported as an SSP
//! system puts one instance of this FMU where each source was, with the same
//! results bit for bit.
//!
//! The shapes are in [`shape`] (free of FMI); this file is the variable table and
//! the time rule ([`grid_time`]).

pub mod shape;

use fmu_kit::{
    Boolean, Context, DefaultExperiment, EnumItem, Enumeration, Integer, Model, ModelError,
    ModelInfo, Real, StateError, StateReader, StateWriter, StepOutcome, Store, StringVar,
    TableBuilder, Variables,
};
pub use shape::{
    Kind, Parameter, Shape, TableTextError, check_next_time, check_table, parse_table_text,
    table_text, table_value,
};

/// Ticks of the master's clock per second (cosim-core keeps time in whole ns).
const TICKS_PER_SECOND: f64 = 1e9;

/// The communication point `t + h` a step from `t` ends at, as the master's time
/// grid has it: `start + n / 1e9` for the whole number of nanoseconds `n` nearest
/// to `t + h - start`.
///
/// cosim-core keeps time in integer ns ticks and gives its sources (and records)
/// `start + ticks as f64 / 1e9`, which is not always the `f64` that `t + h` is
/// (`0.0002 + 0.0001 != 0.0003`). A signal evaluated at `t + h` would then differ
/// in its last bits from the master's source (and a table could take an event a
/// step later); evaluated here it is the same number. For a master whose times are not on a
/// nanosecond grid this moves the time by at most half a nanosecond.
pub fn grid_time(start: f64, t: f64, h: f64) -> f64 {
    start + ((t + h - start) * TICKS_PER_SECOND).round() / TICKS_PER_SECOND
}

/// The values of `kind`, by name (an FMI Enumeration): the experiment file's kinds.
pub static KINDS: Enumeration = Enumeration {
    name: "Signals.Kind",
    description: "The signal's shape",
    items: &[
        item(Kind::Constant),
        item(Kind::Step),
        item(Kind::Ramp),
        item(Kind::PulseTrain),
        item(Kind::CosinePulse),
        item(Kind::Table),
    ],
};

const fn item(kind: Kind) -> EnumItem {
    EnumItem {
        name: kind.name(),
        value: kind as i32,
        description: kind.summary(),
    }
}

/// Every variable of the model, in value-reference order. The parameters are named
/// as the keys of an experiment file's `signal = { kind = ..., ... }`; each kind
/// reads only its own.
#[derive(Debug, Clone, Copy, Variables)]
pub struct Vars {
    /// The shape: 0 constant, 1 step, 2 ramp, 3 pulse_train, 4 cosine_pulse, 5 table
    #[parameter(start = Kind::Constant as i32, enumeration = KINDS)]
    pub kind: Integer,
    /// constant: the value
    #[parameter(start = 0.0)]
    pub value: Real,
    /// step: the switching time; ramp: the start of the ramp; pulse_train: the first
    /// rising edge; cosine_pulse: the start of the pulse
    #[parameter(start = 0.0, unit = "s")]
    pub t0: Real,
    /// ramp: the end of the ramp (> t0)
    #[parameter(start = 1.0, unit = "s")]
    pub t1: Real,
    /// step: the value before t0
    #[parameter(start = 0.0)]
    pub before: Real,
    /// step: the value from t0 on
    #[parameter(start = 1.0)]
    pub after: Real,
    /// ramp: the value up to t0
    #[parameter(start = 0.0)]
    pub from: Real,
    /// ramp: the value from t1 on
    #[parameter(start = 1.0)]
    pub to: Real,
    /// pulse_train: the period (> 0)
    #[parameter(start = 1.0, unit = "s")]
    pub period: Real,
    /// pulse_train: how long each pulse is high (0 to period)
    #[parameter(start = 0.5, unit = "s")]
    pub width: Real,
    /// pulse_train: the value between pulses and before t0
    #[parameter(start = 0.0)]
    pub low: Real,
    /// pulse_train: the value during a pulse
    #[parameter(start = 1.0)]
    pub high: Real,
    /// cosine_pulse: the pulse's length (> 0)
    #[parameter(start = 1.0, unit = "s")]
    pub duration: Real,
    /// cosine_pulse: the peak, at t0 + duration/2
    #[parameter(start = 1.0)]
    pub amplitude: Real,
    /// table: the rows as "t y;t y;..." (time in s, value; times never decreasing, a
    /// time on two rows is a jump there)
    #[parameter(start = "")]
    pub table: StringVar,
    /// table: hold each row's value until the next row instead of interpolating
    #[parameter(start = false)]
    pub hold: Boolean,
    /// s(t) at the communication point
    #[output]
    pub y: Real,
    /// s(t) rounded to the nearest integer (halves away from zero), as the master
    /// drives an Integer input from a source
    #[output]
    pub y_integer: Integer,
    /// s(t) != 0, as the master drives a Boolean input from a source
    #[output]
    pub y_boolean: Boolean,
}

/// The FMU model: the parameters stay in the store; the table's rows are read once,
/// at initialization.
#[derive(Debug, Clone)]
pub struct Signals {
    v: Vars,
    /// `fmi2SetupExperiment`'s startTime: the origin of [`grid_time`].
    start: f64,
    /// The rows of `table` (kind table only; empty otherwise).
    times: Vec<f64>,
    values: Vec<f64>,
}

impl Signals {
    /// The signal the parameters in `s` describe (a table's rows as last read).
    pub fn shape(&self, s: &Store) -> Result<Shape<'_>, ModelError> {
        let v = &self.v;
        let kind = Kind::from_value(s[v.kind]).ok_or_else(|| {
            ModelError::new(format!(
                "kind = {}: there are kinds 0 (constant) to 5 (table)",
                s[v.kind]
            ))
        })?;
        Ok(match kind {
            Kind::Constant => Shape::Constant { value: s[v.value] },
            Kind::Step => Shape::Step {
                t0: s[v.t0],
                before: s[v.before],
                after: s[v.after],
            },
            Kind::Ramp => Shape::Ramp {
                t0: s[v.t0],
                t1: s[v.t1],
                from: s[v.from],
                to: s[v.to],
            },
            Kind::PulseTrain => Shape::PulseTrain {
                t0: s[v.t0],
                period: s[v.period],
                width: s[v.width],
                low: s[v.low],
                high: s[v.high],
            },
            Kind::CosinePulse => Shape::CosinePulse {
                t0: s[v.t0],
                duration: s[v.duration],
                amplitude: s[v.amplitude],
            },
            Kind::Table => Shape::Table {
                times: &self.times,
                values: &self.values,
                hold: s[v.hold],
            },
        })
    }

    /// The outputs at time `t`.
    fn write(&self, s: &mut Store, t: f64) -> Result<(), ModelError> {
        let y = self.shape(s)?.value(t);
        s[self.v.y] = y;
        // As cosim-core's system.rs drives Integer and Boolean inputs from a source.
        s[self.v.y_integer] = y.round() as i32;
        s[self.v.y_boolean] = y != 0.0;
        Ok(())
    }
}

impl Model for Signals {
    type Vars = Vars;

    const INFO: ModelInfo = ModelInfo {
        model_identifier: "signals",
        model_name: "Signal source: constant, step, ramp, pulse train, raised-cosine pulse or table",
        description: "One signal s(t) on a Real, an Integer (rounded) and a Boolean (s != 0) output, as the cosim master's sources compute it",
        author: "bio-robotics co-simulation toolkit",
        version: env!("CARGO_PKG_VERSION"),
        default_experiment: DefaultExperiment {
            start_time: 0.0,
            stop_time: 1.0,
            step_size: 1e-3,
            tolerance: None,
        },
    };

    fn declare(t: &mut TableBuilder) -> Vars {
        // No inputs: every output follows the parameters and time alone.
        Vars::declare(t)
    }

    fn new(v: Vars, context: &Context) -> Result<Self, ModelError> {
        Ok(Signals {
            v,
            start: context.start_time,
            times: Vec::new(),
            values: Vec::new(),
        })
    }

    fn initialize(&mut self, s: &mut Store, context: &Context) -> Result<(), ModelError> {
        self.start = context.start_time;
        let v = &self.v;
        let kind = Kind::from_value(s[v.kind]);
        (self.times, self.values) = if kind == Some(Kind::Table) {
            parse_table_text(s.string(v.table)).map_err(|e| {
                ModelError::new(format!(
                    "kind = table: parameter table \"{}\": {e}",
                    s.string(v.table)
                ))
            })?
        } else {
            (Vec::new(), Vec::new())
        };
        let shape = self.shape(s)?;
        shape
            .check()
            .map_err(|why| ModelError::new(format!("kind = {}: {why}", shape.kind())))?;
        self.write(s, self.start)
    }

    fn calculate(&mut self, s: &mut Store, time: f64) -> Result<(), ModelError> {
        self.write(s, grid_time(self.start, time, 0.0))
    }

    fn do_step(&mut self, s: &mut Store, time: f64, step: f64) -> Result<StepOutcome, ModelError> {
        self.write(s, grid_time(self.start, time, step))?;
        Ok(StepOutcome::Complete)
    }

    fn save_state(&self, w: &mut StateWriter) {
        w.f64(self.start);
        w.u64(self.times.len() as u64);
        for (&t, &y) in self.times.iter().zip(&self.values) {
            w.f64(t);
            w.f64(y);
        }
    }

    fn load_state(&mut self, r: &mut StateReader<'_>) -> Result<(), StateError> {
        let start = r.f64()?;
        let n = r.u64()?;
        // Grown row by row: a corrupt count fails at the end of the data, not in
        // an allocation.
        let (mut times, mut values) = (Vec::new(), Vec::new());
        for _ in 0..n {
            times.push(r.f64()?);
            values.push(r.f64()?);
        }
        if n > 0 {
            check_table(&times, &values)
                .map_err(|e| StateError(format!("serialized signals state is corrupt: {e}")))?;
        }
        self.start = start;
        (self.times, self.values) = (times, values);
        Ok(())
    }
}

fmu_kit::export_fmu!(Signals);
