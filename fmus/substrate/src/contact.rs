//! The contact physics of the virtual ground, free of FMI (a robot emulator can
//! link it as it is): a planar capsule foot on a half-space, the normal law
//! integrated along the penetrating part of the capsule's axis, plastic memory per
//! surface location, and a stick-slip tangential spring-damper.
//!
//! Geometry (world frame, x forward, z up, moments about +y): the reference point
//! `T` is the foot tip; the foot's direction `e = (sin(pitch), -cos(pitch))` points
//! from the heel to the tip (pitch measured from -z towards +x, as the jumper's
//! phi3). The capsule is the set of discs of radius `r` centred on the axis segment
//! `P(s) = T - (r + s) e`, `0 <= s <= L`: the tip is the capsule's extreme point along
//! its axis, and a vertical foot with its tip on the surface touches it at zero depth.
//! See README.md for the equations.

use crate::curve::LoadingCurve;

/// Pose of the contact body's reference point (the foot tip).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Pose {
    /// m
    pub x: f64,
    /// m
    pub z: f64,
    /// Direction of the foot segment from -z towards +x (rad).
    pub pitch: f64,
}

/// Velocity of the reference point and pitch rate.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Twist {
    /// m/s
    pub vx: f64,
    /// m/s
    pub vz: f64,
    /// d(pitch)/dt (rad/s). Note: increasing pitch is a rotation about -y.
    pub pitch_rate: f64,
}

/// Force (N) and moment about +y (N.m) on the foot, at its reference point.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Wrench {
    pub fx: f64,
    pub fz: f64,
    pub my: f64,
}

/// The capsule.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Foot {
    /// Length `L` of the capsule's axis segment, the flat edge's length (m). Default 0.040.
    pub length: f64,
    /// Radius `r` (m). Default 0.010.
    pub radius: f64,
}

/// The substrate's normal and friction law.
#[derive(Debug, Clone, PartialEq)]
pub struct Material {
    /// Loading curve: force of a flat foot edge of length `L` pressed slowly to a depth.
    pub curve: LoadingCurve,
    /// `c` in the rate factor `1 + c d(depth)/dt` (s/m).
    pub rate_coefficient: f64,
    /// Coulomb coefficient `mu`: `|Fx| <= mu Fz`.
    pub friction_coefficient: f64,
    /// Residual depth after unloading from `dmax`, as a fraction of `dmax` (0: elastic).
    pub residual_fraction: f64,
}

impl Material {
    /// Rate-free force (N, for a whole flat edge) at depth `d` of a surface location
    /// that was pressed to `dmax >= d` before: the loading curve when `d >= dmax`,
    /// else the unloading curve, the loading curve rescaled from `[0, dmax]` onto
    /// `[rho dmax, dmax]`: `F(dmax (d - rho dmax)/(dmax - rho dmax))`, 0 below `rho dmax`.
    pub fn force(&self, d: f64, dmax: f64) -> f64 {
        if d <= 0.0 {
            return 0.0;
        }
        let rho = self.residual_fraction;
        if rho <= 0.0 || dmax <= d {
            return self.curve.force(d);
        }
        let residual = rho * dmax;
        if d <= residual {
            return 0.0;
        }
        self.curve.force(dmax * (d - residual) / (dmax - residual))
    }

    /// Elastic energy (J, for a whole flat edge) stored at depth `d` after a maximum
    /// depth `dmax`: the work the unloading curve gives back between `d` and the
    /// residual depth, `(1 - rho) G(xi)` with `xi` the loading-curve depth of `d`.
    pub fn stored_energy(&self, d: f64, dmax: f64) -> f64 {
        if d <= 0.0 {
            return 0.0;
        }
        let dmax = dmax.max(d);
        let residual = self.residual_fraction.max(0.0) * dmax;
        if d <= residual {
            return 0.0;
        }
        let span = dmax - residual;
        span / dmax * self.curve.primitive(dmax * (d - residual) / span)
    }

