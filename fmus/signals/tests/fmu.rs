//! The signals FMU through the kit's instance, as the C functions drive it: each
//! kind against values worked out by hand, outputs in initialization mode, the
//! Integer and Boolean outputs, the time rule, refused parameters, FMU state.

use fmu_kit::Status;
use fmu_kit::testing::Harness;
use signals::{Parameter, Shape, Signals, Vars, grid_time};

/// A parameter value of any of the FMU's types.
#[derive(Debug, Clone, Copy)]
enum P<'a> {
    R(&'a str, f64),
    I(&'a str, i32),
    B(&'a str, bool),
    S(&'a str, &'a str),
}

fn vr(h: &Harness<Signals>, name: &str) -> u32 {
    h.instance
        .table()
        .by_name(name)
        .unwrap_or_else(|| panic!("no variable {name}"))
        .value_reference
}

/// Set up at `start`, in initialization mode with `parameters` set.
fn in_initialization(start: f64, parameters: &[P]) -> (Harness<Signals>, Vars) {
    let mut h = Harness::<Signals>::new("signal");
    let v = h.vars();
    assert_eq!(h.instance.setup_experiment(None, start, None), Status::Ok);
    assert_eq!(h.instance.enter_initialization_mode(), Status::Ok);
    for &p in parameters {
        let status = match p {
            P::R(name, x) => h.instance.set_real(&[vr(&h, name)], &[x]),
            P::I(name, x) => h.instance.set_integer(&[vr(&h, name)], &[x]),
            P::B(name, x) => h.instance.set_boolean(&[vr(&h, name)], &[x as i32]),
            P::S(name, x) => h.instance.set_string(&[vr(&h, name)], &[Some(x)]),
        };
        assert_eq!(status, Status::Ok, "{p:?}: {:?}", h.problems());
    }
    (h, v)
}

/// Initialized at `start` with `parameters`: ready to step.
fn fmu(start: f64, parameters: &[P]) -> (Harness<Signals>, Vars) {
    let (mut h, v) = in_initialization(start, parameters);
    assert_eq!(
        h.instance.exit_initialization_mode(),
        Status::Ok,
        "{:?}",
        h.problems()
    );
    (h, v)
}

fn boolean(h: &mut Harness<Signals>, v: fmu_kit::Boolean) -> bool {
    let mut out = [0];
    assert_eq!(
        h.instance.get_boolean(&[v.value_reference()], &mut out),
        Status::Ok
    );
    out[0] != 0
}

/// y after each of `n` steps of `h_step` from the start.
fn run(h: &mut Harness<Signals>, v: Vars, n: usize, h_step: f64) -> Vec<f64> {
    (0..n)
        .map(|_| {
            h.step(h_step);
            h.get(v.y)
        })
        .collect()
}

#[test]
fn the_defaults_are_a_constant_zero() {
    let (mut h, v) = fmu(0.0, &[]);
    assert_eq!(h.get(v.y), 0.0);
    assert_eq!(h.get_integer(v.y_integer), 0);
    assert!(!boolean(&mut h, v.y_boolean));
    let (mut h, v) = fmu(3.0, &[P::R("value", -2.5)]);
    assert_eq!(run(&mut h, v, 3, 0.5), [-2.5; 3]);
}

#[test]
fn outputs_are_there_in_initialization_mode_at_the_start_time() {
    // A step at t0 = 1 s, read at start 1 s (after) and 0.5 s (before).
    let step = [
        P::I("kind", 1),
        P::R("t0", 1.0),
        P::R("before", 4.0),
        P::R("after", 9.0),
    ];
    let (mut h, v) = in_initialization(1.0, &step);
    assert_eq!(h.get(v.y), 9.0);
    let (mut h, v) = in_initialization(0.5, &step);
    assert_eq!(h.get(v.y), 4.0);
    assert_eq!(h.get_integer(v.y_integer), 4);
    assert!(boolean(&mut h, v.y_boolean));
    // A parameter set after a read is taken at the next read.
    let t0 = vr(&h, "t0");
    assert_eq!(h.instance.set_real(&[t0], &[0.25]), Status::Ok);
    assert_eq!(h.get(v.y), 9.0);
    assert_eq!(h.instance.exit_initialization_mode(), Status::Ok);
    assert_eq!(h.get(v.y), 9.0);
}

#[test]
fn each_kind_after_each_step_is_its_value_at_the_steps_end() {
    // Steps of 0.25 s from 0: every time is exact in binary, so the values are too.
    let h_step = 0.25;
    let cases: [(&[P], [f64; 8]); 5] = [
        // before 0, after 2 from t0 = 0.75 s: ends of steps at 0.25 .. 2.0 s.
        (
            &[P::I("kind", 1), P::R("t0", 0.75), P::R("after", 2.0)],
            [0.0, 0.0, 2.0, 2.0, 2.0, 2.0, 2.0, 2.0],
        ),
        // From -1 at 0.5 s to 3 at 1.5 s: slope 4 per s.
        (
            &[
                P::I("kind", 2),
                P::R("t0", 0.5),
                P::R("t1", 1.5),
                P::R("from", -1.0),
                P::R("to", 3.0),
            ],
            [-1.0, -1.0, 0.0, 1.0, 2.0, 3.0, 3.0, 3.0],
        ),
        // Period 0.75 s from 0.25 s, high (5) for its first 0.5 s: high on
        // [0.25, 0.75), [1.0, 1.5), [1.75, 2.25).
        (
            &[
                P::I("kind", 3),
                P::R("t0", 0.25),
                P::R("period", 0.75),
                P::R("width", 0.5),
                P::R("low", 1.0),
                P::R("high", 5.0),
            ],
            [5.0, 5.0, 1.0, 5.0, 5.0, 1.0, 5.0, 5.0],
        ),
        // 3/2 (1 - cos(2 pi (t - 0.5)/1)) on [0.5, 1.5]: 0, 1.5, 3, 1.5, 0.
        (
            &[
                P::I("kind", 4),
                P::R("t0", 0.5),
                P::R("duration", 1.0),
                P::R("amplitude", 3.0),
            ],
            [0.0, 0.0, 1.5, 3.0, 1.5, 0.0, 0.0, 0.0],
        ),
        // Rows (0, 0), (1, 8), an event to -4 at 1 s, (2, 0).
        (
            &[P::I("kind", 5), P::S("table", "0 0;1 8;1 -4;2 0")],
            [2.0, 4.0, 6.0, -4.0, -3.0, -2.0, -1.0, 0.0],
        ),
    ];
    for (parameters, expected) in cases {
        let (mut h, v) = fmu(0.0, parameters);
        let y = run(&mut h, v, 8, h_step);
        for (k, (y, e)) in y.iter().zip(expected).enumerate() {
            assert!(
                (y - e).abs() <= 1e-15 * e.abs().max(1.0),
                "{parameters:?}: step {k}: {y} against {e}"
            );
        }
    }
}

#[test]
fn a_held_table_keeps_each_row_to_the_next() {
    let table = [
        P::I("kind", 5),
        P::S("table", "0 0;1 8;1 -4;2 0"),
        P::B("hold", true),
    ];
    let (mut h, v) = fmu(0.0, &table);
    assert_eq!(
        run(&mut h, v, 9, 0.25),
        [0.0, 0.0, 0.0, -4.0, -4.0, -4.0, -4.0, 0.0, 0.0]
    );
}

#[test]
fn the_integer_output_rounds_half_away_from_zero_and_the_boolean_is_nonzero() {
    let table = [
        P::I("kind", 5),
        P::S("table", "0 -1.5;1 -0.5;2 -0.25;3 0;4 0.5;5 2.5;6 1e12"),
        P::B("hold", true),
    ];
    let (mut h, v) = fmu(0.0, &table);
    let mut seen = vec![(h.get_integer(v.y_integer), boolean(&mut h, v.y_boolean))];
    for _ in 0..6 {
        h.step(1.0);
        seen.push((h.get_integer(v.y_integer), boolean(&mut h, v.y_boolean)));
    }
    assert_eq!(
        seen,
        [
            (-2, true),
            (-1, true),
            (0, true),
            (0, false),
            (1, true),
            (3, true),
            (i32::MAX, true),
        ]
    );
}

#[test]
fn a_step_ends_on_the_nanosecond_grid() {
    // 0.0002 + 0.0001 is 0.00030000000000000003; the master's grid time is 0.0003.
    assert_ne!(0.0002 + 0.0001, 0.0003);
    assert_eq!(grid_time(0.0, 0.0002, 0.0001), 0.0003);
    assert_eq!(grid_time(1.0, 1.0, 0.0), 1.0);
    assert_eq!(grid_time(0.5, 0.5, 0.25), 0.75);
    // Off the grid (a step of 0.3 ns), the time moves to the nearest ns.
    assert_eq!(grid_time(0.0, 1.0, 3e-10), 1.0);
    // A step edge at 0.0003 s is reached by the step that ends there.
    let (mut h, v) = fmu(
        0.0,
        &[
            P::I("kind", 3),
            P::R("t0", 0.0003),
            P::R("period", 0.0002),
            P::R("width", 0.0001),
        ],
    );
    assert_eq!(run(&mut h, v, 6, 1e-4), [0.0, 0.0, 1.0, 0.0, 1.0, 0.0]);
}

fn refused(parameters: &[P], words: &[&str]) {
    let (mut h, _) = in_initialization(0.0, parameters);
    assert_eq!(
        h.instance.exit_initialization_mode(),
        Status::Error,
        "{parameters:?}"
    );
    let message = h.problems().join("\n");
    assert!(message.contains("fmi2ExitInitializationMode"), "{message}");
    for w in words {
        assert!(message.contains(w), "\"{w}\" not in: {message}");
    }
    // The FMU is in the Error state: stepping is refused, not attempted.
    assert_eq!(h.instance.do_step(0.0, 0.1, true), Status::Error);
}

#[test]
fn bad_parameters_fail_initialization_naming_the_parameter() {
    refused(
        &[P::I("kind", 2), P::R("t0", 1.0), P::R("t1", 1.0)],
        &["kind = ramp", "t1 > t0", "kind = \"step\""],
    );
    refused(
        &[P::I("kind", 3), P::R("width", 2.0)],
        &["kind = pulse_train", "width = 2", "period = 1"],
    );
    refused(&[P::I("kind", 3), P::R("period", 0.0)], &["period = 0"]);
    refused(
        &[P::I("kind", 4), P::R("duration", -1.0)],
        &["kind = cosine_pulse", "duration = -1"],
    );
    refused(
        &[P::I("kind", 5), P::S("table", "0 0;1 x")],
        &[
            "parameter table \"0 0;1 x\"",
            "pair 2",
            "\"x\"",
            "\"0 0;1 10;1 20\"",
        ],
    );
    refused(
        &[P::I("kind", 5), P::S("table", "0 0;2 1;1 0")],
        &["pair 3", "must not decrease"],
    );
    refused(&[P::I("kind", 5)], &["kind = table", "empty"]);
    // Another kind's parameters are not looked at.
    let (mut h, v) = fmu(0.0, &[P::R("t1", -5.0), P::S("table", "junk")]);
    assert_eq!(h.get(v.y), 0.0);
}

#[test]
fn a_kind_that_is_no_item_or_a_number_that_is_not_finite_is_refused_when_set() {
    // The kit's own checks, before the model sees the value.
    let (mut h, _) = in_initialization(0.0, &[]);
    let kind = vr(&h, "kind");
    assert_eq!(h.instance.set_integer(&[kind], &[6]), Status::Error);
    assert!(
        h.problems().join("\n").contains("kind"),
        "{:?}",
        h.problems()
    );
    let (mut h, _) = in_initialization(0.0, &[]);
    let t0 = vr(&h, "t0");
    assert_eq!(h.instance.set_real(&[t0], &[f64::INFINITY]), Status::Error);
    assert!(h.problems().join("\n").contains("not finite"));
}

#[test]
fn parameters_are_fixed_after_initialization() {
    let (mut h, _) = fmu(0.0, &[]);
    let value = vr(&h, "value");
    assert_eq!(h.instance.set_real(&[value], &[1.0]), Status::Error);
}

#[test]
fn the_fmu_state_carries_the_table_and_the_start() {
    let table = [P::I("kind", 5), P::S("table", "0.5 0;1.5 10")];
    let (mut h, v) = fmu(0.5, &table);
    let first = run(&mut h, v, 2, 0.1);
    assert!((first[1] - 2.0).abs() < 1e-12, "{first:?}");
    let snapshot = h.instance.get_fmu_state().unwrap();
    let bytes = h
        .instance
        .serialize_fmu_state("fmi2SerializeFMUstate", &snapshot)
        .unwrap();
    let after = run(&mut h, v, 5, 0.1);
    assert_eq!(h.instance.set_fmu_state(&snapshot), Status::Ok);
    assert_eq!(run(&mut h, v, 5, 0.1), after);

    // Into an instance set up for another start and another kind.
    let (mut other, _) = fmu(0.0, &[P::R("value", 7.0)]);
    let restored = other.instance.deserialize_fmu_state(&bytes).unwrap();
    assert_eq!(other.instance.set_fmu_state(&restored), Status::Ok);
    assert_eq!(run(&mut other, v, 5, 0.1), after);
}

#[test]
fn a_shapes_parameters_make_the_fmu_that_shape() {
    let (times, values) = ([0.0, 0.35, 0.35, 0.9], [1.0, -2.0, 4.0, 0.5]);
    let shapes = [
        Shape::Constant { value: 0.7 },
        Shape::Step {
            t0: 0.3,
            before: -1.0,
            after: 2.0,
        },
        Shape::Ramp {
            t0: 0.1,
            t1: 0.7,
            from: 3.0,
            to: -0.3,
        },
        Shape::PulseTrain {
            t0: 0.05,
            period: 0.2,
            width: 0.07,
            low: 0.1,
            high: 0.9,
        },
        Shape::CosinePulse {
            t0: 0.2,
            duration: 0.3,
            amplitude: 1.7,
        },
        Shape::Table {
            times: &times,
            values: &values,
            hold: false,
        },
        Shape::Table {
            times: &times,
            values: &values,
            hold: true,
        },
    ];
    for shape in shapes {
        let parameters = shape.parameters();
        assert_eq!(
            parameters[0],
            ("kind", Parameter::Integer(shape.kind() as i32))
        );
        let set: Vec<P> = parameters
            .iter()
            .map(|(name, value)| match value {
                Parameter::Integer(x) => P::I(name, *x),
                Parameter::Real(x) => P::R(name, *x),
                Parameter::Boolean(x) => P::B(name, *x),
                Parameter::String(x) => P::S(name, x),
            })
            .collect();
        let (mut h, v) = fmu(0.01, &set);
        assert_eq!(h.get(v.y).to_bits(), shape.value(0.01).to_bits());
        for n in 1..=100 {
            h.step(1e-2);
            // The master's grid: start + ticks / 1e9, steps of 1e7 ns.
            let t = 0.01 + (n * 10_000_000) as f64 / 1e9;
            assert_eq!(
                h.get(v.y).to_bits(),
                shape.value(t).to_bits(),
                "{shape:?} at {t}"
            );
        }
    }
}
