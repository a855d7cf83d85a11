//! The wired system: slaves, the connections between their ports, the signal
//! sources driving unconnected inputs, and the buffers values travel through.
//!
//! Connections are compiled at construction into per-slave port lists, so that a
//! step moves values with one `get`/`set` call per slave and base type and no
//! allocation.

use std::time::{Duration, Instant};

use crate::observer::StringTable;
use crate::slave::{Slave, SlaveResult, StepOutcome};

/// The base types of ports: Real, Integer and Boolean are connected, recorded
/// and driven by sources; String is recorded and driven by sources (a table of
/// texts), never connected, and never in a recording of a hardware instance.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum PortType {
    Real,
    Integer,
    Boolean,
    String,
}

/// A variable of a slave: slave index and value reference.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Port {
    pub slave: usize,
    pub vr: u32,
}

/// `to = from * gain + offset` (Integer and Boolean connections copy unchanged).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Connection {
    pub from: Port,
    pub to: Port,
    pub kind: PortType,
    pub gain: f64,
    pub offset: f64,
}

/// A time signal driving an input.
pub type SignalFn = Box<dyn Fn(f64) -> f64 + Send + Sync>;

pub struct Source {
    pub to: Port,
    pub kind: PortType,
    /// For a String input: `signal` gives the index of the text here.
    pub texts: Option<std::sync::Arc<[String]>>,
    pub signal: SignalFn,
}

/// A variable to record.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Probe {
    pub port: Port,
    pub kind: PortType,
}

#[derive(Debug, Clone, Copy)]
struct Link {
    src_slave: usize,
    src_index: usize,
    dst_index: usize,
    gain: f64,
    offset: f64,
}

/// One typed group of variables of one slave: value references and values.
#[derive(Debug, Default, Clone)]
struct Group<T> {
    vrs: Vec<u32>,
    values: Vec<T>,
}

impl<T: Default + Clone> Group<T> {
    /// Index of `vr`, adding it if new.
    fn index(&mut self, vr: u32) -> usize {
        match self.vrs.iter().position(|&v| v == vr) {
            Some(i) => i,
            None => {
                self.vrs.push(vr);
                self.values.push(T::default());
                self.vrs.len() - 1
            }
        }
    }
}

#[derive(Debug, Default)]
struct Ports {
    out_real: Group<f64>,
    out_int: Group<i32>,
    out_bool: Group<bool>,
    in_real: Group<f64>,
    in_int: Group<i32>,
    in_bool: Group<bool>,
    /// Links ending at this slave, by type.
    real_links: Vec<Link>,
    int_links: Vec<Link>,
    bool_links: Vec<Link>,
    /// Sources driving this slave: (source index, input index).
    sources: Vec<(usize, usize, PortType)>,
    /// Recorded variables: (group, index) per probe, into `rec_*`.
    rec_real: Group<f64>,
    rec_int: Group<i32>,
    rec_bool: Group<bool>,
    rec_string: Group<String>,
    /// String inputs driven by sources, and whether one changed since they were
    /// last set (texts are set only then: building the call allocates).
    in_string: Group<String>,
    in_string_changed: bool,
}

/// Where a probe's value lives.
#[derive(Debug, Clone, Copy)]
struct ProbeSlot {
    slave: usize,
    kind: PortType,
    index: usize,
}

/// A recorded String variable: its table of values and the last one seen (most
/// samples repeat it: no lock, no allocation then).
#[derive(Debug)]
struct StringProbe {
    table: std::sync::Arc<StringTable>,
    last: Option<(String, f64)>,
}

/// A copy of every slave's output buffers, for rollback.
#[derive(Debug, Default, Clone)]
pub struct OutputBuffers {
    real: Vec<f64>,
    int: Vec<i32>,
    bool: Vec<bool>,
}