    /// The depth where the unloading curve from `dmax` reaches zero force (m).
    pub fn residual_depth(&self, dmax: f64) -> f64 {
        self.residual_fraction.max(0.0) * dmax.max(0.0)
    }
}

/// The stick spring-damper, measured at the anchored point of the foot.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tangential {
    /// N/m. Default 2e4.
    pub stiffness: f64,
    /// N.s/m. Default 10.
    pub damping: f64,
}

/// The cells of the plastic memory along the surface: `[x_min, x_min + cells*cell)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Grid {
    pub x_min: f64,
    /// Cell width (m). Default 0.25 mm.
    pub cell: f64,
    pub cells: usize,
}

impl Grid {
    /// Index of the cell holding `x`, if inside the grid.
    pub fn cell_of(&self, x: f64) -> Option<usize> {
        let c = ((x - self.x_min) / self.cell).floor();
        (c >= 0.0 && c < self.cells as f64).then_some(c as usize)
    }
    /// The unbounded cell index of `x` (may lie outside the grid).
    fn index(&self, x: f64) -> i64 {
        ((x - self.x_min) / self.cell).floor() as i64
    }
    fn x0(&self, c: usize) -> f64 {
        self.x_min + c as f64 * self.cell
    }
}

/// The plastic memory: for each surface cell, the deepest local depth it was pressed to.
#[derive(Debug, Clone, PartialEq)]
pub struct PlasticMemory {
    pub grid: Grid,
    /// m, one per cell.
    pub max_depth: Vec<f64>,
    /// The largest of `max_depth` (m).
    pub deepest: f64,
}

impl PlasticMemory {
    pub fn new(grid: Grid) -> Self {
        PlasticMemory {
            grid,
            max_depth: vec![0.0; grid.cells],
            deepest: 0.0,
        }
    }
}

/// Everything that defines a substrate; fixed during a run.
#[derive(Debug, Clone, PartialEq)]
pub struct Config {
    pub foot: Foot,
    /// How the loading curve becomes the foot's normal load.
    pub law: NormalLaw,
    /// Height of the undisturbed surface (m).
    pub surface_z: f64,
    pub material: Material,
    pub tangential: Tangential,
    /// Gauss-Legendre panels over the penetrating part of the axis (2 points each).
    pub panels: usize,
    /// Extent and resolution of the plastic memory (used when the material is plastic).
    pub grid: Grid,
}

/// How the table of a flat edge becomes the load on a foot that meets the ground at
/// any angle. Both reproduce the table for a flat edge pressed straight down (the
/// probe protocol).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[repr(i32)]
pub enum NormalLaw {
    /// The table spread along the penetrating part of the axis: `F(d(s))/L` per unit
    /// length. A foot tip meeting the ground at an angle gets a small share of the table
    /// (a 1 mm deep tip of a foot tilted 36 deg on rubber: 0.3 N against 20 N).
    #[default]
    Edge = 0,
    /// Indentation at one point: the whole table force of the capsule's deepest
    /// depth, acting at the deepest end disc's lowest point (the tip, for a foot
    /// pressed toe down; the middle of the edge when the foot lies flat).
    Tip = 1,
}

impl NormalLaw {
    /// The `normal_law` parameter's value `v`, if it names one.
    pub fn from_value(v: i32) -> Option<NormalLaw> {
        [NormalLaw::Edge, NormalLaw::Tip]
            .into_iter()
            .find(|l| *l as i32 == v)
    }
}

/// Tip and heel within this depth of each other (m) make a flat foot for the tip law:
/// its point load then acts mid-edge. 1 nm is far above the rounding of a flat pose
/// (the cosine of a float pi/2 over a 40 mm edge: 2e-18 m) and far below any tilt a
/// rig resolves (25 nrad over 40 mm; one wrist encoder count is 1.5 mrad).
const FLAT_DEPTH: f64 = 1e-9;

