//! Substrate FMU (MODELS.md §3): the virtual ground. Takes the pose and velocity of
//! a contact body (the jumper's foot, or the robot's foot attachment) and returns
//! the contact wrench at its reference point, from a tabulated loading curve with a
//! rate factor, plastic memory per surface location and stick-slip friction.
//!
//! The equations are in this crate's README.md (packaged as the FMU's
//! documentation); the physics is in [`contact`] (free of FMI), the curves in
//! [`curve`], the presets in [`presets`]; this file is the variable table.

pub mod contact;
pub mod curve;
pub mod presets;

use std::path::{Path, PathBuf};

use contact::{
    Anchor, Config, Contact, ContactModel, Foot, Grid, History, Material, PlasticMemory, Pose,
    Tangential, Twist, Wrench,
};
use curve::LoadingCurve;
use fmu_kit::{
    Context, DefaultExperiment, Integer, Model, ModelError, ModelInfo, Real, StateError,
    StateReader, StateWriter, StepOutcome, Store, StringVar, TableBuilder, Variability,
};
use presets::Preset;

/// Largest plastic memory grid, in cells (8 bytes each, in every FMU state).
pub const MAX_CELLS: usize = 4_000_000;

#[derive(Debug, Clone, Copy)]
pub struct Vars {
    pub preset: Integer,
    pub table_file: StringVar,
    pub rate_coefficient: Real,
    pub friction_coefficient: Real,
    pub residual_fraction: Real,
    pub foot_length: Real,
    pub foot_radius: Real,
    pub surface_z: Real,
    pub tangential_stiffness: Real,
    pub tangential_damping: Real,
    pub plastic_x_min: Real,
    pub plastic_x_max: Real,
    pub plastic_cell: Real,
    pub quadrature_panels: Integer,
    pub x: Real,
    pub z: Real,
    pub pitch: Real,
    pub vx: Real,
    pub vz: Real,
    pub pitch_rate: Real,
    pub fx: Real,
    pub fz: Real,
    pub my: Real,
    pub depth: Real,
    pub length: Real,
    pub residual_depth: Real,
    pub tangential_state: Integer,
    pub dissipated_energy: Real,
    pub elastic_energy: Real,
    pub work: Real,
    pub static_fz: Real,
    pub tangential_displacement: Real,
    pub cop_x: Real,
    pub material_rate_coefficient: Real,
    pub material_friction_coefficient: Real,
    pub material_residual_fraction: Real,
}

/// The FMU model: the variable handles and the physics, built at initialization.
#[derive(Debug, Clone)]
pub struct Substrate {
    v: Vars,
    physics: Option<ContactModel>,
    /// The outside-the-grid warning was given.
    warned: bool,
}

/// A parameter that is the preset's value when set to -1.
fn preset_or(s: &Store, var: Real, name: &str, unit: &str, preset: f64) -> Result<f64, ModelError> {
    let x = s[var];
    if x == -1.0 {
        return Ok(preset);
    }
    if x < 0.0 {
        return Err(ModelError::new(format!(
            "{name} = {x}{unit} is negative; give a value >= 0, or -1 for the preset's value ({preset}{unit})"
        )));
    }
    Ok(x)
}

/// Reads `table_file`: an absolute path, or one relative to the FMU's resources folder.
pub fn load_table(file: &str, resources: Option<&Path>) -> Result<LoadingCurve, ModelError> {
    let given = Path::new(file);
    let path: PathBuf = if given.is_absolute() {
        given.to_path_buf()
    } else {
        match resources {
            Some(r) => r.join(given),
            None => {
                return Err(ModelError::new(format!(
                    "table_file \"{file}\" is a relative path, but the importer gave no resources folder (fmuResourceLocation) to resolve it against; give an absolute path"
                )));
            }
        }
    };
    let shown = if given.is_absolute() {
        format!("table_file \"{file}\"")
    } else {
        format!("table_file \"{file}\" ({})", path.display())
    };
    let text = std::fs::read_to_string(&path)
        .map_err(|e| ModelError::new(format!("{shown}: cannot be read: {e}")))?;
    LoadingCurve::from_csv(&text, &shown).map_err(ModelError::new)
}

impl Substrate {
    fn pose(&self, s: &Store) -> Pose {
        Pose {
            x: s[self.v.x],
            z: s[self.v.z],
            pitch: s[self.v.pitch],
        }
    }