/// The wired system the algorithms step.
pub struct System {
    slaves: Vec<Box<dyn Slave>>,
    ports: Vec<Ports>,
    sources: Vec<Source>,
    probes: Vec<ProbeSlot>,
    /// Per probe, for String ones.
    string_probes: Vec<Option<StringProbe>>,
    /// Time spent inside each slave's `do_step`.
    step_time: Vec<Duration>,
    step_calls: Vec<u64>,
    /// Of `step_calls`, those timed (`step_time` is their sum).
    timed_calls: Vec<u64>,
    /// Whether the next doSteps are timed ([`System::time_steps`]).
    timed: bool,
    /// Each slave's communication step in experiment steps (multi-rate; 1: every step).
    step_multiple: Vec<u64>,
    /// Slaves that have stepped past the current time: their outputs, connected and
    /// recorded, stay as they were until the others reach the end of that step.
    pending: Vec<bool>,
    /// Which call the run is in, for a watchdog on another thread.
    liveness: std::sync::Arc<Liveness>,
}

impl System {
    /// Wires `slaves` with `connections` and `sources`, and prepares recording of `probes`.
    pub fn new(
        slaves: Vec<Box<dyn Slave>>,
        connections: &[Connection],
        sources: Vec<Source>,
        probes: &[Probe],
    ) -> Self {
        let n = slaves.len();
        let mut ports: Vec<Ports> = (0..n).map(|_| Ports::default()).collect();
        for c in connections {
            let (src_index, dst_index) = match c.kind {
                // Refused when the experiment is resolved.
                PortType::String => continue,
                PortType::Real => (
                    ports[c.from.slave].out_real.index(c.from.vr),
                    ports[c.to.slave].in_real.index(c.to.vr),
                ),
                PortType::Integer => (
                    ports[c.from.slave].out_int.index(c.from.vr),
                    ports[c.to.slave].in_int.index(c.to.vr),
                ),
                PortType::Boolean => (
                    ports[c.from.slave].out_bool.index(c.from.vr),
                    ports[c.to.slave].in_bool.index(c.to.vr),
                ),
            };
            let link = Link {
                src_slave: c.from.slave,
                src_index,
                dst_index,
                gain: c.gain,
                // A zero offset is added as -0.0: x + (-0.0) is x for every x, where
                // x + 0.0 makes -0.0 into +0.0. So a plain connection copies its value
                // as a source sets it (the signals FMU in place of a source gives
                // the input the same bits).
                offset: if c.offset == 0.0 { -0.0 } else { c.offset },
            };
            let p = &mut ports[c.to.slave];
            match c.kind {
                PortType::Real => p.real_links.push(link),
                PortType::Integer => p.int_links.push(link),
                PortType::Boolean => p.bool_links.push(link),
                PortType::String => {}
            }
        }
        for (i, s) in sources.iter().enumerate() {
            let p = &mut ports[s.to.slave];
            let index = match s.kind {
                PortType::Real => p.in_real.index(s.to.vr),
                PortType::Integer => p.in_int.index(s.to.vr),
                PortType::Boolean => p.in_bool.index(s.to.vr),
                PortType::String => {
                    p.in_string_changed = true; // set at least once
                    p.in_string.index(s.to.vr)
                }
            };
            p.sources.push((i, index, s.kind));
        }
        let probes: Vec<ProbeSlot> = probes
            .iter()
            .map(|pr| {
                let p = &mut ports[pr.port.slave];
                let index = match pr.kind {
                    PortType::Real => p.rec_real.index(pr.port.vr),
                    PortType::Integer => p.rec_int.index(pr.port.vr),
                    PortType::Boolean => p.rec_bool.index(pr.port.vr),
                    PortType::String => p.rec_string.index(pr.port.vr),
                };
                ProbeSlot {
                    slave: pr.port.slave,
                    kind: pr.kind,
                    index,
                }
            })
            .collect();
        let string_probes = probes
            .iter()
            .map(|pr: &ProbeSlot| {
                (pr.kind == PortType::String).then(|| StringProbe {
                    table: std::sync::Arc::default(),
                    last: None,
                })
            })
            .collect();
        System {
            slaves,
            ports,
            sources,
            probes,
            string_probes,
            step_time: vec![Duration::ZERO; n],
            step_calls: vec![0; n],
            timed_calls: vec![0; n],
            timed: true,
            step_multiple: vec![1; n],
            pending: vec![false; n],
            liveness: std::sync::Arc::default(),
        }
    }