/// Where the stick spring is attached: the foot's axis station `s` (body-fixed) and
/// the surface point `x` it was stuck to, in rolled coordinates (see
/// [`ContactModel::evaluate`]: the foot point's x plus `r pitch`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Anchor {
    /// m along the axis from the tip disc's centre.
    pub station: f64,
    /// m on the surface.
    pub x: f64,
}

/// Stick-slip state of the tangential contact.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(i32)]
pub enum TangentialState {
    /// No contact (no normal force).
    Free = 0,
    /// The spring-damper force is within the friction cone.
    Stick = 1,
    /// Capped at `mu Fz`; the anchor slides.
    Slip = 2,
}

/// The hidden state, updated once per communication step.
#[derive(Debug, Clone, PartialEq)]
pub struct History {
    /// `None` for an elastic material.
    pub plastic: Option<PlasticMemory>,
    pub anchor: Option<Anchor>,
    /// Work done by the foot on the substrate since the start (J).
    pub work: f64,
    /// `work` minus the elastic energy stored at the last step (J).
    pub dissipated: f64,
    /// Pose and wrench at the last step, for the trapezoidal work increment.
    pub last_pose: Pose,
    pub last_wrench: Wrench,
    /// Whether any contact so far reached outside the plastic memory grid.
    pub left_grid: bool,
}

/// The contact state for one pose and twist.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Contact {
    pub wrench: Wrench,
    /// Deepest penetration of the capsule below the undisturbed surface (m);
    /// negative: the clearance.
    pub depth: f64,
    /// Length of the penetrating part of the axis (m).
    pub length: f64,
    /// Normal force without the rate factor (N).
    pub static_fz: f64,
    /// Elastic energy stored in the substrate and the stick spring (J).
    pub elastic_energy: f64,
    pub tangential_state: TangentialState,
    /// Stick-spring extension `u` (m): how far the foot's surface at the anchored
    /// station has moved along x since it stuck (rolling included).
    pub tangential_displacement: f64,
    /// x of the centre of pressure (m); the lowest point's x without normal force.
    pub cop_x: f64,
    /// Part of the contact lies outside the plastic memory grid (plastic materials).
    pub outside_grid: bool,
    /// Penetrating interval of axis stations.
    pub interval: Option<(f64, f64)>,
}

/// The foot's kinematics as functions of the axis station `s`.
struct Frame {
    sin: f64,
    cos: f64,
    r: f64,
    l: f64,
    x: f64,
    vx: f64,
    vz: f64,
    w: f64,
    pitch: f64,
    /// Local depth at `s = 0`.
    d0: f64,
}

