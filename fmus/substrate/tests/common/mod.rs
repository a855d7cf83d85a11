//! Drives the substrate FMU through the kit's instance, as the C functions do.
#![allow(dead_code)]

use std::path::PathBuf;
use std::sync::{Arc, Mutex};

use fmu_kit::testing::Harness;
use fmu_kit::{Instance, Meta, Real, Status};
use substrate::{Substrate, Vars};

pub const R: f64 = 0.010;
pub const L: f64 = 0.040;

/// Parameters set in initialization mode.
#[derive(Default, Clone)]
pub struct Setup {
    pub preset: i32,
    pub table_file: Option<String>,
    pub reals: Vec<(&'static str, f64)>,
    pub integers: Vec<(&'static str, i32)>,
    pub resources: Option<PathBuf>,
}

impl Setup {
    pub fn preset(preset: i32) -> Setup {
        Setup {
            preset,
            ..Setup::default()
        }
    }
    pub fn with(mut self, name: &'static str, x: f64) -> Setup {
        self.reals.push((name, x));
        self
    }
    pub fn int(mut self, name: &'static str, x: i32) -> Setup {
        self.integers.push((name, x));
        self
    }
}

pub struct Fmu {
    pub h: Harness<Substrate>,
    pub v: Vars,
    /// Problems logged by an instance made with a resources folder.
    extra: Arc<Mutex<Vec<String>>>,
}

pub fn vr(h: &Harness<Substrate>, name: &str) -> u32 {
    h.instance
        .table()
        .by_name(name)
        .unwrap_or_else(|| panic!("no variable {name}"))
        .value_reference
}

impl Fmu {
    /// An instance set up and initialized; panics unless initialization succeeds.
    pub fn new(setup: &Setup) -> Fmu {
        let (fmu, status) = Fmu::try_new(setup);
        assert!(status <= Status::Warning, "{:?}", fmu.problems());
        fmu
    }

    /// Messages logged with Warning or worse.
    pub fn problems(&self) -> Vec<String> {
        let mut p = self.h.problems();
        p.extend(self.extra.lock().unwrap().iter().cloned());
        p
    }

    /// An instance and the status of fmi2ExitInitializationMode (or of the first refused set).
    pub fn try_new(setup: &Setup) -> (Fmu, Status) {
        let extra = Arc::new(Mutex::new(Vec::new()));
        let mut h = match &setup.resources {
            None => Harness::<Substrate>::new("substrate"),
            Some(dir) => {
                let sink_log = extra.clone();
                let sink = move |status: Status, _category: &str, message: &str| {
                    if status >= Status::Warning {
                        sink_log.lock().unwrap().push(message.to_owned());
                    }
                };
                let meta = Meta::<Substrate>::build().unwrap();
                let guid = meta.description.guid.clone();
                let mut h = Harness::<Substrate>::new("substrate");
                h.instance = Instance::instantiate(
                    meta,
                    "substrate",
                    fmu_kit::ffi_types::fmi2CoSimulation,
                    &guid,
                    Some(dir.clone()),
                    Some(Box::new(sink)),
                    true,
                )
                .unwrap();
                h
            }
        };
        let v = h.vars();
        h.instance.setup_experiment(None, 0.0, None);
        h.instance.enter_initialization_mode();
        let mut status = h
            .instance
            .set_integer(&[v.preset.value_reference()], &[setup.preset]);
        if let Some(file) = &setup.table_file {
            status = status.max(
                h.instance
                    .set_string(&[v.table_file.value_reference()], &[Some(file)]),
            );
        }
        for &(name, x) in &setup.integers {
            let r = vr(&h, name);
            status = status.max(h.instance.set_integer(&[r], &[x]));
        }
        for &(name, x) in &setup.reals {
            let r = vr(&h, name);
            status = status.max(h.instance.set_real(&[r], &[x]));
        }
        if status <= Status::Warning {
            status = h.instance.exit_initialization_mode();
        }
        (Fmu { h, v, extra }, status)
    }

    pub fn set(&mut self, v: Real, x: f64) {
        self.h.set(v, x);
    }
    pub fn get(&mut self, v: Real) -> f64 {
        self.h.get(v)
    }
    pub fn state(&mut self) -> i32 {
        let mut out = [0];
        let s = self
            .h
            .instance
            .get_integer(&[self.v.tangential_state.value_reference()], &mut out);
        assert!(s <= Status::Warning);
        out[0]
    }
    /// Sets the pose and velocity inputs.
    pub fn pose(&mut self, x: f64, z: f64, pitch: f64, vx: f64, vz: f64, pitch_rate: f64) {
        let v = self.v;
        for (var, value) in [
            (v.x, x),
            (v.z, z),
            (v.pitch, pitch),
            (v.vx, vx),
            (v.vz, vz),
            (v.pitch_rate, pitch_rate),
        ] {
            self.h.set(var, value);
        }
    }
    pub fn step(&mut self, h: f64) {
        self.h.step(h);
    }
    /// Every Real and Integer output and local, for bit-exact comparisons.
    pub fn snapshot_outputs(&mut self) -> Vec<u64> {
        let v = self.v;
        let reals = [
            v.fx,
            v.fz,
            v.my,
            v.depth,
            v.length,
            v.residual_depth,
            v.dissipated_energy,
            v.elastic_energy,
            v.work,
            v.static_fz,
            v.tangential_displacement,
            v.cop_x,
        ];
        let mut out: Vec<u64> = reals.iter().map(|&r| self.h.get(r).to_bits()).collect();
        out.push(self.state() as u64);
        out
    }
}

/// Tip height that puts a horizontal foot's lower edge at `depth` below surface 0.
pub fn flat_z(depth: f64) -> f64 {
    R - depth
}

/// Independent loading curve from table points: value and exact integral.
pub struct Table(pub Vec<(f64, f64)>);

impl Table {
    pub fn force(&self, d: f64) -> f64 {
        let p = &self.0;
        if d <= 0.0 {
            return 0.0;
        }
        for w in p.windows(2) {
            if d <= w[1].0 {
                return w[0].1 + (w[1].1 - w[0].1) * (d - w[0].0) / (w[1].0 - w[0].0);
            }
        }
        let (a, b) = (p[p.len() - 2], p[p.len() - 1]);
        (b.1 + (b.1 - a.1) / (b.0 - a.0) * (d - b.0)).max(0.0)
    }
    /// Integral of the force from 0 to d, by Simpson's rule on each linear piece (exact).
    pub fn integral(&self, d: f64) -> f64 {
        if d <= 0.0 {
            return 0.0;
        }
        let mut knots: Vec<f64> = self.0.iter().map(|p| p.0).filter(|&x| x < d).collect();
        knots.push(d);
        knots
            .windows(2)
            .map(|w| {
                let (a, b) = (w[0], w[1]);
                (b - a) / 6.0 * (self.force(a) + 4.0 * self.force(0.5 * (a + b)) + self.force(b))
            })
            .sum()
    }
    pub fn slope_change_at(&self, k: usize) -> f64 {
        let p = &self.0;
        let before = (p[k].1 - p[k - 1].1) / (p[k].0 - p[k - 1].0);
        let after = if k + 1 < p.len() {
            (p[k + 1].1 - p[k].1) / (p[k + 1].0 - p[k].0)
        } else {
            before
        };
        (after - before).abs()
    }
}

pub fn presets() -> [(&'static str, Table, f64, f64, f64); 5] {
    // name, table (mm -> N converted here independently), c (s/m), mu, residual fraction
    let t = |pts: &[(f64, f64)]| Table(pts.iter().map(|&(d, f)| (d / 1000.0, f)).collect());
    [
        ("rubber", t(&[(0.0, 0.0), (1.5, 30.0)]), 1.0, 1.0, 0.0),
        (
            "cardboard",
            t(&[(0.0, 0.0), (1.0, 6.0), (2.0, 9.0), (6.0, 11.0), (7.0, 30.0)]),
            0.5,
            0.8,
            0.0,
        ),
        (
            "foam",
            t(&[(0.0, 0.0), (1.0, 6.0), (2.2, 36.0)]),
            1.5,
            1.0,
            0.3,
        ),
        (
            "turf",
            t(&[(0.0, 0.0), (6.0, 1.0), (12.0, 31.0)]),
            0.5,
            1.0,
            0.5,
        ),
        (
            "sponge",
            t(&[
                (0.0, 0.0),
                (5.0, 8.0),
                (10.0, 14.0),
                (20.0, 22.0),
                (30.0, 26.0),
            ]),
            2.0,
            1.2,
            0.0,
        ),
    ]
}