    /// What a watchdog on another thread reads to tell a run that stopped moving
    /// (an FMU that hangs) and where: steps completed, the slave in `do_step`.
    pub fn liveness(&self) -> std::sync::Arc<Liveness> {
        self.liveness.clone()
    }

    /// Counts a completed communication step (for [`System::liveness`]).
    pub fn step_done(&self) {
        self.liveness.step_done();
    }

    /// The pacer's lateness and missed count for the step about to run (for
    /// [`System::liveness`]).
    pub fn note_pacing(&self, lateness: f64, missed: u64) {
        self.liveness.note_pacing(lateness, missed);
    }

    /// Gives slave `i` a communication step of `multiples[i]` experiment steps.
    pub fn set_step_multiples(&mut self, multiples: &[u64]) {
        assert_eq!(multiples.len(), self.len());
        assert!(multiples.iter().all(|&m| m >= 1));
        self.step_multiple = multiples.to_vec();
    }

    /// Slave `i`'s communication step, in experiment steps.
    pub fn step_multiple(&self, i: usize) -> u64 {
        self.step_multiple[i]
    }

    /// Whether some slave steps less often than every communication point.
    pub fn is_multirate(&self) -> bool {
        self.step_multiple.iter().any(|&m| m > 1)
    }

    /// Marks slave `i` as having stepped past the current time (or not any more).
    pub fn set_pending(&mut self, i: usize, pending: bool) {
        self.pending[i] = pending;
    }

    pub fn is_pending(&self, i: usize) -> bool {
        self.pending[i]
    }

    pub fn len(&self) -> usize {
        self.slaves.len()
    }

    pub fn is_empty(&self) -> bool {
        self.slaves.is_empty()
    }

    pub fn slave(&mut self, i: usize) -> &mut dyn Slave {
        self.slaves[i].as_mut()
    }

    pub fn slaves_mut(&mut self) -> &mut [Box<dyn Slave>] {
        &mut self.slaves
    }

    pub fn name(&self, i: usize) -> &str {
        self.slaves[i].name()
    }

    /// Whether slave `to` reads any output of slave `from` (for ordering).
    pub fn depends_on(&self, to: usize, from: usize) -> bool {
        let p = &self.ports[to];
        p.real_links
            .iter()
            .chain(&p.int_links)
            .chain(&p.bool_links)
            .any(|l| l.src_slave == from)
    }

    /// Reads the connected outputs of slave `i`.
    pub fn read_outputs(&mut self, i: usize) -> SlaveResult<()> {
        let (s, p) = (&mut self.slaves[i], &mut self.ports[i]);
        if !p.out_real.vrs.is_empty() {
            s.get_real(&p.out_real.vrs, &mut p.out_real.values)?;
        }
        if !p.out_int.vrs.is_empty() {
            s.get_integer(&p.out_int.vrs, &mut p.out_int.values)?;
        }
        if !p.out_bool.vrs.is_empty() {
            s.get_boolean(&p.out_bool.vrs, &mut p.out_bool.values)?;
        }
        Ok(())
    }

    pub fn read_all_outputs(&mut self) -> SlaveResult<()> {
        (0..self.len()).try_for_each(|i| self.read_outputs(i))
    }

