//! Master overhead benchmark (`cargo bench -p cosim --bench overhead`).
//!
//! 1. Overhead per instance-step of `cosim_core::execution::run` with 1, 3 and 10
//!    trivial mock slaves wired in a ring, against a hand-written loop doing only
//!    the `do_step` calls and the same value moves with direct method calls, both
//!    measured in this run (interleaved, median of several repeats).
//!
//!    Part 1b does the same with 1, 3 and 10 instances of the C test FMU
//!    (master/fixtures/cfmu, compiled and zipped here into
//!    `target/bench/cfmu/minimal.fmu`), so that the FMI boundary (the dlopen'ed
//!    library, `Fmi2Instance`, `FmuSlave`) is in the figures: the runner path
//!    (`Experiment` builder, `Setup`, `Session::run`) against a
//!    hand-written loop of `Fmi2Instance` calls, and, for reference, the same
//!    loop through the bare C function pointers.
//! 2. One run of the packaged musculotendon FMU (0..1 s, step 1e-4, the 8 outputs
//!    recorded every step) through this master, in process, and through
//!    `fmpy.simulate_fmu`, both measured in this run.
//!
//! Figures are ratios against baselines measured in the same run, since the
//! machines are shared and noisy. The table is also written to
//! `target/bench/overhead.txt`. See docs/benchmarks.md.

use std::alloc::{GlobalAlloc, Layout, System as SystemAlloc};
use std::hint::black_box;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

use cosim_core::algorithm::{self, Algorithm, GaussSeidel, Jacobi, Parallel};
use cosim_core::execution;
use cosim_core::experiment::{
    AlgorithmName, AlgorithmOptions, ConnectionSpec, Experiment, InstanceSpec,
};
use cosim_core::fmu::{self, Fmi2Instance, LoadedFmu};
use cosim_core::mock::MockSlave;
use cosim_core::observer::MemoryRecorder;
use cosim_core::slave::{Slave, StepOutcome};
use cosim_core::system::{Connection, Port, PortType, System};
use cosim_core::time::TimeGrid;
use cosim_core::{SessionOptions, Setup};

/// Communication steps per timed run of part 1.
const STEPS: u64 = 200_000;
/// Communication step of part 1 (s); `STEPS * H` = 2 s keeps the ring's values O(e^2).
const H: f64 = 1e-5;
/// Repeats of part 1 (median taken).
const REPEATS: usize = 7;
/// Runs of the FMU through cosim before and as many after the fmpy runs, so that
/// they bracket them in time (median of all taken; fmpy does 3).
const FMU_REPEATS: usize = 10;

/// Aims (the targets this project set itself).
const AIM_OVERHEAD_NS: f64 = 1000.0;
const AIM_FMPY_RATIO: f64 = 50.0;

const OUT_VR: u32 = 1; // MockSlave::output(1, 0)
const IN_VR: u32 = 0; // MockSlave::input(0)

/// Counts heap allocations, to show that a run allocates nothing per step.
struct CountingAlloc;

static ALLOCATIONS: AtomicU64 = AtomicU64::new(0);