impl Frame {
    fn new(config: &Config, pose: Pose, twist: Twist) -> Frame {
        let (sin, cos) = pose.pitch.sin_cos();
        let r = config.foot.radius;
        Frame {
            sin,
            cos,
            r,
            l: config.foot.length,
            x: pose.x,
            vx: twist.vx,
            vz: twist.vz,
            w: twist.pitch_rate,
            pitch: pose.pitch,
            d0: config.surface_z - pose.z - r * cos + r,
        }
    }
    /// Local depth of the disc at `s`: surface - (P_z(s) - r).
    fn depth(&self, s: f64) -> f64 {
        self.d0 - s * self.cos
    }
    /// d(depth)/dt at `s`, from the input velocities and pitch rate.
    fn depth_rate(&self, s: f64) -> f64 {
        -self.vz + (self.r + s) * self.sin * self.w
    }
    /// x of the disc's lowest point `Q(s)`.
    fn contact_x(&self, s: f64) -> f64 {
        self.x - (self.r + s) * self.sin
    }
    /// `Q(s) - T`.
    fn lever(&self, s: f64) -> (f64, f64) {
        (-(self.r + s) * self.sin, (self.r + s) * self.cos - self.r)
    }
    /// `Q(s)`'s x in rolled coordinates, `x_Q(s) + r pitch`: its rate is the x
    /// velocity of the foot's surface at `Q(s)` ([`Frame::contact_vx`]). As the foot
    /// rotates, its lowest point moves around the disc, so `x_Q` alone would make the
    /// stick spring stretch when the foot rolls without slipping, and store energy
    /// no force paid for.
    fn rolled_x(&self, s: f64) -> f64 {
        self.contact_x(s) + self.r * self.pitch
    }
    /// x velocity of the foot's material point at `Q(s)`.
    fn contact_vx(&self, s: f64) -> f64 {
        self.vx - self.w * self.lever(s).1
    }
    fn deepest(&self) -> f64 {
        self.d0.max(self.depth(self.l))
    }
    /// Stations `s` in `[0, L]` with positive local depth.
    fn interval(&self) -> Option<(f64, f64)> {
        let (tip, heel) = (self.d0, self.depth(self.l));
        match (tip > 0.0, heel > 0.0) {
            (false, false) => None,
            (true, true) => Some((0.0, self.l)),
            // The depth is linear in s, so cos != 0 when the signs differ.
            (true, false) => Some((0.0, (tip / self.cos).clamp(0.0, self.l))),
            (false, true) => Some(((tip / self.cos).clamp(0.0, self.l), self.l)),
        }
    }
    /// The largest local depth on the part of `[sa, sb]` whose contact points lie
    /// in `[x0, x1)`, if any.
    fn max_depth_between(&self, x0: f64, x1: f64, sa: f64, sb: f64) -> Option<f64> {
        if self.sin.abs() < 1e-12 {
            // (Nearly) vertical: every station presses the same surface location.
            let x = self.contact_x(sa);
            return (x0 <= x && x < x1).then(|| self.depth(sa).max(self.depth(sb)));
        }
        let s_at = |x: f64| (self.x - x) / self.sin - self.r;
        let (s0, s1) = (s_at(x0), s_at(x1));
        let lo = s0.min(s1).max(sa);
        let hi = s0.max(s1).min(sb);
        (lo <= hi).then(|| self.depth(lo).max(self.depth(hi)))
    }
}

/// 2-point Gauss-Legendre abscissa on [-1, 1].
const GAUSS: f64 = 0.577_350_269_189_625_8;

/// The substrate: configuration and hidden state.
#[derive(Debug, Clone, PartialEq)]
pub struct ContactModel {
    pub config: Config,
    pub history: History,
}

impl ContactModel {
    /// A substrate never touched, with the foot at `pose`: hidden state from the start.
    pub fn new(config: Config, pose: Pose, twist: Twist) -> ContactModel {
        let plastic =
            (config.material.residual_fraction > 0.0).then(|| PlasticMemory::new(config.grid));
        let mut model = ContactModel {
            config,
            history: History {
                plastic,
                anchor: None,
                work: 0.0,
                dissipated: 0.0,
                last_pose: pose,
                last_wrench: Wrench::default(),
                left_grid: false,
            },
        };
        let c = model.update(pose, twist);
        model.history.last_wrench = c.wrench;
        // A foot that starts pressed in has done the stored energy's work before.
        model.history.work = c.elastic_energy;
        model
    }

    /// The deepest plastic residual depth left in the surface so far (m).
    pub fn residual_depth(&self) -> f64 {
        self.history
            .plastic
            .as_ref()
            .map_or(0.0, |m| self.config.material.residual_depth(m.deepest))
    }