    /// Computes slave `i`'s connected inputs from the current output buffers and
    /// its sourced inputs at time `t` (no call into any slave).
    pub fn compute_inputs(&mut self, i: usize, t: f64) {
        for k in 0..self.ports[i].real_links.len() {
            let l = self.ports[i].real_links[k];
            let v = self.ports[l.src_slave].out_real.values[l.src_index];
            self.ports[i].in_real.values[l.dst_index] = v * l.gain + l.offset;
        }
        for k in 0..self.ports[i].int_links.len() {
            let l = self.ports[i].int_links[k];
            self.ports[i].in_int.values[l.dst_index] =
                self.ports[l.src_slave].out_int.values[l.src_index];
        }
        for k in 0..self.ports[i].bool_links.len() {
            let l = self.ports[i].bool_links[k];
            self.ports[i].in_bool.values[l.dst_index] =
                self.ports[l.src_slave].out_bool.values[l.src_index];
        }
        let p = &mut self.ports[i];
        for &(src, index, kind) in &p.sources {
            let source = &self.sources[src];
            let v = (source.signal)(t);
            match kind {
                PortType::Real => p.in_real.values[index] = v,
                PortType::Integer => p.in_int.values[index] = v.round() as i32,
                PortType::Boolean => p.in_bool.values[index] = v != 0.0,
                PortType::String => {
                    let text = source
                        .texts
                        .as_ref()
                        .and_then(|texts| texts.get(v as usize))
                        .map_or("", String::as_str);
                    let value = &mut p.in_string.values[index];
                    if value != text {
                        text.clone_into(value);
                        p.in_string_changed = true;
                    }
                }
            }
        }
    }

    /// Sets slave `i`'s inputs from the input buffers.
    pub fn write_inputs(&mut self, i: usize) -> SlaveResult<()> {
        let (s, p) = (&mut self.slaves[i], &mut self.ports[i]);
        if !p.in_real.vrs.is_empty() {
            s.set_real(&p.in_real.vrs, &p.in_real.values)?;
        }
        if !p.in_int.vrs.is_empty() {
            s.set_integer(&p.in_int.vrs, &p.in_int.values)?;
        }
        if !p.in_bool.vrs.is_empty() {
            s.set_boolean(&p.in_bool.vrs, &p.in_bool.values)?;
        }
        if p.in_string_changed {
            let texts: Vec<&str> = p.in_string.values.iter().map(String::as_str).collect();
            s.set_string(&p.in_string.vrs, &texts)?;
            p.in_string_changed = false;
        }
        Ok(())
    }

    /// Real input values of every slave, concatenated (for convergence checks).
    pub fn real_inputs(&self, out: &mut Vec<f64>) {
        out.clear();
        for p in &self.ports {
            out.extend_from_slice(&p.in_real.values);
        }
    }

    /// Overwrites the Real input buffers from a vector made by [`System::real_inputs`].
    pub fn set_real_input_buffers(&mut self, values: &[f64]) {
        let mut k = 0;
        for p in &mut self.ports {
            let n = p.in_real.values.len();
            p.in_real.values.copy_from_slice(&values[k..k + n]);
            k += n;
        }
    }

    /// Copies every slave's output buffers (for rollback).
    pub fn save_output_buffers(&self, into: &mut OutputBuffers) {
        into.real.clear();
        into.int.clear();
        into.bool.clear();
        for p in &self.ports {
            into.real.extend_from_slice(&p.out_real.values);
            into.int.extend_from_slice(&p.out_int.values);
            into.bool.extend_from_slice(&p.out_bool.values);
        }
    }

    /// Puts back output buffers saved by [`System::save_output_buffers`].
    pub fn restore_output_buffers(&mut self, from: &OutputBuffers) {
        // The slaves were rolled back too: their String inputs are set again.
        for p in &mut self.ports {
            p.in_string_changed |= !p.in_string.vrs.is_empty();
        }
        let (mut r, mut i, mut b) = (0, 0, 0);
        for p in &mut self.ports {
            let (nr, ni, nb) = (
                p.out_real.values.len(),
                p.out_int.values.len(),
                p.out_bool.values.len(),
            );
            p.out_real.values.copy_from_slice(&from.real[r..r + nr]);
            p.out_int.values.copy_from_slice(&from.int[i..i + ni]);
            p.out_bool.values.copy_from_slice(&from.bool[b..b + nb]);
            (r, i, b) = (r + nr, i + ni, b + nb);
        }
    }

    /// Slave and value reference of the `k`-th value of [`System::real_outputs`].
    pub fn real_output_port(&self, k: usize) -> Option<Port> {
        let mut k = k;
        for (slave, p) in self.ports.iter().enumerate() {
            if k < p.out_real.vrs.len() {
                return Some(Port {
                    slave,
                    vr: p.out_real.vrs[k],
                });
            }
            k -= p.out_real.vrs.len();
        }
        None
    }