// SAFETY: every call is forwarded unchanged to the system allocator, which
// upholds the `GlobalAlloc` contract; the counter has no effect on memory.
unsafe impl GlobalAlloc for CountingAlloc {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        // SAFETY: the caller's contract for `alloc`, passed on.
        unsafe { SystemAlloc.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: the caller's contract for `dealloc`, passed on.
        unsafe { SystemAlloc.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        // SAFETY: the caller's contract for `realloc`, passed on.
        unsafe { SystemAlloc.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: CountingAlloc = CountingAlloc;

fn allocations() -> u64 {
    ALLOCATIONS.load(Ordering::Relaxed)
}

/// `x' = u`, integrated as `x += h u`; `y = x`.
fn trivial(i: usize) -> MockSlave {
    MockSlave::new(
        &format!("s{i}"),
        1,
        1,
        vec![1.0 + i as f64],
        |x, u, _t, h| {
            x[0] += h * u[0];
            StepOutcome::Complete
        },
        |x, _u, y| y[0] = x[0],
    )
}

fn prev(i: usize, n: usize) -> usize {
    (i + n - 1) % n
}

#[derive(Clone, Copy, PartialEq, Eq, Debug)]
enum Alg {
    Jacobi,
    GaussSeidel,
}

impl Alg {
    fn name(self) -> &'static str {
        match self {
            Alg::Jacobi => "jacobi",
            Alg::GaussSeidel => "gauss-seidel",
        }
    }
}

/// Times `cosim_core::execution::run` over `STEPS` steps; returns the time, the final
/// outputs and the number of heap allocations made inside `run`.
fn master_run(n: usize, alg: Alg) -> (Duration, Vec<f64>, u64) {
    let slaves: Vec<Box<dyn Slave>> = (0..n)
        .map(|i| Box::new(trivial(i)) as Box<dyn Slave>)
        .collect();
    let connections: Vec<Connection> = (0..n)
        .map(|i| Connection {
            from: Port {
                slave: prev(i, n),
                vr: OUT_VR,
            },
            to: Port {
                slave: i,
                vr: IN_VR,
            },
            kind: PortType::Real,
            gain: 1.0,
            offset: 0.0,
        })
        .collect();
    let mut system = System::new(slaves, &connections, Vec::new(), &[]);
    let grid = TimeGrid::new(0.0, STEPS as f64 * H, H).unwrap();
    assert_eq!(grid.steps, STEPS);
    algorithm::initialize(&mut system, &grid, None, |_| Ok(())).unwrap();
    let mut algorithm: Box<dyn Algorithm> = match alg {
        Alg::Jacobi => Box::new(Jacobi::new(Parallel::Never)),
        Alg::GaussSeidel => Box::new(GaussSeidel::new(vec![])),
    };
    let allocs = allocations();
    let start = Instant::now();
    let summary = execution::run(&mut system, algorithm.as_mut(), &grid, &[], &mut [], 1).unwrap();
    let elapsed = start.elapsed();
    let allocs = allocations() - allocs;
    assert_eq!(summary.steps, STEPS);
    if alg == Alg::GaussSeidel {
        // The ring gives the order 0, 1, .., n-1, which the baseline uses too.
        let mut gs = GaussSeidel::new(vec![]);
        gs.prepare(&mut system).unwrap();
        assert_eq!(gs.order(), (0..n).collect::<Vec<_>>());
    }
    let mut outputs = Vec::new();
    system.real_outputs(&mut outputs);
    (elapsed, outputs, allocs)
}

/// The minimum any master must do: the same slaves, the same calls, direct
/// (statically dispatched) method calls, no bookkeeping.
fn baseline_run(n: usize, alg: Alg) -> (Duration, Vec<f64>) {
    let mut slaves: Vec<MockSlave> = (0..n).map(trivial).collect();
    // The ring as a table, as a master would compile it (no `%` per step).
    let source: Vec<usize> = (0..n).map(|i| prev(i, n)).collect();
    let mut y = vec![0.0; n];
    for (s, y) in slaves.iter_mut().zip(&mut y) {
        s.exit_initialization_mode().unwrap();
        s.get_real(&[OUT_VR], std::slice::from_mut(y)).unwrap();
    }
    let start = Instant::now();
    for k in 0..STEPS {
        let t = k as f64 * H;
        match alg {
            Alg::Jacobi => {
                for i in 0..n {
                    let u = y[source[i]];
                    slaves[i].set_real(&[IN_VR], &[u]).unwrap();
                }
                for s in slaves.iter_mut() {
                    black_box(s.do_step(t, H).unwrap());
                }
                for (s, y) in slaves.iter_mut().zip(&mut y) {
                    s.get_real(&[OUT_VR], std::slice::from_mut(y)).unwrap();
                }
            }
            Alg::GaussSeidel => {
                for i in 0..n {
                    let u = y[source[i]];
                    let s = &mut slaves[i];
                    s.set_real(&[IN_VR], &[u]).unwrap();
                    black_box(s.do_step(t, H).unwrap());
                    s.get_real(&[OUT_VR], std::slice::from_mut(&mut y[i]))
                        .unwrap();
                }
            }
        }
    }
    let elapsed = start.elapsed();
    (elapsed, black_box(y))
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    let m = v.len() / 2;
    if v.len() % 2 == 1 {
        v[m]
    } else {
        (v[m - 1] + v[m]) / 2.0
    }
}

struct OverheadRow {
    n: usize,
    alg: Alg,
    master_ns: f64,
    baseline_ns: f64,
    /// Heap allocations inside one `execution::run` of `STEPS` steps.
    allocs: u64,
}

fn part1() -> Vec<OverheadRow> {
    let mut rows = Vec::new();
    for n in [1usize, 3, 10] {
        for alg in [Alg::Jacobi, Alg::GaussSeidel] {
            let per = |d: Duration| d.as_secs_f64() * 1e9 / (STEPS as f64 * n as f64);
            // Warm-up, and a check that both do the same work.
            let (_, mo, allocs) = master_run(n, alg);
            let (_, bo) = baseline_run(n, alg);
            assert_eq!(
                mo,
                bo,
                "master and baseline disagree ({n} slaves, {})",
                alg.name()
            );
            let (mut m, mut b) = (Vec::new(), Vec::new());
            for r in 0..REPEATS {
                // Alternate which goes first, so drifting load hits both alike.
                if r % 2 == 0 {
                    m.push(per(master_run(n, alg).0));
                    b.push(per(baseline_run(n, alg).0));
                } else {
                    b.push(per(baseline_run(n, alg).0));
                    m.push(per(master_run(n, alg).0));
                }
            }
            rows.push(OverheadRow {
                n,
                alg,
                master_ns: median(m),
                baseline_ns: median(b),
                allocs,
            });
        }
    }
    rows
}

// ----- part 1b: the C test FMU in a ring -------------------------------------

/// Communication steps per timed run of part 1b (h = `H`, so 0..1 s).
const RING_STEPS: u64 = 100_000;
/// Connection gain of the ring: `a_i.u = RING_GAIN * a_{i-1}.w` with `w = 2 u`, so
/// the inputs stay at their start value `RING_U0` instead of doubling every step.
const RING_GAIN: f64 = 0.5;
const RING_U0: f64 = 1.0;
// Value references of master/fixtures/cfmu/modelDescription.xml.
const U_VR: u32 = 0; // Real input u
const Y_VR: u32 = 1; // Real output y = integral of u
const W_VR: u32 = 3; // Real output w = 2 u
const STEPS_VR: u32 = 0; // Integer output steps (completed fmi2DoStep calls)

/// Compiles master/fixtures/cfmu/minimal.c as the tests do
/// (`cc -shared -fPIC -O2`, `$CC` if set) into `target/bench/cfmu/` and zips it
/// with its modelDescription.xml into `target/bench/cfmu/minimal.fmu`.
fn minimal_fmu() -> PathBuf {
    use std::io::Write;
    let fixtures = workspace_root().join("master/fixtures/cfmu");
    let dir = workspace_root().join("target/bench/cfmu");
    std::fs::create_dir_all(&dir).unwrap();
    let so = dir.join("minimal.so");
    let compiler = std::env::var("CC").unwrap_or_else(|_| "cc".into());
    let out = Command::new(&compiler)
        .args(["-shared", "-fPIC", "-O2", "-o"])
        .arg(&so)
        .arg(fixtures.join("minimal.c"))
        .output()
        .unwrap_or_else(|e| panic!("running {compiler}: {e}"));
    assert!(
        out.status.success(),
        "{compiler} minimal.c failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let fmu = dir.join("minimal.fmu");
    let mut zip = zip::ZipWriter::new(std::fs::File::create(&fmu).unwrap());
    let opts = zip::write::SimpleFileOptions::default();
    for (name, data) in [
        (
            "modelDescription.xml",
            std::fs::read(fixtures.join("modelDescription.xml")).unwrap(),
        ),
        ("binaries/linux64/minimal.so", std::fs::read(&so).unwrap()),
        (
            "resources/readme.txt",
            b"resources of the minimal FMU\n".to_vec(),
        ),
    ] {
        zip.start_file(name, opts).unwrap();
        zip.write_all(&data).unwrap();
    }
    zip.finish().unwrap();
    fmu
}

/// The experiment of part 1b: `n` instances `a0..` of the C FMU, ring
/// `a_i.u <- RING_GAIN * a_{i-1}.w`, every `u` starting at `RING_U0`, nothing
/// recorded; Jacobi one after the other (`parallel = "never"`) or Gauss-Seidel.
fn ring_experiment(fmu: &Path, n: usize, alg: Alg) -> Experiment {
    let mut exp = Experiment::new(0.0, RING_STEPS as f64 * H, H)
        .named("overhead benchmark, C FMU ring")
        .record(Vec::<&str>::new());
    exp = match alg {
        Alg::Jacobi => exp
            .algorithm(AlgorithmName::Jacobi)
            .algorithm_options(AlgorithmOptions {
                parallel: Some(Parallel::Never),
                ..AlgorithmOptions::default()
            }),
        Alg::GaussSeidel => exp.algorithm(AlgorithmName::GaussSeidel),
    };
    for i in 0..n {
        exp = exp.instance(
            &format!("a{i}"),
            InstanceSpec::fmu(fmu).parameter("u", RING_U0),
        );
    }
    for i in 0..n {
        exp = exp.connection(
            ConnectionSpec::new(&format!("a{}.w", prev(i, n)), &format!("a{i}.u")).gain(RING_GAIN),
        );
    }
    exp
}

/// One (n, algorithm) case of part 1b: the experiment loaded and resolved, its FMU
/// unpacked and its library loaded, once; every run instantiates afresh.
struct Ring {
    n: usize,
    alg: Alg,
    setup: Setup,
    fmu: LoadedFmu,
}

impl Ring {
    fn new(fmu: &Path, cache: &Path, n: usize, alg: Alg) -> Ring {
        let exp = ring_experiment(fmu, n, alg);
        let options = SessionOptions {
            cache_dir: cache.to_owned(),
            ..SessionOptions::default()
        };
        let setup = Setup::new(&exp, &options).unwrap();
        let resolved = setup.resolved();
        assert_eq!(resolved.instances.len(), n);
        assert_eq!(resolved.connections.len(), n);
        assert!(resolved.recorded.is_empty(), "part 1b records nothing");
        Ring {
            n,
            alg,
            setup,
            fmu: fmu::load(fmu, cache).unwrap(),
        }
    }
}

/// The session path: `Setup::session` (instantiation, `FmuSlave`s, wiring, the
/// Gauss-Seidel order derived from the connections) and `Session::run`
/// (initialization, the run loop, terminate). Returns the time of the run loop
/// (the run summary's wall time), the final outputs and the heap allocations
/// inside `Session::run`.
fn ring_master_run(ring: &Ring) -> (Duration, Vec<f64>, u64) {
    let mut session = ring.setup.session().unwrap();
    assert_eq!(session.resolved().steps, RING_STEPS);
    assert_eq!(session.resolved().algorithm.name(), ring.alg.name());
    let allocs = allocations();
    let summary = session.run().unwrap();
    let allocs = allocations() - allocs;
    assert_eq!(summary.steps, RING_STEPS);
    // y, w and the step count of every instance, for the checks.
    let mut outputs = Vec::with_capacity(3 * ring.n);
    for i in 0..ring.n {
        let get = |s: &mut cosim_core::Session, v: &str| {
            s.get(&format!("a{i}.{v}")).unwrap().as_real().unwrap()
        };
        let (y, w, steps) = (
            get(&mut session, "y"),
            get(&mut session, "w"),
            get(&mut session, "steps"),
        );
        outputs.extend([y, w, steps]);
    }
    (summary.wall, outputs, allocs)
}

/// `n` instances of the ring's FMU, set up and initialized as the runner does
/// (setupExperiment, start value of u, enter and exit initialization mode).
fn ring_instances(ring: &Ring) -> Vec<Fmi2Instance> {
    let fmu = &ring.fmu;
    let resources = fmu.resources_dir();
    (0..ring.n)
        .map(|i| {
            let inst = Fmi2Instance::instantiate(
                fmu.binary.clone(),
                &format!("a{i}"),
                &fmu.description.guid,
                Some(&resources),
                false,
                cosim_core::tracing_sink(),
            )
            .unwrap();
            inst.setup_experiment(None, 0.0, Some(RING_STEPS as f64 * H))
                .unwrap();
            inst.set_real(&[U_VR], &[RING_U0]).unwrap();
            inst.enter_initialization_mode().unwrap();
            inst.exit_initialization_mode().unwrap();
            inst
        })
        .collect()
}

/// Terminates the instances; y, w and the step count of each, for the checks.
fn instance_outputs(insts: &[Fmi2Instance]) -> Vec<f64> {
    let mut outputs = Vec::with_capacity(3 * insts.len());
    for inst in insts {
        inst.terminate().unwrap();
        let (mut yw, mut steps) = ([0.0; 2], [0]);
        inst.get_real(&[Y_VR, W_VR], &mut yw).unwrap();
        inst.get_integer(&[STEPS_VR], &mut steps).unwrap();
        outputs.extend([yw[0], yw[1], steps[0] as f64]);
    }
    outputs
}

#[cold]
#[inline(never)]
fn bad_step(status: fmi2::Status) -> ! {
    panic!("fmi2DoStep returned {status}")
}

/// The minimum any master must do, through the safe wrapper: per step and
/// instance `set_real` of u, `do_step` (its status checked), `get_real` of w, as
/// direct calls on `cosim_core::fmu::Fmi2Instance`, the ring precompiled into an index
/// table.
fn ring_baseline_run(ring: &Ring) -> (Duration, Vec<f64>) {
    let n = ring.n;
    let insts = ring_instances(ring);
    let source: Vec<usize> = (0..n).map(|i| prev(i, n)).collect();
    let mut w = vec![0.0; n];
    for (inst, w) in insts.iter().zip(&mut w) {
        inst.get_real(&[W_VR], std::slice::from_mut(w)).unwrap();
    }
    let step = |inst: &Fmi2Instance, t: f64| match inst.do_step(t, H, false).unwrap() {
        fmi2::Status::Ok | fmi2::Status::Warning => {}
        other => bad_step(other),
    };
    let start = Instant::now();
    for k in 0..RING_STEPS {
        let t = k as f64 * H;
        match ring.alg {
            Alg::Jacobi => {
                for i in 0..n {
                    let u = w[source[i]] * RING_GAIN + 0.0;
                    insts[i].set_real(&[U_VR], &[u]).unwrap();
                }
                for inst in &insts {
                    step(inst, t);
                }
                for (inst, w) in insts.iter().zip(&mut w) {
                    inst.get_real(&[W_VR], std::slice::from_mut(w)).unwrap();
                }
            }
            Alg::GaussSeidel => {
                for i in 0..n {
                    let u = w[source[i]] * RING_GAIN + 0.0;
                    let inst = &insts[i];
                    inst.set_real(&[U_VR], &[u]).unwrap();
                    step(inst, t);
                    inst.get_real(&[W_VR], std::slice::from_mut(&mut w[i]))
                        .unwrap();
                }
            }
        }
    }
    let elapsed = start.elapsed();
    black_box(&w);
    (elapsed, instance_outputs(&insts))
}

#[cold]
#[inline(never)]
fn bad_raw(function: &str, raw: fmi2::fmi2Status) {
    if raw != fmi2::Status::Warning as fmi2::fmi2Status {
        panic!("{function} returned status {raw}");
    }
}

/// The same loop calling the C function pointers directly (no `Fmi2Instance`
/// wrapper: no busy flag, fatal and log checks, `Result`s), the status compared
/// with fmi2OK: the floor under the baseline, to show what the wrapper costs.
fn ring_raw_run(ring: &Ring) -> (Duration, Vec<f64>) {
    const OK: fmi2::fmi2Status = fmi2::Status::Ok as fmi2::fmi2Status;
    let n = ring.n;
    let insts = ring_instances(ring);
    let f = *insts[0].functions();
    // SAFETY: the pointers are used only below, while `insts` is alive, from this
    // thread, one call at a time, with functions of their own binary (all
    // instances come from one), and never with fmi2FreeInstance.
    let comps: Vec<fmi2::fmi2Component> =
        insts.iter().map(|i| unsafe { i.component_ptr() }).collect();
    let source: Vec<usize> = (0..n).map(|i| prev(i, n)).collect();
    let (u_vr, w_vr) = (U_VR, W_VR);
    let mut w = vec![0.0; n];
    let get_w = |c: fmi2::fmi2Component, w: &mut f64| {
        // SAFETY: live component (see above); one reference, one value.
        let raw = unsafe { (f.get_real)(c, &w_vr, 1, w) };
        if raw != OK {
            bad_raw("fmi2GetReal", raw);
        }
    };
    let set_u = |c: fmi2::fmi2Component, u: f64| {
        // SAFETY: as in `get_w`.
        let raw = unsafe { (f.set_real)(c, &u_vr, 1, &u) };
        if raw != OK {
            bad_raw("fmi2SetReal", raw);
        }
    };
    let step = |c: fmi2::fmi2Component, t: f64| {
        // SAFETY: live component; plain values.
        let raw = unsafe { (f.do_step)(c, t, H, fmi2::fmi2False) };
        if raw != OK {
            bad_raw("fmi2DoStep", raw);
        }
    };
    for (&c, w) in comps.iter().zip(&mut w) {
        get_w(c, w);
    }
    let start = Instant::now();
    for k in 0..RING_STEPS {
        let t = k as f64 * H;
        match ring.alg {
            Alg::Jacobi => {
                for i in 0..n {
                    set_u(comps[i], w[source[i]] * RING_GAIN + 0.0);
                }
                for &c in &comps {
                    step(c, t);
                }
                for (&c, w) in comps.iter().zip(&mut w) {
                    get_w(c, w);
                }
            }
            Alg::GaussSeidel => {
                for i in 0..n {
                    let c = comps[i];
                    set_u(c, w[source[i]] * RING_GAIN + 0.0);
                    step(c, t);
                    get_w(c, &mut w[i]);
                }
            }
        }
    }
    let elapsed = start.elapsed();
    black_box(&w);
    (elapsed, instance_outputs(&insts))
}

struct RingRow {
    n: usize,
    alg: Alg,
    master_ns: f64,
    baseline_ns: f64,
    raw_ns: f64,
    /// Heap allocations inside one `Session::run` (initialization, the run of
    /// `RING_STEPS` steps, terminate).
    allocs: u64,
}

fn part1b() -> Vec<RingRow> {
    let fmu = minimal_fmu();
    let dir = tempfile::tempdir().unwrap();
    let cache = dir.path().join("cache");
    let mut rows = Vec::new();
    for n in [1usize, 3, 10] {
        for alg in [Alg::Jacobi, Alg::GaussSeidel] {
            let ring = Ring::new(&fmu, &cache, n, alg);
            let per = |d: Duration| d.as_secs_f64() * 1e9 / (RING_STEPS as f64 * n as f64);
            // Warm-up, and a check that all three do the same work.
            let (_, mo, allocs) = ring_master_run(&ring);
            let (_, bo) = ring_baseline_run(&ring);
            let (_, ro) = ring_raw_run(&ring);
            let expected_y = RING_U0 * RING_STEPS as f64 * H;
            for i in 0..n {
                assert!(
                    (mo[3 * i] - expected_y).abs() < 1e-6,
                    "y of a{i}: {}",
                    mo[3 * i]
                );
                assert_eq!(mo[3 * i + 1], 2.0 * RING_U0, "w of a{i}");
                assert_eq!(mo[3 * i + 2], RING_STEPS as f64, "steps of a{i}");
            }
            assert_eq!(
                mo,
                bo,
                "master and baseline disagree ({n} FMUs, {})",
                alg.name()
            );
            assert_eq!(
                mo,
                ro,
                "master and raw loop disagree ({n} FMUs, {})",
                alg.name()
            );
            let (mut m, mut b, mut r) = (Vec::new(), Vec::new(), Vec::new());
            for k in 0..REPEATS {
                // Rotate which goes first, so drifting load hits all alike.
                for j in 0..3 {
                    match (k + j) % 3 {
                        0 => m.push(per(ring_master_run(&ring).0)),
                        1 => b.push(per(ring_baseline_run(&ring).0)),
                        _ => r.push(per(ring_raw_run(&ring).0)),
                    }
                }
            }
            rows.push(RingRow {
                n,
                alg,
                master_ns: median(m),
                baseline_ns: median(b),
                raw_ns: median(r),
                allocs,
            });
        }
    }
    rows
}

const OUTPUTS: [&str; 8] = [
    "tibialis_anterior.activation",
    "tibialis_anterior.force",
    "gastrocnemius_lateralis.activation",
    "gastrocnemius_lateralis.force",
    "gastrocnemius_medialis.activation",
    "gastrocnemius_medialis.force",
    "ankle.moment",
    "knee.moment",
];
const START_VALUES: [(&str, f64); 3] = [
    ("tibialis_anterior.excitation", 0.3),
    ("gastrocnemius_lateralis.excitation", 0.6),
    ("gastrocnemius_medialis.excitation", 0.6),
];
const FMU_STOP: f64 = 1.0;
const FMU_STEP: f64 = 1e-4;
const FMU_STEPS: u64 = 10_000;

fn workspace_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .ancestors()
        .nth(2)
        .unwrap()
        .to_path_buf()
}

fn fmu_path() -> PathBuf {
    let path = workspace_root().join("target/fmus/musculotendon.fmu");
    if !path.exists() {
        eprintln!(
            "{} is missing: building it with `cargo run -p fmu-package`",
            path.display()
        );
        let ok = Command::new(env!("CARGO"))
            .args(["run", "-p", "fmu-package"])
            .current_dir(workspace_root())
            .status()
            .is_ok_and(|s| s.success());
        assert!(ok && path.exists(), "could not build {}", path.display());
    }
    path
}

/// Part 2's experiment: the musculotendon FMU with constant excitations, the 8
/// outputs recorded every step.
fn fmu_experiment(fmu: &Path) -> Experiment {
    let mut leg = InstanceSpec::fmu(fmu);
    for (name, value) in START_VALUES {
        leg = leg.parameter(name, value);
    }
    let vars: Vec<String> = OUTPUTS.iter().map(|o| format!("leg.{o}")).collect();
    Experiment::new(0.0, FMU_STOP, FMU_STEP)
        .named("overhead benchmark")
        .algorithm(AlgorithmName::Jacobi)
        .instance("leg", leg)
        .record(vars)
}

/// Times of one in-process cosim run of the experiment file.
struct CosimTimes {
    /// Experiment file to results: load (warm unpack cache), resolve, prepare, execute.
    total: Duration,
    /// `Session::run` alone: initialization, 10 000 steps with recording, terminate.
    execute: Duration,
    /// Of which inside the FMU's doStep (the run summary's per-instance time).
    do_step: Duration,
    last_row: Vec<f64>,
}

fn cosim_fmu_run(fmu: &Path, cache: &Path) -> CosimTimes {
    let start = Instant::now();
    let exp = fmu_experiment(fmu);
    let options = SessionOptions {
        cache_dir: cache.to_owned(),
        ..SessionOptions::default()
    };
    let mut session = Setup::new(&exp, &options).unwrap().session().unwrap();
    let rec = MemoryRecorder::shared();
    session.observe(Box::new(rec.clone()));
    let t = Instant::now();
    let summary = session.run().unwrap();
    let execute = t.elapsed();
    drop(session);
    let total = start.elapsed();
    let rec = rec.lock();
    assert_eq!(summary.steps, FMU_STEPS);
    assert_eq!(rec.rows.len() as u64, FMU_STEPS + 1);
    assert_eq!(rec.columns.len(), OUTPUTS.len());
    CosimTimes {
        total,
        execute,
        do_step: summary.per_instance.iter().map(|p| p.1).sum(),
        last_row: rec.rows.last().unwrap().clone(),
    }
}

const FMPY_SCRIPT: &str = r#"
import sys, time, statistics
import fmpy
path = sys.argv[1]
start_values = {}
for a in sys.argv[3:]:
    k, v = a.split('=')
    start_values[k] = float(v)
outputs = sys.argv[2].split(',')
def run():
    return fmpy.simulate_fmu(path, fmi_type='CoSimulation', stop_time=1.0, step_size=1e-4,
                             output_interval=1e-4, start_values=start_values, output=outputs)
run()
times = []
for _ in range(3):
    t = time.perf_counter()
    r = run()
    times.append(time.perf_counter() - t)
print(statistics.median(times))
print(len(r))
print(','.join(repr(float(r[o][-1])) for o in outputs))
"#;

enum Fmpy {
    Ran {
        seconds: f64,
        rows: usize,
        last_row: Vec<f64>,
    },
    Skipped(String),
}

fn fmpy_run(fmu: &Path) -> Fmpy {
    // The project's environment (scripts/setup.sh makes it), else python3 on PATH.
    let venv = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../.venv/bin/python");
    let python = std::env::var_os("COSIM_PYTHON")
        .map(std::path::PathBuf::from)
        .unwrap_or_else(|| {
            if venv.is_file() {
                venv
            } else {
                "python3".into()
            }
        });
    let mut cmd = Command::new(&python);
    cmd.arg("-c")
        .arg(FMPY_SCRIPT)
        .arg(fmu)
        .arg(OUTPUTS.join(","));
    for (name, value) in START_VALUES {
        cmd.arg(format!("{name}={value:?}"));
    }
    let out = match cmd.output() {
        Ok(o) => o,
        Err(e) => return Fmpy::Skipped(format!("python3 not runnable: {e}")),
    };
    let stderr = String::from_utf8_lossy(&out.stderr);
    if !out.status.success() {
        if stderr.contains("No module named 'fmpy'") {
            return Fmpy::Skipped("fmpy is not installed (pip install fmpy)".into());
        }
        return Fmpy::Skipped(format!("the fmpy script failed: {}", stderr.trim()));
    }
    let stdout = String::from_utf8_lossy(&out.stdout);
    let mut lines = stdout.lines();
    let seconds = lines.next().and_then(|l| l.trim().parse::<f64>().ok());
    let rows = lines.next().and_then(|l| l.trim().parse::<usize>().ok());
    let last_row = lines.next().map(|l| {
        l.split(',')
            .filter_map(|x| x.trim().parse::<f64>().ok())
            .collect::<Vec<_>>()
    });
    match (seconds, rows, last_row) {
        (Some(seconds), Some(rows), Some(last_row)) => Fmpy::Ran {
            seconds,
            rows,
            last_row,
        },
        _ => Fmpy::Skipped(format!("unexpected output from the fmpy script: {stdout}")),
    }
}

fn main() {
    // `cargo bench` passes `--bench`; `-- trivial`, `-- cfmu` or `-- fmu` runs one
    // part only (several may be given).
    let args: Vec<String> = std::env::args()
        .skip(1)
        .filter(|a| !a.starts_with("--"))
        .collect();
    let run_part = |name: &str| args.is_empty() || args.iter().any(|a| a == name);
    let mut out = String::new();
    let nproc = std::thread::available_parallelism().map_or(0, |n| n.get());
    out += &format!("cosim master overhead benchmark ({nproc} CPUs available)\n\n");

    if run_part("trivial") {
        part1_report(&mut out);
    }
    if run_part("cfmu") {
        part1b_report(&mut out);
    }
    if run_part("fmu") {
        part2_report(&mut out);
    }
    if run_part("parallel") {
        part3_report(&mut out);
    }

    print!("{out}");
    let target = workspace_root().join("target/bench");
    std::fs::create_dir_all(&target).unwrap();
    let path = target.join("overhead.txt");
    std::fs::write(&path, &out).unwrap();
    eprintln!("written to {}", path.display());
}

/// Communication steps per timed run of part 3.
const PAR_STEPS: u64 = 20_000;

/// A mock slave whose step spins for `work` (a model's doStep of that cost).
fn busy(i: usize, work: Duration) -> MockSlave {
    MockSlave::new(
        &format!("s{i}"),
        1,
        1,
        vec![1.0 + i as f64],
        move |x, u, _t, h| {
            let until = Instant::now() + work;
            while Instant::now() < until {
                std::hint::spin_loop();
            }
            x[0] += h * u[0];
            StepOutcome::Complete
        },
        |x, _u, y| y[0] = x[0],
    )
}

/// How part 3 steps the ring's slaves.
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
enum Stepping {
    /// Jacobi, `Parallel::Never`.
    Serial,
    /// Jacobi, `Parallel::Always`: the persistent workers.
    Pool,
    /// The scheme the master had before: every step, one scoped thread per slave
    /// (`std::thread::scope` + `spawn`), the same exchange around it.
    SpawnPerStep,
}

/// One part-3 run: `n` slaves of `work` each in a ring; returns the wall time per
/// step, the final outputs, and the heap allocations and threads started during
/// the stepping (after the setup).
fn part3_run(n: usize, work: Duration, how: Stepping) -> (f64, Vec<f64>, u64, u64) {
    let slaves: Vec<Box<dyn Slave>> = (0..n)
        .map(|i| Box::new(busy(i, work)) as Box<dyn Slave>)
        .collect();
    let connections: Vec<Connection> = (0..n)
        .map(|i| Connection {
            from: Port {
                slave: prev(i, n),
                vr: OUT_VR,
            },
            to: Port {
                slave: i,
                vr: IN_VR,
            },
            kind: PortType::Real,
            gain: 1.0,
            offset: 0.0,
        })
        .collect();
    let mut system = System::new(slaves, &connections, Vec::new(), &[]);
    let grid = TimeGrid::new(0.0, PAR_STEPS as f64 * H, H).unwrap();
    algorithm::initialize(&mut system, &grid, None, |_| Ok(())).unwrap();
    let (allocs, threads, elapsed) = match how {
        Stepping::Serial | Stepping::Pool => {
            let mut jacobi = Jacobi::new(if how == Stepping::Pool {
                Parallel::Always
            } else {
                Parallel::Never
            });
            // The workers start here, before the run.
            jacobi.prepare(&mut system).unwrap();
            let (a, th) = (allocations(), threads_started());
            let start = Instant::now();
            for k in 0..PAR_STEPS as i64 {
                jacobi
                    .step(
                        &mut system,
                        &grid,
                        k * grid.step_ticks,
                        (k + 1) * grid.step_ticks,
                    )
                    .unwrap();
            }
            (allocations() - a, threads_started() - th, start.elapsed())
        }
        Stepping::SpawnPerStep => {
            let (a, th) = (allocations(), threads_started());
            let start = Instant::now();
            for k in 0..PAR_STEPS {
                let t = grid.at(k);
                for i in 0..n {
                    system.compute_inputs(i, t);
                    system.write_inputs(i).unwrap();
                }
                std::thread::scope(|scope| {
                    let handles: Vec<_> = system
                        .slaves_mut()
                        .iter_mut()
                        .map(|s| {
                            COUNTED_SPAWNS.fetch_add(1, Ordering::Relaxed);
                            scope.spawn(move || s.do_step(t, H))
                        })
                        .collect();
                    for h in handles {
                        h.join().unwrap().unwrap();
                    }
                });
                system.read_all_outputs().unwrap();
            }
            (allocations() - a, threads_started() - th, start.elapsed())
        }
    };
    let mut outputs = Vec::new();
    system.real_outputs(&mut outputs);
    (
        elapsed.as_secs_f64() * 1e9 / PAR_STEPS as f64,
        outputs,
        allocs,
        threads,
    )
}

/// Threads this process has started: the pool's are counted by the OS (its
/// `Threads:` line), the spawn-per-step baseline's by a counter (they end at once).
static COUNTED_SPAWNS: AtomicU64 = AtomicU64::new(0);

fn threads_started() -> u64 {
    let live = std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find_map(|l| l.strip_prefix("Threads:").map(|n| n.trim().parse().ok()))
                .flatten()
        })
        .unwrap_or(0);
    live + COUNTED_SPAWNS.load(Ordering::Relaxed)
}

fn part3_report(out: &mut String) {
    eprintln!("part 3: parallel Jacobi, {PAR_STEPS} steps, median of {REPEATS} ...");
    *out += &format!(
        "3. Parallel Jacobi: persistent workers against a thread spawn per slave per step (the master's earlier scheme) and one-after-the-other stepping, {PAR_STEPS} steps, median of {REPEATS}\n"
    );
    *out += &format!(
        "{:>6} {:>9}  {:>11} {:>11} {:>11} {:>10} {:>10} {:>13} {:>13}\n",
        "slaves",
        "doStep",
        "serial ns",
        "pool ns",
        "spawn ns",
        "pool/ser",
        "spawn/ser",
        "pool allocs",
        "spawn allocs"
    );
    for (n, work_us) in [(2, 0u64), (2, 20), (2, 100), (3, 100)] {
        let work = Duration::from_micros(work_us);
        let mut times = [Vec::new(), Vec::new(), Vec::new()];
        let mut counts = [(0, 0); 3];
        let mut reference: Option<Vec<f64>> = None;
        for _ in 0..REPEATS {
            for (k, how) in [Stepping::Serial, Stepping::Pool, Stepping::SpawnPerStep]
                .into_iter()
                .enumerate()
            {
                let (ns, outputs, allocs, threads) = part3_run(n, work, how);
                match &reference {
                    None => reference = Some(outputs),
                    Some(r) => assert_eq!(r, &outputs, "{how:?}: the same values"),
                }
                times[k].push(ns);
                counts[k] = (allocs, threads);
            }
        }
        let m = times.map(|mut t| {
            t.sort_by(f64::total_cmp);
            t[t.len() / 2]
        });
        assert_eq!(counts[1].1, 0, "the pool starts no thread per step");
        *out += &format!(
            "{:>6} {:>7} us  {:>11.0} {:>11.0} {:>11.0} {:>10.2} {:>10.2} {:>13} {:>13}\n",
            n,
            work_us,
            m[0],
            m[1],
            m[2],
            m[1] / m[0],
            m[2] / m[0],
            counts[1].0,
            counts[2].0
        );
        *out += &format!(
            "{:>6} {:>9}  threads started while stepping: pool {}, spawn per step {}\n",
            "", "", counts[1].1, counts[2].1
        );
    }
    *out += "(ns per communication step; allocs: heap allocations over the whole run; the three give bit-identical outputs)\n\n";
}

fn part1_report(out: &mut String) {
    eprintln!("part 1: trivial mock slaves, {STEPS} steps, median of {REPEATS} ...");
    let rows = part1();
    *out += &format!(
        "1. Master overhead per instance-step, trivial mock slaves in a ring ({STEPS} communication steps, median of {REPEATS})\n"
    );
    *out += &format!(
        "{:>6}  {:<13} {:>11} {:>13} {:>13} {:>15} {:>12}\n",
        "slaves",
        "algorithm",
        "master ns",
        "baseline ns",
        "overhead ns",
        "master/baseline",
        "allocs/run"
    );
    let mut worst_overhead = f64::MIN;
    for r in &rows {
        let overhead = r.master_ns - r.baseline_ns;
        worst_overhead = worst_overhead.max(overhead);
        *out += &format!(
            "{:>6}  {:<13} {:>11.1} {:>13.1} {:>13.1} {:>15.2} {:>12}\n",
            r.n,
            r.alg.name(),
            r.master_ns,
            r.baseline_ns,
            overhead,
            r.master_ns / r.baseline_ns,
            r.allocs
        );
    }
    let aim1 = worst_overhead < AIM_OVERHEAD_NS;
    *out += &format!(
        "aim: overhead < {AIM_OVERHEAD_NS:.0} ns per instance-step: {} (worst {worst_overhead:.1} ns)\n\n",
        if aim1 { "MET" } else { "MISSED" }
    );
}

fn part1b_report(out: &mut String) {
    eprintln!("part 1b: the C test FMU in a ring, {RING_STEPS} steps, median of {REPEATS} ...");
    let rows = part1b();
    *out += &format!(
        "1b. Master overhead per instance-step, the C test FMU (minimal.c) in a ring, a_i.u <- {RING_GAIN} * a_(i-1).w, nothing recorded ({RING_STEPS} communication steps, median of {REPEATS})\n"
    );
    *out += &format!(
        "{:>6}  {:<13} {:>11} {:>13} {:>13} {:>15} {:>10} {:>12}\n",
        "fmus",
        "algorithm",
        "master ns",
        "baseline ns",
        "overhead ns",
        "master/baseline",
        "raw C ns",
        "allocs/run"
    );
    let mut worst_overhead = f64::MIN;
    for r in &rows {
        let overhead = r.master_ns - r.baseline_ns;
        worst_overhead = worst_overhead.max(overhead);
        *out += &format!(
            "{:>6}  {:<13} {:>11.1} {:>13.1} {:>13.1} {:>15.2} {:>10.1} {:>12}\n",
            r.n,
            r.alg.name(),
            r.master_ns,
            r.baseline_ns,
            overhead,
            r.master_ns / r.baseline_ns,
            r.raw_ns,
            r.allocs
        );
    }
    *out += "(baseline: the same calls on cosim_core::fmu::Fmi2Instance by hand; raw C: the same calls through the bare function pointers)\n";
    let aim = worst_overhead < AIM_OVERHEAD_NS;
    *out += &format!(
        "aim: overhead < {AIM_OVERHEAD_NS:.0} ns per instance-step: {} (worst {worst_overhead:.1} ns)\n\n",
        if aim { "MET" } else { "MISSED" }
    );
}

fn part2_report(out: &mut String) {
    let fmu = fmu_path();
    let dir = tempfile::tempdir().unwrap();
    let cache = dir.path().join("cache");
    eprintln!(
        "part 2: {} through cosim (median of {FMU_REPEATS}) and fmpy (median of 3) ...",
        fmu.display()
    );
    let cold = cosim_fmu_run(&fmu, &cache); // also the warm-up
    let mut runs: Vec<CosimTimes> = (0..FMU_REPEATS / 2)
        .map(|_| cosim_fmu_run(&fmu, &cache))
        .collect();
    let fmpy = fmpy_run(&fmu);
    runs.extend((0..FMU_REPEATS - FMU_REPEATS / 2).map(|_| cosim_fmu_run(&fmu, &cache)));
    let total = median(runs.iter().map(|r| r.total.as_secs_f64()).collect());
    let execute = median(runs.iter().map(|r| r.execute.as_secs_f64()).collect());
    let do_step = median(runs.iter().map(|r| r.do_step.as_secs_f64()).collect());

    *out += &format!(
        "2. musculotendon.fmu, 0..{FMU_STOP} s, step {FMU_STEP:e} ({FMU_STEPS} steps), the 8 outputs recorded every step, constant excitations\n"
    );
    let ms = |s: f64| format!("{:.2} ms", s * 1e3);
    let us_step = |s: f64| format!("{:.2} us/step", s * 1e6 / FMU_STEPS as f64);
    *out += &format!(
        "   cosim, .fmu to results in process (median of {FMU_REPEATS}) {:>12}\n",
        ms(total)
    );
    *out += &format!(
        "     first run (unpacks the FMU into the cache)       {:>10}\n",
        ms(cold.total.as_secs_f64())
    );
    *out += &format!(
        "     of which Session::run                         {:>10}   {}\n",
        ms(execute),
        us_step(execute)
    );
    *out += &format!(
        "     of which inside the FMU's doStep                 {:>10}   {}\n",
        ms(do_step),
        us_step(do_step)
    );
    *out += &format!(
        "     everything but doStep (total - doStep)           {:>10}   {}\n",
        ms(total - do_step),
        us_step(total - do_step)
    );
    match &fmpy {
        Fmpy::Ran {
            seconds,
            rows,
            last_row,
        } => {
            *out += &format!(
                "   fmpy.simulate_fmu (median of 3)                    {:>10}   {}\n",
                ms(*seconds),
                us_step(*seconds)
            );
            let ratio = seconds / total;
            *out += &format!(
                "   fmpy / cosim, .fmu to results                      {:>9.1}x\n",
                ratio
            );
            *out += &format!(
                "   ceiling for any master, fmpy / doStep time         {:>9.1}x   (the FMU's own work bounds the ratio)\n",
                seconds / do_step
            );
            *out += &format!(
                "   fmpy / cosim, everything but doStep                {:>9.1}x\n",
                (seconds - do_step) / (total - do_step)
            );
            // Same run: the same number of rows and the same final values.
            let same = *rows as u64 == FMU_STEPS + 1
                && last_row.len() == cold.last_row.len()
                && last_row
                    .iter()
                    .zip(&cold.last_row)
                    .all(|(a, b)| (a - b).abs() <= 1e-9 * (1.0 + b.abs()));
            *out += &format!(
                "   same run: {} rows each, final values {}\n",
                rows,
                if same && *rows as u64 == FMU_STEPS + 1 {
                    "equal"
                } else {
                    "DIFFERENT"
                }
            );
            *out += &format!(
                "aim: at least {AIM_FMPY_RATIO:.0}x faster than fmpy: {} ({ratio:.1}x)\n",
                if ratio >= AIM_FMPY_RATIO {
                    "MET"
                } else {
                    "MISSED"
                }
            );
        }
        Fmpy::Skipped(why) => {
            *out += &format!("   fmpy: skipped ({why})\n");
        }
    }
}