    /// The contact for `pose` and `twist` with the current hidden state, changing
    /// nothing (outputs between communication steps).
    pub fn evaluate(&self, pose: Pose, twist: Twist) -> Contact {
        let f = Frame::new(&self.config, pose, twist);
        let lowest = if f.d0 >= f.depth(f.l) { 0.0 } else { f.l };
        let mut out = Contact {
            wrench: Wrench::default(),
            depth: f.deepest(),
            length: 0.0,
            static_fz: 0.0,
            elastic_energy: 0.0,
            tangential_state: TangentialState::Free,
            tangential_displacement: 0.0,
            cop_x: f.contact_x(lowest),
            outside_grid: false,
            interval: f.interval(),
        };
        let Some((sa, sb)) = out.interval else {
            return out;
        };
        out.length = sb - sa;
        let material = &self.config.material;
        let c = material.rate_coefficient;
        let l = f.l;
        let (mut fz, mut fz_static, mut my, mut x_sum, mut energy) = (0.0, 0.0, 0.0, 0.0, 0.0);
        // Remembered depth of the node's cell, cached: nodes come in order of s.
        let mut cached: Option<(usize, f64)> = None;
        match self.config.law {
            NormalLaw::Edge => {
                let cuts = self.cuts(&f, sa, sb);
                let total = sb - sa;
                for piece in cuts.windows(2) {
                    let (a, b) = (piece[0], piece[1]);
                    let n = ((self.config.panels as f64 * (b - a) / total).ceil() as usize).max(1);
                    let h = (b - a) / n as f64;
                    for k in 0..n {
                        let mid = a + (k as f64 + 0.5) * h;
                        for s in [mid - 0.5 * h * GAUSS, mid + 0.5 * h * GAUSS] {
                            let w = 0.5 * h;
                            let d = f.depth(s);
                            if d <= 0.0 {
                                continue;
                            }
                            let dmax = self.pressed_to(
                                &f,
                                s,
                                (sa, sb),
                                &mut cached,
                                &mut out.outside_grid,
                            );
                            let density = material.force(d, dmax) / l;
                            let rate = (1.0 + c * f.depth_rate(s)).max(0.0);
                            let q = w * density * rate;
                            let (rx, _) = f.lever(s);
                            fz += q;
                            fz_static += w * density;
                            my -= rx * q;
                            x_sum += f.contact_x(s) * q;
                            energy += w * material.stored_energy(d, dmax) / l;
                        }
                    }
                }
            }
            NormalLaw::Tip => {
                let s = self.load_station(&f, sa, sb);
                let d = f.depth(s);
                let dmax = self.pressed_to(&f, s, (sa, sb), &mut cached, &mut out.outside_grid);
                let force = material.force(d, dmax);
                let q = force * (1.0 + c * f.depth_rate(s)).max(0.0);
                fz = q;
                fz_static = force;
                my = -f.lever(s).0 * q;
                x_sum = f.contact_x(s) * q;
                energy = material.stored_energy(d, dmax);
            }
        }
        out.static_fz = fz_static;
        if fz > 0.0 {
            out.cop_x = x_sum / fz;
        }
        if fz_static > 0.0 {
            let t = self.config.tangential;
            let start = self.load_station(&f, sa, sb);
            let anchor = self.history.anchor.unwrap_or(Anchor {
                station: start,
                x: f.rolled_x(start),
            });
            let station = anchor.station.clamp(0.0, l);
            let u = f.rolled_x(station) - anchor.x;
            let trial = -t.stiffness * u - t.damping * f.contact_vx(station);
            let cap = material.friction_coefficient * fz;
            let fx = if trial.abs() <= cap {
                out.tangential_state = TangentialState::Stick;
                trial
            } else {
                out.tangential_state = TangentialState::Slip;
                cap.copysign(trial)
            };
            out.tangential_displacement = u;
            energy += 0.5 * t.stiffness * u * u;
            out.wrench.fx = fx;
            // The spring acts where its extension is measured, at the anchored
            // station's Q(s): the stick spring is then conservative (its energy
            // changes by the work of its force) and the damper and the slip dissipate.
            my += fx * f.lever(station).1;
        }
        out.wrench.fz = fz;
        out.wrench.my = my;
        out.elastic_energy = energy;
        out
    }

    /// The axis station where the normal load is taken to act when contact starts
    /// (the stick spring's anchor): the middle of the penetrating interval for the edge
    /// law (the tip for a tip landing, the middle for a flat one); for the tip law the
    /// point it loads, the deepest end disc, or mid-edge for a flat foot.
    fn load_station(&self, f: &Frame, sa: f64, sb: f64) -> f64 {
        match self.config.law {
            NormalLaw::Edge => 0.5 * (sa + sb),
            NormalLaw::Tip => {
                let (tip, heel) = (f.d0, f.depth(f.l));
                if (tip - heel).abs() <= FLAT_DEPTH {
                    0.5 * (sa + sb)
                } else if tip > heel {
                    0.0
                } else {
                    f.l
                }
            }
        }
    }