    fn twist(&self, s: &Store) -> Twist {
        Twist {
            vx: s[self.v.vx],
            vz: s[self.v.vz],
            pitch_rate: s[self.v.pitch_rate],
        }
    }

    fn config(&self, s: &Store, context: &Context) -> Result<Config, ModelError> {
        let v = &self.v;
        let preset = Preset::from_index(s[v.preset]).ok_or_else(|| {
            ModelError::new(format!(
                "preset = {}: there are presets 0 (rubber) to 4 (sponge)",
                s[v.preset]
            ))
        })?;
        let file = s.string(v.table_file).trim().to_owned();
        let curve = if file.is_empty() {
            preset.curve()
        } else {
            load_table(&file, context.resources.as_deref())?
        };
        let rate_coefficient = preset_or(
            s,
            v.rate_coefficient,
            "rate_coefficient",
            " s/m",
            preset.rate_coefficient(),
        )?;
        let friction_coefficient = preset_or(
            s,
            v.friction_coefficient,
            "friction_coefficient",
            "",
            preset.friction_coefficient(),
        )?;
        let residual_fraction = preset_or(
            s,
            v.residual_fraction,
            "residual_fraction",
            "",
            preset.residual_fraction(),
        )?;
        let (x_min, x_max, cell) = (s[v.plastic_x_min], s[v.plastic_x_max], s[v.plastic_cell]);
        if x_max <= x_min {
            return Err(ModelError::new(format!(
                "plastic.x_max = {x_max} m is not greater than plastic.x_min = {x_min} m; the plastic memory covers [plastic.x_min, plastic.x_max)"
            )));
        }
        // An extent that is a whole number of cells up to rounding gets no extra cell.
        let cells = ((x_max - x_min) / cell * (1.0 - 1e-12)).ceil().max(1.0);
        if cells > MAX_CELLS as f64 {
            return Err(ModelError::new(format!(
                "the plastic memory would have {cells} cells ((plastic.x_max - plastic.x_min) / plastic.cell); at most {MAX_CELLS}: narrow the extent or widen plastic.cell"
            )));
        }
        Ok(Config {
            foot: Foot {
                length: s[v.foot_length],
                radius: s[v.foot_radius],
            },
            surface_z: s[v.surface_z],
            material: Material {
                curve,
                rate_coefficient,
                friction_coefficient,
                residual_fraction,
            },
            tangential: Tangential {
                stiffness: s[v.tangential_stiffness],
                damping: s[v.tangential_damping],
            },
            panels: s[v.quadrature_panels].max(1) as usize,
            grid: Grid {
                x_min,
                cell,
                cells: cells as usize,
            },
        })
    }

    fn write(&self, s: &mut Store, c: &Contact, p: &ContactModel) {
        let v = &self.v;
        s[v.fx] = c.wrench.fx;
        s[v.fz] = c.wrench.fz;
        s[v.my] = c.wrench.my;
        s[v.depth] = c.depth;
        s[v.length] = c.length;
        s[v.residual_depth] = p.residual_depth();
        s[v.tangential_state] = c.tangential_state as i32;
        s[v.dissipated_energy] = p.history.dissipated;
        s[v.elastic_energy] = c.elastic_energy;
        s[v.work] = p.history.work;
        s[v.static_fz] = c.static_fz;
        s[v.tangential_displacement] = c.tangential_displacement;
        s[v.cop_x] = c.cop_x;
    }
}

impl Model for Substrate {
    type Vars = Vars;

