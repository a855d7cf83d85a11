//! The signals FMU (fmus/signals) in place of the master's sources: linked in
//! process, one instance per source, connected to the input the source drove. The
//! runs give the same numbers bit for bit: the FMU's outputs are `Signal::value` at
//! the master's grid times, and a model driven by the FMU computes what it computes
//! driven by the source. This is the exchange an SSP export of an experiment makes.

use std::path::Path;

use cosim_core::experiment::{AlgorithmName, Experiment, InstanceSpec, Signal, SignalSpec, Table};
use cosim_core::observer::MemoryRecorder;
use cosim_core::time::TimeGrid;
use cosim_core::{Session, SessionOptions, model};
use signals::{Kind, Parameter, Shape, grid_time};

#[test]
fn a_step_ends_at_the_masters_grid_time() {
    let mut moved = 0;
    for start in [0.0, 0.0002, 0.3, 1.5, -2.25, 17.123456789] {
        for step in [1e-4, 1e-3] {
            let grid = TimeGrid::new(start, start + 20.0, step).unwrap();
            let h = grid.step_seconds();
            for n in 0..grid.steps {
                let (t, next) = (grid.at(n), grid.at(n + 1));
                assert_eq!(
                    grid_time(start, t, h).to_bits(),
                    next.to_bits(),
                    "start {start}, step {step}, n {n}"
                );
                moved += usize::from(t + h != next);
            }
        }
    }
    // Without the rule the FMU would see other times at many of these steps.
    assert!(moved > 1000, "{moved}");
}

/// The signals FMU made `signal` by its parameters, as an export makes it.
fn signals_instance(signal: &Signal) -> InstanceSpec {
    let fmu = InstanceSpec::fmu(model::linked::<signals::Signals>());
    signal
        .shape()
        .parameters()
        .into_iter()
        .fold(fmu, |fmu, (name, value)| match value {
            Parameter::Integer(x) => fmu.parameter(name, x),
            Parameter::Real(x) => fmu.parameter(name, x),
            Parameter::Boolean(x) => fmu.parameter(name, x),
            Parameter::String(x) => fmu.parameter(name, x),
        })
}

/// The same signal as an experiment file's source.
fn source_spec(signal: &Signal) -> SignalSpec {
    let shape = match signal {
        Signal::Table(table) => {
            return SignalSpec::Table {
                file: table.file.display().to_string(),
                column: table.column.clone(),
            };
        }
        Signal::Shape(shape) => *shape,
    };
    match shape {
        Shape::Constant { value } => SignalSpec::Constant { value },
        Shape::Step { t0, before, after } => SignalSpec::Step { t0, before, after },
        Shape::Ramp { t0, t1, from, to } => SignalSpec::Ramp { t0, t1, from, to },
        Shape::PulseTrain {
            t0,
            period,
            width,
            low,
            high,
        } => SignalSpec::PulseTrain {
            t0,
            period,
            width,
            low,
            high,
        },
        Shape::CosinePulse {
            t0,
            duration,
            amplitude,
        } => SignalSpec::CosinePulse {
            t0,
            duration,
            amplitude,
        },
        Shape::Table { .. } => unreachable!("a table signal owns its rows"),
    }
}

/// One signal of each kind, as heights of a foot over the substrate (m): clear of
/// the ground at 1 mm, pressed in below 0.
fn every_kind(dir: &Path) -> Vec<Signal> {
    let csv = dir.join("z.csv");
    std::fs::write(
        &csv,
        "t,z\n0,0.001\n0.05,-0.002\n0.05,-0.001\n0.12,-0.0025\n0.19,0.0003\n",
    )
    .unwrap();
    let signals = vec![
        Signal::Shape(Shape::Constant { value: -0.001 }),
        Signal::Shape(Shape::Step {
            t0: 0.05,
            before: 0.001,
            after: -0.002,
        }),
        Signal::Shape(Shape::Ramp {
            t0: 0.01,
            t1: 0.15,
            from: 0.001,
            to: -0.003,
        }),
        Signal::Shape(Shape::PulseTrain {
            t0: 0.0103,
            period: 0.02,
            width: 0.0051,
            low: 0.001,
            high: -0.002,
        }),
        // Its ends are -0.0 (a negative amplitude times 0): the connection must
        // copy them as the source sets them.
        Signal::Shape(Shape::CosinePulse {
            t0: 0.02,
            duration: 0.1,
            amplitude: -0.003,
        }),
        Signal::Table(Table::load(&csv, "z").unwrap()),
    ];
    let kinds: Vec<Kind> = signals.iter().map(|s| s.shape().kind()).collect();
    assert_eq!(kinds, Kind::ALL, "one of each kind");
    signals
}