    /// The deepest local depth station `s` (penetrating, in the interval `sa..sb`)
    /// was pressed to: its own depth for an elastic material or outside the memory
    /// grid (which sets `outside`), else its offset from its cell's deepest station
    /// added to the cell's memory. `cached` keeps the last cell's current deepest
    /// depth for stations visited in order.
    fn pressed_to(
        &self,
        f: &Frame,
        s: f64,
        (sa, sb): (f64, f64),
        cached: &mut Option<(usize, f64)>,
        outside: &mut bool,
    ) -> f64 {
        let d = f.depth(s);
        let Some(mem) = &self.history.plastic else {
            return d;
        };
        let Some(cell) = mem.grid.cell_of(f.contact_x(s)) else {
            *outside = true;
            return d;
        };
        let now = match *cached {
            Some((c0, v)) if c0 == cell => v,
            _ => {
                let x0 = mem.grid.x0(cell);
                let v = f
                    .max_depth_between(x0, x0 + mem.grid.cell, sa, sb)
                    .unwrap_or(d);
                *cached = Some((cell, v));
                v
            }
        }
        .max(d);
        // Stations sharing a cell keep their depth offsets from the cell's deepest one.
        d + (mem.max_depth[cell] - now).max(0.0)
    }

    /// Stations where the integrand's polynomial piece changes: the ends, where
    /// the depth crosses a loading-curve point, and where the rate factor crosses 0.
    fn cuts(&self, f: &Frame, sa: f64, sb: f64) -> Vec<f64> {
        let mut cuts = vec![sa, sb];
        let inside = |s: f64| s > sa && s < sb;
        if f.cos != 0.0 {
            for &d in self.config.material.curve.breakpoints() {
                let s = (f.d0 - d) / f.cos;
                if inside(s) {
                    cuts.push(s);
                }
            }
        }
        let c = self.config.material.rate_coefficient;
        let k = f.sin * f.w;
        if c > 0.0 && k != 0.0 {
            let s = (f.vz - 1.0 / c) / k - f.r;
            if inside(s) {
                cuts.push(s);
            }
        }
        cuts.sort_by(f64::total_cmp);
        cuts.dedup();
        cuts
    }

    /// Records the local depths of `pose` in the plastic memory.
    fn remember(&mut self, f: &Frame, sa: f64, sb: f64) -> bool {
        let Some(mem) = self.history.plastic.as_mut() else {
            return false;
        };
        let (xa, xb) = (f.contact_x(sa), f.contact_x(sb));
        let (lo, hi) = (mem.grid.index(xa.min(xb)), mem.grid.index(xa.max(xb)));
        let last = mem.grid.cells as i64 - 1;
        let outside = lo < 0 || hi > last;
        for cell in lo.max(0)..=hi.min(last) {
            let cell = cell as usize;
            let x0 = mem.grid.x0(cell);
            if let Some(d) = f.max_depth_between(x0, x0 + mem.grid.cell, sa, sb)
                && d > mem.max_depth[cell]
            {
                mem.max_depth[cell] = d;
                mem.deepest = mem.deepest.max(d);
            }
        }
        outside
    }