    const INFO: ModelInfo = ModelInfo {
        model_identifier: "substrate",
        model_name: "Virtual ground: capsule foot on a tabulated, rate-dependent, plastic half-space",
        description: "Contact wrench at a foot's reference point from its pose and velocity: loading curve from a table, rate factor, plastic memory per surface location, stick-slip friction",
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
        let preset = t
            .parameter_integer(
                "preset",
                0,
                "Substrate: 0 rubber, 1 cardboard, 2 foam (plastic), 3 turf (plastic), 4 sponge",
            )
            .min(0)
            .max(4)
            .handle();
        let table_file = t
            .parameter_string(
                "table_file",
                "",
                "CSV loading curve replacing the preset's (header depth_m,force_N; SI); absolute or relative to the FMU's resources folder; empty: the preset's table",
            )
            .handle();
        let rate_coefficient = t
            .parameter_real(
                "rate_coefficient",
                -1.0,
                "s/m",
                "c in the rate factor 1 + c d(depth)/dt; -1: the preset's value",
            )
            .min(-1.0)
            .handle();
        let friction_coefficient = t
            .parameter_real(
                "friction_coefficient",
                -1.0,
                "1",
                "Coulomb friction coefficient mu (|Fx| <= mu Fz); -1: the preset's value",
            )
            .min(-1.0)
            .handle();
        let residual_fraction = t
            .parameter_real(
                "residual_fraction",
                -1.0,
                "1",
                "Plastic residual depth as a fraction of the maximum depth (0: elastic); -1: the preset's value",
            )
            .min(-1.0)
            .max(0.95)
            .handle();
        // The defaults of the geometry, friction spring and memory.
        let d = Config::with_preset(Preset::Rubber);
        let foot_length = t
            .parameter_real(
                "foot_length",
                d.foot.length,
                "m",
                "Length of the capsule's axis segment (the flat edge's length)",
            )
            .min(1e-4)
            .handle();
        let foot_radius = t
            .parameter_real("foot_radius", d.foot.radius, "m", "Radius of the capsule")
            .min(0.0)
            .handle();
        let surface_z = t
            .parameter_real(
                "surface_z",
                d.surface_z,
                "m",
                "Height of the undisturbed substrate surface",
            )
            .handle();
        let tangential_stiffness = t
            .parameter_real(
                "tangential_stiffness",
                d.tangential.stiffness,
                "N/m",
                "Stiffness of the stick spring",
            )
            .min(1.0)
            .handle();
        let tangential_damping = t
            .parameter_real(
                "tangential_damping",
                d.tangential.damping,
                "N.s/m",
                "Damping of the stick spring-damper",
            )
            .min(0.0)
            .handle();
        let plastic_x_min = t
            .parameter_real(
                "plastic.x_min",
                d.grid.x_min,
                "m",
                "Start of the surface region with plastic memory",
            )
            .handle();
        let plastic_x_max = t
            .parameter_real(
                "plastic.x_max",
                d.grid.x_min + d.grid.cells as f64 * d.grid.cell,
                "m",
                "End of the surface region with plastic memory",
            )
            .handle();
        let plastic_cell = t
            .parameter_real(
                "plastic.cell",
                d.grid.cell,
                "m",
                "Width of a plastic memory cell along x",
            )
            .min(1e-6)
            .handle();
        let quadrature_panels = t
            .parameter_integer(
                "quadrature_panels",
                d.panels as i32,
                "Gauss-Legendre panels (2 points each) over the penetrating part of the axis",
            )
            .min(1)
            .max(4096)
            .handle();
        let x = t
            .input_real(
                "foot.x",
                0.0,
                "m",
                "x of the foot's reference point (the tip)",
            )
            .handle();
        let z = t
            .input_real(
                "foot.z",
                0.0,
                "m",
                "z (up) of the foot's reference point (the tip)",
            )
            .handle();
        let pitch = t
            .input_real(
                "foot.pitch",
                0.0,
                "rad",
                "Direction of the foot from heel to tip, measured from -z towards +x (the jumper's phi3); 0: vertical, tip down",
            )
            .handle();
        let vx = t
            .input_real("foot.vx", 0.0, "m/s", "x velocity of the reference point")
            .handle();
        let vz = t
            .input_real("foot.vz", 0.0, "m/s", "z velocity of the reference point")
            .handle();
        let pitch_rate = t
            .input_real("foot.pitch_rate", 0.0, "rad/s", "d(foot.pitch)/dt")
            .handle();
        let fx = t
            .output_real(
                "contact.fx",
                "N",
                "Contact force on the foot along x, at the reference point",
            )
            .handle();
        let fz = t
            .output_real(
                "contact.fz",
                "N",
                "Contact force on the foot along z (>= 0)",
            )
            .handle();
        let my = t
            .output_real(
                "contact.my",
                "N.m",
                "Contact moment on the foot about +y at the reference point",
            )
            .handle();
        let depth = t
            .output_real(
                "contact.depth",
                "m",
                "Deepest penetration of the capsule below the undisturbed surface (negative: clearance)",
            )
            .handle();
        let length = t
            .output_real(
                "contact.length",
                "m",
                "Length of the penetrating part of the capsule's axis",
            )
            .handle();
        let residual_depth = t
            .output_real(
                "contact.residual_depth",
                "m",
                "Deepest plastic residual depth left in the surface so far",
            )
            .handle();
        let tangential_state = t
            .output_integer(
                "contact.tangential_state",
                "0: no contact, 1: stick, 2: slip (the anchor slid in the last step)",
            )
            .handle();
        let dissipated_energy = t
            .output_real(
                "contact.dissipated_energy",
                "J",
                "Energy dissipated by the substrate since the start (work done on it minus the elastic energy stored)",
            )
            .handle();
        let elastic_energy = t
            .output_real(
                "contact.elastic_energy",
                "J",
                "Elastic energy stored in the substrate and the stick spring",
            )
            .handle();
        let work = t
            .local_real(
                "contact.work",
                "J",
                "Work done by the foot on the substrate since the start",
            )
            .handle();
        let static_fz = t
            .local_real(
                "contact.static_fz",
                "N",
                "Normal force without the rate factor",
            )
            .handle();
        let tangential_displacement = t
            .local_real(
                "contact.tangential_displacement",
                "m",
                "Extension of the stick spring (anchored foot point x minus anchor x)",
            )
            .handle();
        let cop_x = t
            .local_real("contact.cop_x", "m", "x of the centre of pressure")
            .handle();
        let fixed = |t: &mut TableBuilder, name: &str, unit: &str, what: &str| {
            t.local_real(name, unit, what)
                .variability(Variability::Fixed)
                .handle()
        };
        let material_rate_coefficient = fixed(
            t,
            "material.rate_coefficient",
            "s/m",
            "Rate coefficient in use (preset or rate_coefficient)",
        );
        let material_friction_coefficient = fixed(
            t,
            "material.friction_coefficient",
            "1",
            "Friction coefficient in use",
        );
        let material_residual_fraction = fixed(
            t,
            "material.residual_fraction",
            "1",
            "Residual fraction in use",
        );
        Vars {
            preset,
            table_file,
            rate_coefficient,
            friction_coefficient,
            residual_fraction,
            foot_length,
            foot_radius,
            surface_z,
            tangential_stiffness,
            tangential_damping,
            plastic_x_min,
            plastic_x_max,
            plastic_cell,
            quadrature_panels,
            x,
            z,
            pitch,
            vx,
            vz,
            pitch_rate,
            fx,
            fz,
            my,
            depth,
            length,
            residual_depth,
            tangential_state,
            dissipated_energy,
            elastic_energy,
            work,
            static_fz,
            tangential_displacement,
            cop_x,
            material_rate_coefficient,
            material_friction_coefficient,
            material_residual_fraction,
        }
    }

