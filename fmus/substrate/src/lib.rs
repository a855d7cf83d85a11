//! Substrate FMU (fmus/substrate/README.md): the virtual ground. Takes the pose and velocity of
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
    Anchor, Config, Contact, ContactModel, Foot, Grid, History, Material, NormalLaw, PlasticMemory,
    Pose, Tangential, Twist, Wrench,
};
use curve::LoadingCurve;
use fmu_kit::{
    Context, DefaultExperiment, EnumItem, Enumeration, Integer, Model, ModelError, ModelInfo, Real,
    StateError, StateReader, StateWriter, StepOutcome, Store, StringVar, TableBuilder, Variables,
};
use presets::Preset;

/// Largest plastic memory grid, in cells (8 bytes each, in every FMU state).
pub const MAX_CELLS: usize = 4_000_000;

/// The defaults of the geometry, friction spring and memory.
fn defaults() -> Config {
    Config::with_preset(Preset::Rubber)
}

/// The end of the default plastic memory.
fn default_plastic_x_max() -> f64 {
    let d = defaults();
    d.grid.x_min + d.grid.cells as f64 * d.grid.cell
}

/// The values of `preset`, by name (an FMI Enumeration).
pub static PRESETS: Enumeration = Enumeration {
    name: "Substrate.Preset",
    description: "The substrate's material",
    items: &[
        EnumItem {
            name: "rubber",
            value: Preset::Rubber as i32,
            description: "Rubber mat",
        },
        EnumItem {
            name: "cardboard",
            value: Preset::Cardboard as i32,
            description: "Corrugated cardboard",
        },
        EnumItem {
            name: "foam",
            value: Preset::Foam as i32,
            description: "Foam (plastic)",
        },
        EnumItem {
            name: "turf",
            value: Preset::Turf as i32,
            description: "Artificial turf (plastic)",
        },
        EnumItem {
            name: "sponge",
            value: Preset::Sponge as i32,
            description: "Open-cell sponge",
        },
    ],
};

/// The values of `normal_law`, by name (an FMI Enumeration).
pub static NORMAL_LAWS: Enumeration = Enumeration {
    name: "Substrate.NormalLaw",
    description: "How the loading curve of a flat edge becomes the foot's normal load",
    items: &[
        EnumItem {
            name: "edge",
            value: NormalLaw::Edge as i32,
            description: "The curve spread along the penetrating part of the foot's axis, F(d(s))/L per length",
        },
        EnumItem {
            name: "tip",
            value: NormalLaw::Tip as i32,
            description: "Point indentation: the curve's force at the deepest depth, at the deepest end of the foot",
        },
    ],
};