    /// Real output buffers of every slave, concatenated.
    pub fn real_outputs(&self, out: &mut Vec<f64>) {
        out.clear();
        for p in &self.ports {
            out.extend_from_slice(&p.out_real.values);
        }
    }

    /// An initialization call `f` into slave `i`, seen by [`Liveness`].
    pub fn initialization_call<T>(
        &mut self,
        i: usize,
        f: impl FnOnce(&mut dyn Slave) -> SlaveResult<T>,
    ) -> SlaveResult<T> {
        self.liveness.enter_initialization(i);
        let r = f(self.slaves[i].as_mut());
        self.liveness.leave_initialization();
        r
    }

    /// Steps slave `i`, timing the call; a discard or failure is an error naming
    /// the instance, the function and the time.
    pub fn step_slave(&mut self, i: usize, t: f64, h: f64) -> SlaveResult<StepOutcome> {
        if !self.timed {
            self.liveness.enter(i, t);
            let r = self.slaves[i].do_step(t, h);
            self.liveness.leave();
            self.step_calls[i] += 1;
            return r;
        }
        let start = Instant::now();
        self.liveness.enter(i, t);
        let r = self.slaves[i].do_step(t, h);
        self.liveness.leave();
        self.step_time[i] += start
            .elapsed()
            .saturating_sub(crate::execution::clock_cost());
        self.step_calls[i] += 1;
        self.timed_calls[i] += 1;
        r
    }

    /// Whether the doSteps from now on are timed (each timed call costs two clock
    /// reads, tens of ns: an offline run times one step in
    /// [`crate::execution::TIMING_EVERY`], [`System::step_times`] scales up).
    pub fn time_steps(&mut self, on: bool) {
        self.timed = on;
    }

    /// Steps every slave in index order (Jacobi without threads), as calling
    /// [`System::step_slave`] for each would, but with one clock read per call
    /// plus one instead of two per call: the end of one call's timing is the
    /// start of the next one's (the few instructions between two calls count as
    /// the next call's). A failure stops the loop at once, naming the slave; the
    /// first non-complete outcome is returned with its slave index, and the
    /// slaves after it still step.
    pub fn step_all_sequential(
        &mut self,
        t: f64,
        h: f64,
    ) -> SlaveResult<Option<(usize, StepOutcome)>> {
        let mut first_incomplete = None;
        if !self.timed {
            let live = &self.liveness;
            for (i, (s, calls)) in self.slaves.iter_mut().zip(&mut self.step_calls).enumerate() {
                live.enter(i, t);
                let r = s.do_step(t, h);
                live.leave();
                *calls += 1;
                let outcome = r?;
                if outcome != StepOutcome::Complete && first_incomplete.is_none() {
                    first_incomplete = Some((i, outcome));
                }
            }
            return Ok(first_incomplete);
        }
        let mut last = Instant::now();
        let timing = self
            .step_time
            .iter_mut()
            .zip(self.step_calls.iter_mut().zip(self.timed_calls.iter_mut()));
        let live = &self.liveness;
        for (i, (s, (time, (calls, timed)))) in self.slaves.iter_mut().zip(timing).enumerate() {
            live.enter(i, t);
            let r = s.do_step(t, h);
            live.leave();
            let now = Instant::now();
            *time += now
                .duration_since(last)
                .saturating_sub(crate::execution::clock_cost());
            *calls += 1;
            *timed += 1;
            last = now;
            let outcome = r?;
            if outcome != StepOutcome::Complete && first_incomplete.is_none() {
                first_incomplete = Some((i, outcome));
            }
        }
        Ok(first_incomplete)
    }