    fn new(v: Vars, _: &Context) -> Result<Self, ModelError> {
        Ok(Substrate {
            v,
            physics: None,
            warned: false,
        })
    }

    fn initialize(&mut self, s: &mut Store, context: &Context) -> Result<(), ModelError> {
        let config = self.config(s, context)?;
        let m = &config.material;
        s[self.v.material_rate_coefficient] = m.rate_coefficient;
        s[self.v.material_friction_coefficient] = m.friction_coefficient;
        s[self.v.material_residual_fraction] = m.residual_fraction;
        let (pose, twist) = (self.pose(s), self.twist(s));
        let physics = ContactModel::new(config, pose, twist);
        let c = physics.evaluate(pose, twist);
        self.write(s, &c, &physics);
        self.physics = Some(physics);
        self.warned = false;
        Ok(())
    }

    fn calculate(&mut self, s: &mut Store, _time: f64) -> Result<(), ModelError> {
        // Algebraic in the inputs: the hidden state moves only in doStep.
        if let Some(p) = &self.physics {
            let c = p.evaluate(self.pose(s), self.twist(s));
            self.write(s, &c, p);
        }
        Ok(())
    }

    fn do_step(
        &mut self,
        s: &mut Store,
        _time: f64,
        _step: f64,
    ) -> Result<StepOutcome, ModelError> {
        let (pose, twist) = (self.pose(s), self.twist(s));
        let Some(mut p) = self.physics.take() else {
            return Err(ModelError::new(
                "doStep before the substrate was initialized (no FMU state with a substrate was set)",
            ));
        };
        let c = p.advance(pose, twist);
        self.write(s, &c, &p);
        if c.outside_grid && !self.warned {
            self.warned = true;
            let g = p.config.grid;
            s.warn(format!(
                "the contact at x = {:.4} m reaches outside the plastic memory [{:.4} m, {:.4} m): there the substrate has no memory and behaves elastically; widen plastic.x_min/plastic.x_max (warned once)",
                c.cop_x,
                g.x_min,
                g.x_min + g.cells as f64 * g.cell
            ));
        }
        self.physics = Some(p);
        Ok(StepOutcome::Complete)
    }