    /// Updates the plastic memory and the anchor for `pose`; returns the contact.
    fn update(&mut self, pose: Pose, twist: Twist) -> Contact {
        let f = Frame::new(&self.config, pose, twist);
        let mut outside = false;
        if let Some((sa, sb)) = f.interval() {
            outside = self.remember(&f, sa, sb);
        }
        let trial = self.evaluate(pose, twist);
        match trial.interval {
            Some((sa, sb)) if trial.static_fz > 0.0 => {
                let start = self.load_station(&f, sa, sb);
                let anchor = self.history.anchor.get_or_insert(Anchor {
                    station: start,
                    x: f.rolled_x(start),
                });
                if trial.tangential_state == TangentialState::Slip {
                    // The anchor slides until the spring alone holds the friction force.
                    anchor.x = f.rolled_x(anchor.station.clamp(0.0, f.l))
                        + trial.wrench.fx / self.config.tangential.stiffness;
                }
            }
            _ => self.history.anchor = None,
        }
        let mut out = self.evaluate(pose, twist);
        out.tangential_state = trial.tangential_state;
        out.outside_grid |= outside;
        self.history.left_grid |= out.outside_grid;
        out
    }

    /// One communication step with the foot at `pose`: updates the plastic memory,
    /// the anchor and the energy accounts, and returns the contact.
    pub fn advance(&mut self, pose: Pose, twist: Twist) -> Contact {
        let out = self.update(pose, twist);
        let h = &mut self.history;
        let (p, w0, w1) = (h.last_pose, h.last_wrench, out.wrench);
        // Trapezoidal work on the substrate; the generalized force of pitch is -My.
        h.work -= 0.5
            * ((w0.fx + w1.fx) * (pose.x - p.x) + (w0.fz + w1.fz) * (pose.z - p.z)
                - (w0.my + w1.my) * (pose.pitch - p.pitch));
        h.last_pose = pose;
        h.last_wrench = w1;
        h.dissipated = h.work - out.elastic_energy;
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::presets::Preset;

    fn model(preset: Preset, pose: Pose) -> ContactModel {
        ContactModel::new(
            Config {
                foot: Foot {
                    length: 0.04,
                    radius: 0.01,
                },
                law: NormalLaw::Edge,
                surface_z: 0.0,
                material: preset.material(),
                tangential: Tangential {
                    stiffness: 2e4,
                    damping: 10.0,
                },
                panels: 64,
                grid: Grid {
                    x_min: -0.1,
                    cell: 0.25e-3,
                    cells: 800,
                },
            },
            pose,
            Twist::default(),
        )
    }

    /// A horizontal foot (pitch 90 deg) with its edge at `depth`.
    fn flat(depth: f64) -> Pose {
        Pose {
            x: 0.0,
            z: 0.01 - depth,
            pitch: std::f64::consts::FRAC_PI_2,
        }
    }

    #[test]
    fn a_flat_edge_gives_the_loading_curve_and_its_moment() {
        let m = model(Preset::Cardboard, flat(-1.0));
        for d in [0.3e-3, 1e-3, 4e-3, 6.5e-3, 8e-3] {
            let c = m.evaluate(flat(d), Twist::default());
            let expected = Preset::Cardboard.curve().force(d);
            assert!(
                (c.wrench.fz - expected).abs() < 1e-12 * expected,
                "{d}: {c:?}"
            );
            // Uniform load centred L/2 behind the tip disc's centre: My = Fz (r + L/2).
            assert!((c.wrench.my - expected * 0.03).abs() < 1e-12 * expected);
            assert!((c.depth - d).abs() < 1e-15);
            assert!((c.length - 0.04).abs() < 1e-15);
            assert!((c.cop_x + 0.03).abs() < 1e-12);
        }
    }

    #[test]
    fn the_tip_is_the_extreme_point_along_the_axis() {
        let m = model(Preset::Rubber, Pose::default());
        for pitch in [0.0, 0.3, -1.0, 1.5] {
            let pose = Pose {
                x: 0.1,
                z: 0.0,
                pitch,
            };
            let f = Frame::new(&m.config, pose, Twist::default());
            // The tip disc's lowest point is r (1 - cos pitch) below the tip.
            assert!((f.deepest() - 0.01 * (1.0 - pitch.cos())).abs() < 1e-15);
        }
        let c = m.evaluate(Pose::default(), Twist::default());
        assert_eq!(c.wrench, Wrench::default());
        assert_eq!(c.interval, None);
    }
}