    /// Steps every slave on `workers`' threads (for Jacobi), as
    /// [`System::step_all_sequential`] does one after the other: a failure is
    /// returned after every slave is back (the first by slave index), else the
    /// first non-complete outcome with its slave index.
    pub fn step_all_parallel(
        &mut self,
        workers: &mut crate::algorithm::Workers,
        t: f64,
        h: f64,
    ) -> SlaveResult<Option<(usize, StepOutcome)>> {
        let mut first_incomplete = None;
        let (times, calls, timed) = (
            &mut self.step_time,
            &mut self.step_calls,
            &mut self.timed_calls,
        );
        self.liveness.enter(Liveness::SEVERAL, t);
        let live = &self.liveness;
        // The workers time every call (on their own threads).
        let r = workers.step_all(
            &mut self.slaves,
            t,
            h,
            |i, d| {
                times[i] += d;
                calls[i] += 1;
                timed[i] += 1;
            },
            |i, r| {
                let outcome = r?;
                if outcome != StepOutcome::Complete && first_incomplete.is_none() {
                    first_incomplete = Some((i, outcome));
                }
                Ok(())
            },
        );
        live.leave();
        r?;
        Ok(first_incomplete)
    }

    /// Reads every recorded variable into `row` (as f64), one call per slave and type.
    /// A slave in the middle of a longer step of its own keeps its last recorded
    /// values (its outputs already belong to the end of that step).
    #[inline]
    pub fn sample(&mut self, row: &mut Vec<f64>) -> SlaveResult<()> {
        if self.probes.is_empty() {
            row.clear();
            return Ok(());
        }
        for ((s, p), &pending) in self
            .slaves
            .iter_mut()
            .zip(&mut self.ports)
            .zip(&self.pending)
        {
            if pending {
                continue;
            }
            if !p.rec_real.vrs.is_empty() {
                s.get_real(&p.rec_real.vrs, &mut p.rec_real.values)?;
            }
            if !p.rec_int.vrs.is_empty() {
                s.get_integer(&p.rec_int.vrs, &mut p.rec_int.values)?;
            }
            if !p.rec_bool.vrs.is_empty() {
                s.get_boolean(&p.rec_bool.vrs, &mut p.rec_bool.values)?;
            }
            if !p.rec_string.vrs.is_empty() {
                s.get_string(&p.rec_string.vrs, &mut p.rec_string.values)?;
            }
        }
        row.clear();
        // `extend` of an exact-size iterator: one capacity check, not one per probe.
        let ports = &self.ports;
        row.extend(
            self.probes
                .iter()
                .zip(&mut self.string_probes)
                .map(|(pr, sp)| {
                    let p = &ports[pr.slave];
                    match pr.kind {
                        PortType::Real => p.rec_real.values[pr.index],
                        PortType::Integer => p.rec_int.values[pr.index] as f64,
                        PortType::Boolean => p.rec_bool.values[pr.index] as u8 as f64,
                        PortType::String => {
                            let value = &p.rec_string.values[pr.index];
                            match sp {
                                Some(StringProbe {
                                    last: Some((text, code)),
                                    ..
                                }) if text == value => *code,
                                Some(sp) => {
                                    let code = sp.table.code(value);
                                    sp.last = Some((value.clone(), code));
                                    code
                                }
                                None => f64::NAN,
                            }
                        }
                    }
                }),
        );
        Ok(())
    }

    /// Per probe, the table of values of a String one (rows hold indices into it).
    pub fn string_tables(&self) -> Vec<Option<std::sync::Arc<StringTable>>> {
        self.string_probes
            .iter()
            .map(|sp| sp.as_ref().map(|sp| sp.table.clone()))
            .collect()
    }

    pub fn probe_count(&self) -> usize {
        self.probes.len()
    }

    /// Time spent in each slave's `do_step` so far, and the number of calls.
    /// Per slave: its name, the time inside its doSteps (of the calls timed,
    /// scaled to all its calls when only some were: [`System::time_steps`]) and
    /// its number of calls.
    pub fn step_times(&self) -> impl Iterator<Item = (&str, Duration, u64)> {
        self.slaves
            .iter()
            .zip(&self.step_time)
            .zip(self.step_calls.iter().zip(&self.timed_calls))
            .map(|((s, d), (&n, &timed))| (s.name(), scaled(*d, n, timed), n))
    }

    pub fn total_step_time(&self) -> Duration {
        self.step_times().map(|(_, d, _)| d).sum()
    }
}