/// Every variable of the model, in value-reference order.
#[derive(Debug, Clone, Copy, Variables)]
pub struct Vars {
    /// Substrate: 0 rubber, 1 cardboard, 2 foam (plastic), 3 turf (plastic), 4 sponge
    #[parameter(start = 0, enumeration = PRESETS)]
    pub preset: Integer,
    /// CSV loading curve replacing the preset's (header depth_m,force_N; SI); absolute or
    /// relative to the FMU's resources folder; empty: the preset's table
    #[parameter(start = "")]
    pub table_file: StringVar,
    /// Normal law: 0 edge (the table spread along the penetrating part of the axis), 1
    /// tip (point indentation: the table's force at the deepest depth, at the deepest end)
    #[parameter(start = NormalLaw::Edge as i32, enumeration = NORMAL_LAWS)]
    pub normal_law: Integer,
    /// c in the rate factor 1 + c d(depth)/dt; -1: the preset's value
    #[parameter(start = -1.0, unit = "s/m", min = -1.0)]
    pub rate_coefficient: Real,
    /// Coulomb friction coefficient mu (|Fx| <= mu Fz); -1: the preset's value
    #[parameter(start = -1.0, min = -1.0)]
    pub friction_coefficient: Real,
    /// Plastic residual depth as a fraction of the maximum depth (0: elastic); -1: the
    /// preset's value
    #[parameter(start = -1.0, min = -1.0, max = 0.95)]
    pub residual_fraction: Real,
    /// Length of the capsule's axis segment (the flat edge's length)
    #[parameter(start = defaults().foot.length, unit = "m", min = 1e-4)]
    pub foot_length: Real,
    /// Radius of the capsule
    #[parameter(start = defaults().foot.radius, unit = "m", min = 0.0)]
    pub foot_radius: Real,
    /// Height of the undisturbed substrate surface
    #[parameter(start = defaults().surface_z, unit = "m")]
    pub surface_z: Real,
    /// Stiffness of the stick spring
    #[parameter(start = defaults().tangential.stiffness, unit = "N/m", min = 1.0)]
    pub tangential_stiffness: Real,
    /// Damping of the stick spring-damper
    #[parameter(start = defaults().tangential.damping, unit = "N.s/m", min = 0.0)]
    pub tangential_damping: Real,
    /// Start of the surface region with plastic memory
    #[parameter(name = "plastic.x_min", start = defaults().grid.x_min, unit = "m")]
    pub plastic_x_min: Real,
    /// End of the surface region with plastic memory
    #[parameter(name = "plastic.x_max", start = default_plastic_x_max(), unit = "m")]
    pub plastic_x_max: Real,
    /// Width of a plastic memory cell along x
    #[parameter(name = "plastic.cell", start = defaults().grid.cell, unit = "m", min = 1e-6)]
    pub plastic_cell: Real,
    /// Gauss-Legendre panels (2 points each) over the penetrating part of the axis
    #[parameter(start = defaults().panels as i32, min = 1, max = 4096)]
    pub quadrature_panels: Integer,
    /// x of the foot's reference point (the tip)
    #[input(name = "foot.x", start = 0.0, unit = "m")]
    pub x: Real,
    /// z (up) of the foot's reference point (the tip)
    #[input(name = "foot.z", start = 0.0, unit = "m")]
    pub z: Real,
    /// Direction of the foot from heel to tip, measured from -z towards +x (the jumper's
    /// phi3); 0: vertical, tip down
    #[input(name = "foot.pitch", start = 0.0, unit = "rad")]
    pub pitch: Real,
    /// x velocity of the reference point
    #[input(name = "foot.vx", start = 0.0, unit = "m/s")]
    pub vx: Real,
    /// z velocity of the reference point
    #[input(name = "foot.vz", start = 0.0, unit = "m/s")]
    pub vz: Real,
    /// d(foot.pitch)/dt
    #[input(name = "foot.pitch_rate", start = 0.0, unit = "rad/s")]
    pub pitch_rate: Real,
    /// Contact force on the foot along x, at the reference point
    #[output(name = "contact.fx", unit = "N")]
    pub fx: Real,
    /// Contact force on the foot along z (>= 0)
    #[output(name = "contact.fz", unit = "N")]
    pub fz: Real,
    /// Contact moment on the foot about +y at the reference point
    #[output(name = "contact.my", unit = "N.m")]
    pub my: Real,
    /// Deepest penetration of the capsule below the undisturbed surface (negative:
    /// clearance)
    #[output(name = "contact.depth", unit = "m")]
    pub depth: Real,
    /// Length of the penetrating part of the capsule's axis
    #[output(name = "contact.length", unit = "m")]
    pub length: Real,
    /// Deepest plastic residual depth left in the surface so far
    #[output(name = "contact.residual_depth", unit = "m")]
    pub residual_depth: Real,
    /// 0: no contact, 1: stick, 2: slip (the anchor slid in the last step)
    #[output(name = "contact.tangential_state")]
    pub tangential_state: Integer,
    /// Energy dissipated by the substrate since the start (work done on it minus the elastic
    /// energy stored)
    #[output(name = "contact.dissipated_energy", unit = "J")]
    pub dissipated_energy: Real,
    /// Elastic energy stored in the substrate and the stick spring
    #[output(name = "contact.elastic_energy", unit = "J")]
    pub elastic_energy: Real,
    /// Work done by the foot on the substrate since the start
    #[local(name = "contact.work", unit = "J")]
    pub work: Real,
    /// Normal force without the rate factor
    #[local(name = "contact.static_fz", unit = "N")]
    pub static_fz: Real,
    /// Extension of the stick spring (anchored foot point x minus anchor x)
    #[local(name = "contact.tangential_displacement", unit = "m")]
    pub tangential_displacement: Real,
    /// x of the centre of pressure
    #[local(name = "contact.cop_x", unit = "m")]
    pub cop_x: Real,
    /// Rate coefficient in use (preset or rate_coefficient)
    #[local(name = "material.rate_coefficient", unit = "s/m", fixed)]
    pub material_rate_coefficient: Real,
    /// Friction coefficient in use
    #[local(name = "material.friction_coefficient", fixed)]
    pub material_friction_coefficient: Real,
    /// Residual fraction in use
    #[local(name = "material.residual_fraction", fixed)]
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
            // The kit refuses a value that is no item of NORMAL_LAWS.
            law: NormalLaw::from_value(s[v.normal_law]).unwrap_or_default(),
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
        let v = Vars::declare(t);
        // Direct feedthrough (calculate evaluates the contact at the inputs): the wrench
        // and the stick/slip state follow the pose and the twist (rate factor, damping,
        // plastic memory along x); the geometry the pose; the rest moves only in doStep.
        let pose = [v.x.into(), v.z.into(), v.pitch.into()];
        let all = [
            pose[0],
            pose[1],
            pose[2],
            v.vx.into(),
            v.vz.into(),
            v.pitch_rate.into(),
        ];
        t.feedthrough(&[v.fx.into(), v.my.into(), v.tangential_state.into()], &all);
        // The normal force: the depth along the foot (x through the plastic memory) and
        // its rate (the rate factor); sliding along x does not press.
        let normal = [pose[0], pose[1], pose[2], v.vz.into(), v.pitch_rate.into()];
        t.feedthrough(&[v.fz.into()], &normal);
        t.feedthrough(
            &[v.depth.into(), v.length.into()],
            &[v.z.into(), v.pitch.into()],
        );
        t.feedthrough(&[v.elastic_energy.into()], &pose);
        // At initialization the plastic memory is empty, so x does not act yet; the
        // initial press sets the residual depth (from the pose), and the elastic
        // energy is taken from the force there, rate factor included.
        let twist = [v.vx.into(), v.vz.into(), v.pitch_rate.into()];
        let (at_z, at_pitch) = (v.z.into(), v.pitch.into());
        t.initial_feedthrough(
            &[v.fx.into(), v.my.into(), v.tangential_state.into()],
            &[at_z, at_pitch, twist[0], twist[1], twist[2]],
        );
        t.initial_feedthrough(
            &[v.fz.into(), v.elastic_energy.into()],
            &[at_z, at_pitch, twist[1], twist[2]],
        );
        t.initial_feedthrough(&[v.residual_depth.into()], &[at_z, at_pitch]);
        v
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
        w.i32(c.law as i32);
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
        let law = r.i32()?;
        let law = NormalLaw::from_value(law).ok_or_else(|| {
            StateError(format!(
                "serialized substrate state is corrupt: normal law {law} is no item of Substrate.NormalLaw"
            ))
        })?;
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
                law,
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