    fn save_state(&self, w: &mut StateWriter) {
        w.bool(self.warned);
        let Some(p) = &self.physics else {
            w.bool(false);
            return;
        };
        w.bool(true);
        let c = &p.config;
        w.f64(c.foot.length);
        w.f64(c.foot.radius);
        w.f64(c.surface_z);
        let points: Vec<(f64, f64)> = c.material.curve.points().collect();
        w.u64(points.len() as u64);
        for (d, f) in points {
            w.f64(d);
            w.f64(f);
        }
        w.f64(c.material.rate_coefficient);
        w.f64(c.material.friction_coefficient);
        w.f64(c.material.residual_fraction);
        w.f64(c.tangential.stiffness);
        w.f64(c.tangential.damping);
        w.u64(c.panels as u64);
        w.f64(c.grid.x_min);
        w.f64(c.grid.cell);
        w.u64(c.grid.cells as u64);
        let h = &p.history;
        match &h.plastic {
            None => w.bool(false),
            Some(m) => {
                w.bool(true);
                w.f64_slice(&m.max_depth);
                w.f64(m.deepest);
            }
        }
        match h.anchor {
            None => w.bool(false),
            Some(a) => {
                w.bool(true);
                w.f64(a.station);
                w.f64(a.x);
            }
        }
        w.f64(h.work);
        w.f64(h.dissipated);
        for x in [h.last_pose.x, h.last_pose.z, h.last_pose.pitch] {
            w.f64(x);
        }
        for x in [h.last_wrench.fx, h.last_wrench.fz, h.last_wrench.my] {
            w.f64(x);
        }
        w.bool(h.left_grid);
    }

    fn load_state(&mut self, r: &mut StateReader<'_>) -> Result<(), StateError> {
        let warned = r.bool()?;
        if !r.bool()? {
            self.warned = warned;
            self.physics = None;
            return Ok(());
        }
        let foot = Foot {
            length: r.f64()?,
            radius: r.f64()?,
        };
        let surface_z = r.f64()?;
        let n = r.u64()? as usize;
        if n > 1_000_000 {
            return Err(StateError(format!(
                "serialized substrate state is corrupt: {n} loading-curve points"
            )));
        }
        let mut points = Vec::with_capacity(n);
        for _ in 0..n {
            points.push((r.f64()?, r.f64()?));
        }
        let curve = LoadingCurve::new(&points).map_err(|e| {
            StateError(format!(
                "serialized substrate state is corrupt: loading curve {e}"
            ))
        })?;
        let material = Material {
            curve,
            rate_coefficient: r.f64()?,
            friction_coefficient: r.f64()?,
            residual_fraction: r.f64()?,
        };
        let tangential = Tangential {
            stiffness: r.f64()?,
            damping: r.f64()?,
        };
        let panels = r.u64()? as usize;
        let grid = Grid {
            x_min: r.f64()?,
            cell: r.f64()?,
            cells: r.u64()? as usize,
        };
        if grid.cells > MAX_CELLS || panels == 0 {
            return Err(StateError(format!(
                "serialized substrate state is corrupt: {} memory cells, {panels} panels",
                grid.cells
            )));
        }
        let plastic = if r.bool()? {
            let mut m = PlasticMemory::new(grid);
            r.f64_slice_into(&mut m.max_depth)?;
            m.deepest = r.f64()?;
            Some(m)
        } else {
            None
        };
        let anchor = if r.bool()? {
            Some(Anchor {
                station: r.f64()?,
                x: r.f64()?,
            })
        } else {
            None
        };
        let work = r.f64()?;
        let dissipated = r.f64()?;
        let last_pose = Pose {
            x: r.f64()?,
            z: r.f64()?,
            pitch: r.f64()?,
        };
        let last_wrench = Wrench {
            fx: r.f64()?,
            fz: r.f64()?,
            my: r.f64()?,
        };
        let left_grid = r.bool()?;
        self.warned = warned;
        self.physics = Some(ContactModel {
            config: Config {
                foot,
                surface_z,
                material,
                tangential,
                panels,
                grid,
            },
            history: History {
                plastic,
                anchor,
                work,
                dissipated,
                last_pose,
                last_wrench,
                left_grid,
            },
        });
        Ok(())
    }
}

impl Substrate {
    /// The physics, once initialized (for tests and analysis in-process).
    pub fn physics(&self) -> Option<&ContactModel> {
        self.physics.as_ref()
    }
}

fmu_kit::export_fmu!(Substrate);