/// `d`, measured over `timed` of `all` calls, as an estimate for all of them.
fn scaled(d: Duration, all: u64, timed: u64) -> Duration {
    match timed {
        0 => Duration::ZERO,
        t if t == all => d,
        t => d.mul_f64(all as f64 / t as f64),
    }
}

/// Where a run is, for a watchdog on another thread (`cosim run --step-timeout`):
/// the steps completed and the slave inside `do_step` (relaxed atomics, a few per
/// step: nothing the loop waits for).
#[derive(Debug, Default)]
pub struct Liveness {
    steps: std::sync::atomic::AtomicU64,
    /// The slave in `do_step` plus one (0: none; `SEVERAL`: the parallel workers').
    stepping: std::sync::atomic::AtomicUsize,
    /// The time the step started at (f64 bits).
    time: std::sync::atomic::AtomicU64,
    /// The slave is in an initialization call, not in `do_step`.
    initializing: std::sync::atomic::AtomicBool,
    /// The pacer's deadlines missed so far, and how late the newest step started
    /// (ns): what a live view shows of a real-time run.
    missed: std::sync::atomic::AtomicU64,
    lateness_ns: std::sync::atomic::AtomicU64,
}

/// What [`Liveness::now`] sees.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Activity {
    /// Not inside a slave's `do_step` (initialization, an exchange, observers).
    Between,
    /// Slave `i` is in `do_step` from time `t`.
    Stepping { slave: usize, time: f64 },
    /// The parallel workers are stepping every slave from time `t`.
    SteppingAll { time: f64 },
    /// Slave `i` is in an initialization call (fmi2SetupExperiment,
    /// fmi2EnterInitializationMode, fmi2ExitInitializationMode).
    Initializing { slave: usize },
}

impl Liveness {
    const SEVERAL: usize = usize::MAX - 1;

    fn enter(&self, slave: usize, t: f64) {
        use std::sync::atomic::Ordering::Relaxed;
        self.time.store(t.to_bits(), Relaxed);
        self.stepping.store(slave.wrapping_add(1), Relaxed);
    }

    fn leave(&self) {
        self.stepping.store(0, std::sync::atomic::Ordering::Relaxed);
    }

    fn enter_initialization(&self, slave: usize) {
        use std::sync::atomic::Ordering::Relaxed;
        self.initializing.store(true, Relaxed);
        self.stepping.store(slave.wrapping_add(1), Relaxed);
    }

    fn leave_initialization(&self) {
        use std::sync::atomic::Ordering::Relaxed;
        self.stepping.store(0, Relaxed);
        self.initializing.store(false, Relaxed);
    }

    /// Counts a completed communication step.
    pub fn step_done(&self) {
        self.steps
            .fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    }

    /// Communication steps completed.
    pub fn steps(&self) -> u64 {
        self.steps.load(std::sync::atomic::Ordering::Relaxed)
    }

    /// The pacer's word on the step about to run: how late it starts (s) and the
    /// deadlines missed so far. Two relaxed stores.
    pub fn note_pacing(&self, lateness: f64, missed: u64) {
        use std::sync::atomic::Ordering::Relaxed;
        self.lateness_ns
            .store((lateness.max(0.0) * 1e9) as u64, Relaxed);
        self.missed.store(missed, Relaxed);
    }

    /// Deadlines missed so far (0 for a run that is not paced).
    pub fn missed(&self) -> u64 {
        self.missed.load(std::sync::atomic::Ordering::Relaxed)
    }

    /// How late the newest step started (s).
    pub fn lateness(&self) -> f64 {
        self.lateness_ns.load(std::sync::atomic::Ordering::Relaxed) as f64 * 1e-9
    }

    /// What the run is doing now.
    pub fn now(&self) -> Activity {
        use std::sync::atomic::Ordering::Relaxed;
        let time = f64::from_bits(self.time.load(Relaxed));
        match self.stepping.load(Relaxed) {
            0 => Activity::Between,
            n if n == Self::SEVERAL.wrapping_add(1) => Activity::SteppingAll { time },
            n if self.initializing.load(Relaxed) => Activity::Initializing { slave: n - 1 },
            n => Activity::Stepping { slave: n - 1, time },
        }
    }
}
