//! The reverse-haptics loop in simulation as a multiple of real time
//! (`cargo bench -p cosim --bench reverse_haptics`, after `cargo run --release -p
//! fmu-package`): the shipped experiments run through the runner without recording,
//! `REPEATS` times each, interleaved, medians reported. Every figure is also given
//! against the baseline measured in the same run, the ideal-robot jump
//! (`experiments/jump.toml`: jumper + substrate at 0.1 ms), because the machine is
//! shared and noisy. "x real time" is simulated model time over wall time; above 1
//! the loop outruns the rig it simulates. See docs/benchmarks.md.

use std::path::{Path, PathBuf};
use std::time::Duration;

use cosim_core::{SessionOptions, Setup};

const REPEATS: usize = 7;

/// File, `--set` overrides, what it is.
const CASES: [(&str, &[&str], &str); 5] = [
    (
        "jump.toml",
        &[],
        "baseline: ideal robot (jumper + substrate, 0.1 ms)",
    ),
    (
        "rh_1ms.toml",
        &[],
        "robot loop, model exchange 1 ms (robot-substrate 0.1 ms)",
    ),
    (
        "rh_50us.toml",
        &[],
        "robot loop, exchange 50 us (all at 50 us)",
    ),
    (
        "rh_50us.toml",
        &["jumper.solver=1"],
        "robot loop, exchange 50 us, jumper RK4 at 10 us",
    ),
    (
        "rh_slowdown20.toml",
        &[],
        "robot loop, 1 ms rig exchange slowed down 20x",
    ),
];

fn workspace_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .ancestors()
        .nth(2)
        .unwrap()
        .to_path_buf()
}

struct Case {
    setup: Setup,
    walls: Vec<Duration>,
    per_instance: Vec<(String, Duration, u64)>,
}

fn main() {
    let root = workspace_root();
    for fmu in ["jumper", "substrate", "manipulator"] {
        let path = root.join(format!("target/fmus/{fmu}.fmu"));
        if !path.exists() {
            eprintln!(
                "{} is missing: run `cargo run --release -p fmu-package` first",
                path.display()
            );
            std::process::exit(2);
        }
    }
    let cache = root.join("target/bench/cache");
    let options = SessionOptions {
        cache_dir: cache.clone(),
        ..SessionOptions::default()
    };
    let mut cases: Vec<Case> = CASES
        .iter()
        .map(|(file, sets, _)| {
            let mut exp =
                cosim_file::load_experiment(&root.join("experiments").join(file)).unwrap();
            for set in sets.iter() {
                cosim_file::apply_set(&mut exp, set).unwrap();
            }
            Case {
                setup: Setup::new(&exp, &options).unwrap(),
                walls: Vec::new(),
                per_instance: Vec::new(),
            }
        })
        .collect();
    for _ in 0..REPEATS {
        for c in cases.iter_mut() {
            let summary = c.setup.session().unwrap().run().unwrap();
            c.walls.push(summary.wall);
            c.per_instance = summary.per_instance.clone();
        }
    }
    let median = |v: &[Duration]| {
        let mut v = v.to_vec();
        v.sort();
        v[v.len() / 2]
    };
    let base = median(&cases[0].walls).as_secs_f64();
    let mut text = format!(
        "reverse haptics in simulation: {REPEATS} runs each of 0.2 s model time, medians; ratio = wall time / baseline wall time\n{:<58} {:>10} {:>12} {:>8}\n",
        "experiment", "wall ms", "x real time", "ratio"
    );
    for (c, (file, _, what)) in cases.iter().zip(CASES) {
        let wall = median(&c.walls).as_secs_f64();
        let model_time = c.setup.resolved().stop - c.setup.resolved().start;
        text += &format!(
            "{:<58} {:>10.1} {:>12.2} {:>8.2}\n",
            what,
            wall * 1e3,
            model_time / wall,
            wall / base
        );
        let calls: Vec<String> = c
            .per_instance
            .iter()
            .map(|(n, d, k)| {
                format!(
                    "{n} {:.2} us x {k}",
                    d.as_secs_f64() * 1e6 / (*k).max(1) as f64
                )
            })
            .collect();
        text += &format!("    ({file}: doStep {})\n", calls.join(", "));
    }
    print!("{text}");
    let out = root.join("target/bench/reverse_haptics.txt");
    std::fs::create_dir_all(out.parent().unwrap()).unwrap();
    std::fs::write(&out, &text).unwrap();
}