/// `ground` (the substrate) with its foot's height driven by `signal`: by the
/// master's source, or by a signals FMU connected to it. Returns the recorder.
fn run(grid: (f64, f64, f64), signal: &Signal, by_fmu: bool) -> MemoryRecorder {
    let (start, stop, step) = grid;
    let mut e = Experiment::new(start, stop, step)
        .algorithm(AlgorithmName::Jacobi)
        .instance(
            "ground",
            InstanceSpec::fmu(model::linked::<substrate::Substrate>()),
        );
    e = if by_fmu {
        e.instance("signal", signals_instance(signal))
            .connect("signal.y", "ground.foot.z")
            .record(["ground.*", "signal.*"])
    } else {
        e.source("ground.foot.z", source_spec(signal))
            .record(["ground.*"])
    };
    let mut session =
        Session::new(&e, &SessionOptions::default()).unwrap_or_else(|e| panic!("{e}"));
    let rows = MemoryRecorder::shared();
    session.observe(Box::new(rows.clone()));
    session.run().unwrap_or_else(|e| panic!("{e}"));
    rows.lock().clone()
}

fn column(r: &MemoryRecorder, name: &str) -> Vec<u64> {
    r.column(name)
        .unwrap_or_else(|| panic!("{name} was not recorded"))
        .iter()
        .map(|x| x.to_bits())
        .collect()
}

#[test]
fn the_fmu_in_place_of_each_source_gives_the_same_run_bit_for_bit() {
    let dir = tempfile::tempdir().unwrap();
    // A start off zero: start + ticks/1e9 is often not t + h there.
    for grid in [(0.0002, 0.2002, 1e-4), (0.0, 0.2, 1e-3)] {
        for signal in every_kind(dir.path()) {
            let what = format!("{} on {grid:?}", signal.kind());
            let by_source = run(grid, &signal, false);
            let by_fmu = run(grid, &signal, true);
            let time_grid = TimeGrid::new(grid.0, grid.1, grid.2).unwrap();
            assert_eq!(by_fmu.times.len() as u64, time_grid.steps + 1, "{what}");
            assert_eq!(by_fmu.times, by_source.times, "{what}");

            // The FMU's outputs: the master's Signal::value at the grid times, and
            // its Integer and Boolean outputs as system.rs drives such inputs.
            let y = by_fmu.column("signal.y").unwrap();
            let y_integer = by_fmu.column("signal.y_integer").unwrap();
            let y_boolean = by_fmu.column("signal.y_boolean").unwrap();
            for (n, &t) in by_fmu.times.iter().enumerate() {
                assert_eq!(t.to_bits(), time_grid.at(n as u64).to_bits(), "{what}: {n}");
                let s = signal.value(t);
                assert_eq!(y[n].to_bits(), s.to_bits(), "{what}: y at t = {t:?}");
                assert_eq!(y_integer[n], f64::from(s.round() as i32), "{what}: {n}");
                assert_eq!(y_boolean[n], f64::from(u8::from(s != 0.0)), "{what}: {n}");
            }

            // The driven model: every variable recorded, the input and the contact
            // it makes, bit for bit.
            let names: Vec<String> = by_source.columns.iter().map(|c| c.name.clone()).collect();
            assert!(names.iter().any(|n| n == "ground.foot.z"), "{names:?}");
            for name in &names {
                assert_eq!(
                    column(&by_fmu, name),
                    column(&by_source, name),
                    "{what}: {name}"
                );
            }
            let fz = by_source.column("ground.contact.fz").unwrap();
            assert!(fz.iter().any(|f| *f > 0.0), "{what}: the foot pressed in");
        }
    }
}

#[test]
fn a_bad_signal_fails_the_fmus_initialization_with_the_sources_message() {
    let ramp = Signal::Shape(Shape::Ramp {
        t0: 0.1,
        t1: 0.1,
        from: 0.0,
        to: 1.0,
    });
    let e = Experiment::new(0.0, 0.01, 1e-3)
        .instance(
            "ground",
            InstanceSpec::fmu(model::linked::<substrate::Substrate>()),
        )
        .instance("signal", signals_instance(&ramp))
        .connect("signal.y", "ground.foot.z");
    let err = match Session::new(&e, &SessionOptions::default()) {
        Ok(mut session) => session.run().map(|_| ()).unwrap_err().to_string(),
        Err(e) => e.to_string(),
    };
    assert!(err.contains("t1 > t0"), "{err}");
    assert!(err.contains("signal"), "{err}");
    // The master's own source refuses it with the same words.
    let e = Experiment::new(0.0, 0.01, 1e-3)
        .instance(
            "ground",
            InstanceSpec::fmu(model::linked::<substrate::Substrate>()),
        )
        .source("ground.foot.z", source_spec(&ramp));
    let err = Session::new(&e, &SessionOptions::default())
        .err()
        .unwrap()
        .to_string();
    assert!(err.contains("a ramp needs t1 > t0"), "{err}");
}
