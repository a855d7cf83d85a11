//! The picture of the system, drawn from a row of the recording: which models the
//! experiment has ([`Instance`]), the variables each needs ([`wanted`]), and per
//! row the items the page draws ([`Picture::draw`], items as docs/live-view.md
//! describes them).
//!
//! The geometry is each model's own: the jumper's chain from its joint angles
//! (`phi1 = hip`, `phi2 = phi1 - knee`, `phi3 = phi2 + ankle`, each segment along
//! `(sin phi, -cos phi)`), the manipulator's parallelogram from its link table
//! (`manipulator::kinematics`), mapped into the jumper's and the substrate's
//! frame as the manipulator's `frame.*` parameters say.

use std::collections::BTreeMap;

use serde_json::{Value, json};

/// One instance of the experiment as the picture sees it: its model and the
/// start values of its variables (the experiment's, else the model's).
#[derive(Debug, Clone, PartialEq)]
pub struct Instance {
    pub name: String,
    /// The model identifier (`jumper`, `manipulator`, `robot_adapter`, ...).
    pub model: String,
    pub constants: BTreeMap<String, f64>,
}

impl Instance {
    /// The instances of a set-up experiment.
    pub fn of_setup(setup: &cosim_core::Setup) -> Vec<Instance> {
        use cosim_core::description::VariableKind;
        use cosim_core::experiment::Value as V;
        let resolved = setup.resolved();
        resolved
            .instances
            .iter()
            .map(|inst| {
                let md = setup.description(&inst.name);
                let model = md
                    .and_then(|md| md.co_simulation.as_ref())
                    .map(|cs| cs.model_identifier.clone())
                    .or_else(|| {
                        inst.fmu
                            .to_str()
                            .and_then(|f| f.strip_prefix("linked:"))
                            .map(str::to_owned)
                    })
                    .unwrap_or_default();
                let mut constants = BTreeMap::new();
                for v in md.map(|md| md.variables.as_slice()).unwrap_or(&[]) {
                    let start = match &v.kind {
                        VariableKind::Real { start, .. } => *start,
                        VariableKind::Integer { start, .. }
                        | VariableKind::Enumeration { start, .. } => start.map(f64::from),
                        VariableKind::Boolean { start, .. } => {
                            start.map(|b| f64::from(u8::from(b)))
                        }
                        VariableKind::String { .. } => None,
                    };
                    if let Some(s) = start {
                        constants.insert(v.name.clone(), s);
                    }
                }
                for sv in &inst.start_values {
                    let value = match &sv.value {
                        V::Real(x) => Some(*x),
                        V::Integer(i) => Some(f64::from(*i)),
                        V::Boolean(b) => Some(f64::from(u8::from(*b))),
                        V::String(_) => None,
                    };
                    if let Some(x) = value {
                        constants.insert(sv.name.clone(), x);
                    }
                }
                Instance {
                    name: inst.name.clone(),
                    model,
                    constants,
                }
            })
            .collect()
    }

    fn constant(&self, name: &str, default: f64) -> f64 {
        self.constants.get(name).copied().unwrap_or(default)
    }
}

/// The variables (relative names) the picture of a model reads; the first ones
/// are needed, the rest (after `|`) drawn when recorded.
fn model_variables(model: &str) -> (&'static [&'static str], &'static [&'static str]) {
    match model {
        "jumper" => (
            &["hip.angle", "knee.angle", "ankle.angle", "body.height"],
            &[
                "tip.fx",
                "tip.fz",
                "hip_extensor.force",
                "knee_extensor.force",
                "ankle_extensor.force",
            ],
        ),
        "manipulator" => (
            &["shoulder.angle", "elbow.angle", "wrist.angle"],
            &["wrench.fx", "wrench.fz"],
        ),
        "robot_adapter" => (
            &["ee.x", "ee.z", "ee.pitch"],
            &[
                "wrench.fx",
                "wrench.fz",
                "link.connected",
                "link.success_rate",
                "link.losses",
                "link.late",
                "link.round_trip",
                "robot.status",
            ],
        ),
        "aquarium_adapter" => (
            &["theta"],
            &[
                "F_normal",
                "link.connected",
                "link.success_rate",
                "link.losses",
                "link.late",
                "link.round_trip",
                "robot.status",
            ],
        ),
        "substrate" => (&[], &["contact.fx", "contact.fz", "contact.depth"]),
        "aquarium" => (&["theta"], &["F_normal"]),
        "frog" => (&["body_velocity"], &["muscle.force"]),
        "musculotendon" => (
            &[],
            &[
                "tibialis_anterior.force",
                "gastrocnemius_lateralis.force",
                "gastrocnemius_medialis.force",
                "tibialis_anterior.activation",
                "gastrocnemius_lateralis.activation",
                "gastrocnemius_medialis.activation",
            ],
        ),
        "antagonist" => (&["angle"], &["flexor.force", "extensor.force"]),
        _ => (&[], &[]),
    }
}

/// Every variable (`<instance>.<variable>`) the picture would draw from.
pub fn wanted(instances: &[Instance]) -> Vec<String> {
    let mut out = Vec::new();
    for i in instances {
        let (needed, optional) = model_variables(&i.model);
        for v in needed.iter().chain(optional) {
            out.push(format!("{}.{v}", i.name));
        }
    }
    out
}

/// The signals a page plots when it opens: muscle activations and forces, the
/// ground or felt force, body height; a hardware link's round trip and losses; a
/// signals FMU's value.
pub fn defaults(instances: &[Instance], columns: &[String]) -> Vec<String> {
    let mut out = Vec::new();
    for i in instances {
        let names: &[&str] = match i.model.as_str() {
            "jumper" => &[
                "hip_extensor.activation",
                "knee_extensor.activation",
                "ankle_extensor.activation",
                "hip_extensor.force",
                "knee_extensor.force",
                "ankle_extensor.force",
                "body.height",
                "com.z",
                "tip.fz",
            ],
            "substrate" => &["contact.fz"],
            "manipulator" => &["wrench.fz", "tracking.position_error"],
            "robot_adapter" => &["wrench.fz", "link.round_trip", "link.losses", "link.late"],
            "aquarium_adapter" => &["F_normal", "link.round_trip", "link.losses", "link.late"],
            "aquarium" => &["theta", "F_normal"],
            "frog" => &["activation", "muscle.force", "body_velocity"],
            "musculotendon" => &[
                "tibialis_anterior.activation",
                "gastrocnemius_lateralis.activation",
                "gastrocnemius_medialis.activation",
                "tibialis_anterior.force",
                "gastrocnemius_lateralis.force",
                "gastrocnemius_medialis.force",
            ],
            "antagonist" => &["angle", "flexor.force", "extensor.force"],
            "signals" => &["y"],
            _ => &[],
        };
        for n in names {
            let full = format!("{}.{n}", i.name);
            if columns.contains(&full) && !out.contains(&full) {
                out.push(full);
            }
        }
    }
    if out.is_empty() {
        out.extend(columns.iter().take(4).cloned());
    }
    out
}

/// A panel of the picture: fixed bounds `[xmin, zmin, xmax, zmax]`.
#[derive(Debug, Clone, PartialEq)]
pub struct View {
    pub name: String,
    pub unit: &'static str,
    pub bounds: [f64; 4],
}

/// Column indices of one instance's variables (`None`: not recorded).
#[derive(Debug, Clone)]
struct Cols(BTreeMap<&'static str, usize>);

impl Cols {
    fn get(&self, values: &[f64], name: &str) -> Option<f64> {
        self.0
            .get(name)
            .and_then(|&i| values.get(i).copied())
            .filter(|v| v.is_finite())
    }
}

#[derive(Debug, Clone)]
enum Part {
    Jumper {
        lengths: [f64; 3],
        radius: f64,
        fmax: [f64; 3],
    },
    Manipulator {
        links: [f64; 2],
        tip: f64,
        frame: [f64; 3],
    },
    Adapter {
        foot: f64,
    },
    Surface {
        z: f64,
        label: String,
    },
    Foot,
    Frog {
        po: f64,
    },
    Muscles {
        names: [&'static str; 3],
        fmax: [f64; 3],
    },
    Hinge {
        f0: [f64; 2],
    },
}

#[derive(Debug, Clone)]
struct Drawn {
    instance: String,
    view: usize,
    part: Part,
    cols: Cols,
}

/// A hardware link's columns, for the page's link verdict.
#[derive(Debug, Clone)]
struct Link {
    instance: String,
    cols: Cols,
}

/// The picture of an experiment, bound to the columns of its recording.
#[derive(Debug, Clone, Default)]
pub struct Picture {
    views: Vec<View>,
    parts: Vec<Drawn>,
    links: Vec<Link>,
    /// A close-up of the world view (its items, tighter bounds): the jumper and
    /// the foot when the robot's whole arm makes the world view large.
    close_up: Option<(usize, usize)>,
    /// What could not be drawn, and why (shown once by the CLI).
    pub missing: Vec<String>,
}

/// Arrow lengths: metres per newton in the world view.
const FORCE_SCALE: f64 = 0.004;

/// Force arrows in the frog's view, in foot lengths per newton.
const FROG_FORCE_SCALE: f64 = 2.0;

impl Picture {
    /// The picture of `instances`, drawing from the recorded `columns` (names).
    pub fn new(instances: &[Instance], columns: &[String]) -> Picture {
        let index: BTreeMap<&str, usize> = columns
            .iter()
            .enumerate()
            .map(|(i, c)| (c.as_str(), i))
            .collect();
        let mut p = Picture::default();
        let mut world: Option<usize> = None;
        let mut world_bounds = [f64::INFINITY, f64::INFINITY, -f64::INFINITY, -f64::INFINITY];
        let grow = |b: &mut [f64; 4], x: f64, z: f64| {
            b[0] = b[0].min(x);
            b[1] = b[1].min(z);
            b[2] = b[2].max(x);
            b[3] = b[3].max(z);
        };
        let mut frog_view: Option<usize> = None;
        let mut muscles_view: Option<usize> = None;
        for inst in instances {
            let (needed, optional) = model_variables(&inst.model);
            if needed.is_empty() && optional.is_empty() {
                continue;
            }
            let absent: Vec<&str> = needed
                .iter()
                .copied()
                .filter(|v| !index.contains_key(format!("{}.{v}", inst.name).as_str()))
                .collect();
            if !absent.is_empty() {
                p.missing.push(format!(
                    "{} ({}): not recorded: {}",
                    inst.name,
                    inst.model,
                    absent.join(", ")
                ));
                continue;
            }
            let cols = Cols(
                needed
                    .iter()
                    .chain(optional)
                    .filter_map(|&v| {
                        index
                            .get(format!("{}.{v}", inst.name).as_str())
                            .map(|&i| (v, i))
                    })
                    .collect(),
            );
            if cols.0.is_empty() {
                p.missing.push(format!(
                    "{} ({}): none of {} recorded",
                    inst.name,
                    inst.model,
                    optional.join(", ")
                ));
                continue;
            }
            let mut world_view = |p: &mut Picture| -> usize {
                *world.get_or_insert_with(|| {
                    p.views.push(View {
                        name: "world".into(),
                        unit: "m",
                        bounds: [0.0; 4],
                    });
                    p.views.len() - 1
                })
            };
            let part = match inst.model.as_str() {
                "jumper" => {
                    let lengths = [
                        inst.constant("thigh.length", 0.06),
                        inst.constant("shank.length", 0.06),
                        inst.constant("foot.length", 0.04),
                    ];
                    let reach: f64 = lengths.iter().sum();
                    grow(&mut world_bounds, -0.7 * reach, -0.15 * reach);
                    grow(&mut world_bounds, 0.7 * reach, 1.6 * reach);
                    Some((
                        world_view(&mut p),
                        Part::Jumper {
                            lengths,
                            radius: inst.constant("segment_radius", 0.01),
                            fmax: [
                                inst.constant("hip_extensor.fmax", 1.0),
                                inst.constant("knee_extensor.fmax", 1.0),
                                inst.constant("ankle_extensor.fmax", 1.0),
                            ],
                        },
                    ))
                }
                "manipulator" => {
                    use manipulator::kinematics::{FrameMap, LINKS};
                    let d = FrameMap::default();
                    let frame = [
                        inst.constant("frame.x", d.x),
                        inst.constant("frame.z", d.z),
                        inst.constant("frame.angle", d.angle),
                    ];
                    let links = [LINKS[0].length, LINKS[1].length];
                    let tip = inst.constant("ee.tip_length", 0.06);
                    let (bx, bz) = to_interface(frame, 0.0, 0.0);
                    let r = links[0] + links[1] + tip;
                    grow(&mut world_bounds, bx - 0.3 * r, bz - 0.1 * r);
                    grow(&mut world_bounds, bx + 1.1 * r, bz + 1.1 * r);
                    Some((world_view(&mut p), Part::Manipulator { links, tip, frame }))
                }
                "robot_adapter" => {
                    p.links.push(Link {
                        instance: inst.name.clone(),
                        cols: cols.clone(),
                    });
                    let foot = manipulator::kinematics::Attachment::default().tip_length;
                    // The arm as the rig's default geometry puts it.
                    let d = manipulator::kinematics::FrameMap::default();
                    let (bx, bz) = to_interface([d.x, d.z, d.angle], 0.0, 0.0);
                    grow(&mut world_bounds, bx - 0.1, bz - 0.05);
                    grow(&mut world_bounds, 0.15, 0.3);
                    // The robot's substrate is on its side of the link, its surface
                    // the interface frame's z = 0.
                    let v = world_view(&mut p);
                    p.parts.push(Drawn {
                        instance: inst.name.clone(),
                        view: v,
                        part: Part::Surface {
                            z: 0.0,
                            label: format!("substrate ({})", inst.name),
                        },
                        cols: Cols(BTreeMap::new()),
                    });
                    Some((v, Part::Adapter { foot }))
                }
                "substrate" => {
                    let z = inst.constant("surface_z", 0.0);
                    grow(&mut world_bounds, -0.1, z - 0.02);
                    Some((
                        world_view(&mut p),
                        Part::Surface {
                            z,
                            label: inst.name.clone(),
                        },
                    ))
                }
                "aquarium" | "aquarium_adapter" | "frog" => {
                    if inst.model == "aquarium_adapter" {
                        p.links.push(Link {
                            instance: inst.name.clone(),
                            cols: cols.clone(),
                        });
                    }
                    let v = *frog_view.get_or_insert_with(|| {
                        p.views.push(View {
                            name: "swimmer (top view)".into(),
                            unit: "foot lengths",
                            bounds: [-1.8, -1.4, 1.8, 1.4],
                        });
                        p.views.len() - 1
                    });
                    let part = match inst.model.as_str() {
                        "frog" => Part::Frog {
                            po: inst.constant("swim.Po", 1.0),
                        },
                        _ => Part::Foot,
                    };
                    Some((v, part))
                }
                "musculotendon" => {
                    let names = [
                        "tibialis_anterior",
                        "gastrocnemius_lateralis",
                        "gastrocnemius_medialis",
                    ];
                    let v = *muscles_view.get_or_insert_with(|| {
                        p.views.push(View {
                            name: "muscles".into(),
                            unit: "",
                            bounds: [0.0, 0.0, 1.0, 1.0],
                        });
                        p.views.len() - 1
                    });
                    let fmax =
                        names.map(|n| inst.constant(&format!("{n}.max_isometric_force"), 1.0));
                    Some((v, Part::Muscles { names, fmax }))
                }
                "antagonist" => {
                    p.views.push(View {
                        name: format!("hinge {}", inst.name),
                        unit: "m",
                        bounds: [-0.13, -0.13, 0.13, 0.13],
                    });
                    Some((
                        p.views.len() - 1,
                        Part::Hinge {
                            f0: [
                                inst.constant("flexor.f0", 1.0),
                                inst.constant("extensor.f0", 1.0),
                            ],
                        },
                    ))
                }
                _ => None,
            };
            if let Some((view, part)) = part {
                p.parts.push(Drawn {
                    instance: inst.name.clone(),
                    view,
                    part,
                    cols,
                });
            }
        }
        if let Some(w) = world {
            let b = &mut world_bounds;
            if !(b[0] < b[2] && b[1] < b[3]) {
                *b = [-0.15, -0.03, 0.15, 0.2];
            }
            p.views[w].bounds = *b;
            // The jumper's own extent, if the arm's makes the world over twice as wide.
            let jumper = p.parts.iter().find_map(|d| match &d.part {
                Part::Jumper { lengths, .. } => Some(lengths.iter().sum::<f64>()),
                _ => None,
            });
            if let Some(reach) = jumper
                && b[2] - b[0] > 2.0 * 1.4 * reach
            {
                p.views.push(View {
                    name: "close-up".into(),
                    unit: "m",
                    bounds: [-0.7 * reach, -0.15 * reach, 0.7 * reach, 1.6 * reach],
                });
                p.close_up = Some((w, p.views.len() - 1));
            }
        }
        p
    }

    /// Whether the experiment talks to hardware through an adapter.
    pub fn has_link(&self) -> bool {
        !self.links.is_empty()
    }

    pub fn views(&self) -> &[View] {
        &self.views
    }

    /// The views for `/meta`.
    pub fn views_json(&self) -> Value {
        Value::Array(
            self.views
                .iter()
                .map(|v| {
                    let mut j = json!({"name": v.name, "unit": v.unit, "bounds": v.bounds});
                    if v.name == "muscles" {
                        j["bars"] = json!(true);
                    }
                    j
                })
                .collect(),
        )
    }

    /// The items of every view for one row.
    pub fn draw(&self, values: &[f64]) -> Value {
        let mut views: Vec<Vec<Value>> = vec![Vec::new(); self.views.len()];
        // The ground first, under everything else.
        let mut order: Vec<&Drawn> = self.parts.iter().collect();
        order.sort_by_key(|d| !matches!(d.part, Part::Surface { .. }));
        for d in order {
            let items = &mut views[d.view];
            let first = items.len();
            draw_part(d, values, items);
            for item in &mut items[first..] {
                item["of"] = json!(d.instance);
            }
        }
        if let Some((world, close)) = self.close_up {
            views[close] = views[world].clone();
        }
        Value::Array(views.into_iter().map(Value::Array).collect())
    }

    /// The first hardware link's health, from its adapter's outputs.
    pub fn link(&self, values: &[f64]) -> Option<Value> {
        let l = self.links.first()?;
        let get = |n: &str| l.cols.get(values, n);
        let connected = get("link.connected").map(|c| c != 0.0);
        let status = get("robot.status").map(|s| s as i64);
        let success = get("link.success_rate");
        let verdict = if connected == Some(false) || status.is_some_and(|s| s & (4 | 8) != 0) {
            "lost"
        } else if success.is_some_and(|s| s < 0.99) || status.is_some_and(|s| s & 2 != 0) {
            "degraded"
        } else {
            "ok"
        };
        Some(json!({
            "instance": l.instance,
            "connected": connected,
            "success_rate": success,
            "losses": get("link.losses"),
            "late": get("link.late"),
            "round_trip_us": get("link.round_trip").map(|s| s * 1e6),
            "status": status,
            "verdict": verdict,
        }))
    }
}

/// A point of the manipulator's robot frame in the jumper's and the substrate's
/// frame: `p_interface = R(-angle) (p_robot - frame.(x, z))`.
fn to_interface(frame: [f64; 3], x: f64, z: f64) -> (f64, f64) {
    let (s, c) = (-frame[2]).sin_cos();
    let (dx, dz) = (x - frame[0], z - frame[1]);
    (c * dx - s * dz, s * dx + c * dz)
}

fn line(pts: &[(f64, f64)], width: f64, color: &str) -> Value {
    json!({"type": "line", "pts": flat(pts), "width": width, "color": color})
}

fn muscle(pts: &[(f64, f64)], level: f64, label: &str) -> Value {
    json!({"type": "muscle", "pts": flat(pts), "level": level.clamp(0.0, 1.0), "label": label})
}

fn arrow(from: (f64, f64), vec: (f64, f64), label: String) -> Value {
    json!({"type": "arrow", "from": [from.0, from.1], "vec": [vec.0, vec.1], "label": label})
}

fn flat(pts: &[(f64, f64)]) -> Vec<f64> {
    pts.iter().flat_map(|&(x, z)| [x, z]).collect()
}

/// `a + s (b - a)`, then `off` along the left normal of `a -> b`.
fn along(a: (f64, f64), b: (f64, f64), s: f64, off: f64) -> (f64, f64) {
    let (dx, dz) = (b.0 - a.0, b.1 - a.1);
    let n = dx.hypot(dz).max(1e-12);
    (a.0 + s * dx - off * dz / n, a.1 + s * dz + off * dx / n)
}

/// The jumper's joints: hip, knee, ankle, tip (m).
pub fn jumper_points(lengths: [f64; 3], hip_x: f64, height: f64, q: [f64; 3]) -> [(f64, f64); 4] {
    let phi1 = q[0];
    let phi2 = phi1 - q[1];
    let phi3 = phi2 + q[2];
    let mut p = [(hip_x, height); 4];
    for (i, phi) in [phi1, phi2, phi3].into_iter().enumerate() {
        let (s, c) = phi.sin_cos();
        p[i + 1] = (p[i].0 + lengths[i] * s, p[i].1 - lengths[i] * c);
    }
    p
}

/// The manipulator's base, crank top, wrist and foot tip in the interface frame.
pub fn manipulator_points(
    links: [f64; 2],
    tip: f64,
    frame: [f64; 3],
    q: [f64; 3],
) -> [(f64, f64); 4] {
    let (l0, l1) = (links[0], links[1]);
    let top = (l0 * q[0].sin(), l0 * q[0].cos());
    let wrist = (top.0 + l1 * q[1].cos(), top.1 + l1 * q[1].sin());
    let rot = q[1] + q[2];
    let foot = (wrist.0 + tip * rot.cos(), wrist.1 + tip * rot.sin());
    [(0.0, 0.0), top, wrist, foot].map(|(x, z)| to_interface(frame, x, z))
}

fn draw_part(d: &Drawn, v: &[f64], items: &mut Vec<Value>) {
    let get = |n: &str| d.cols.get(v, n);
    match &d.part {
        Part::Jumper {
            lengths,
            radius,
            fmax,
        } => {
            let (Some(q0), Some(q1), Some(q2), Some(zb)) = (
                get("hip.angle"),
                get("knee.angle"),
                get("ankle.angle"),
                get("body.height"),
            ) else {
                return;
            };
            // The hip moves only up and down, at x = 0 (the chain's coordinates are
            // the body height and three joint angles).
            let p = jumper_points(*lengths, 0.0, zb, [q0, q1, q2]);
            let mut segments = line(&p, 2.0 * radius, "#4d4d4d");
            segments["role"] = json!("segments");
            items.push(segments);
            // The trunk: a point mass at the hip.
            items.push(line(&[p[0], p[0]], 5.0 * radius, "#2f2f2f"));
            let names = ["hip_extensor", "knee_extensor", "ankle_extensor"];
            let labels = ["hip", "knee", "ankle"];
            let paths = [
                // Behind the hip, onto the thigh.
                [
                    along(p[0], p[1], -0.25, -1.6 * radius),
                    along(p[0], p[1], 0.5, -1.4 * radius),
                ],
                // Over the front of the knee: the thigh onto the shank.
                [
                    along(p[0], p[1], 0.35, 1.4 * radius),
                    along(p[1], p[2], 0.3, 1.4 * radius),
                ],
                // Down the back of the shank onto the heel.
                [
                    along(p[1], p[2], 0.25, -1.4 * radius),
                    along(p[2], p[3], -0.2, -1.4 * radius),
                ],
            ];
            for k in 0..3 {
                if let Some(f) = get(&format!("{}.force", names[k])) {
                    let fmax = if fmax[k] > 0.0 { fmax[k] } else { 1.0 };
                    items.push(muscle(&paths[k], f / fmax, labels[k]));
                }
            }
            if let (Some(fx), Some(fz)) = (get("tip.fx"), get("tip.fz"))
                && fx.hypot(fz) > 1e-3
            {
                items.push(arrow(
                    p[3],
                    (fx * FORCE_SCALE, fz * FORCE_SCALE),
                    format!("{:.1} N", fx.hypot(fz)),
                ));
            }
        }
        Part::Manipulator { links, tip, frame } => {
            let (Some(q0), Some(q1), Some(q2)) = (
                get("shoulder.angle"),
                get("elbow.angle"),
                get("wrist.angle"),
            ) else {
                return;
            };
            let p = manipulator_points(*links, *tip, *frame, [q0, q1, q2]);
            let mut arm = line(&p[..3], 0.012, "#1f5f8b");
            arm["role"] = json!("arm");
            items.push(arm);
            let mut foot = line(&p[2..], 0.008, "#e08214");
            foot["role"] = json!("foot");
            items.push(foot);
            items.push(line(&[p[0], p[0]], 0.03, "#163f5c"));
            felt_force(get("wrench.fx"), get("wrench.fz"), p[3], items);
        }
        Part::Adapter { foot } => {
            let (Some(x), Some(z), Some(pitch)) = (get("ee.x"), get("ee.z"), get("ee.pitch"))
            else {
                return;
            };
            // The robot reports its foot's pose only: its arm drawn by the
            // manipulator's own inverse kinematics, with the rig's default geometry.
            {
                use manipulator::kinematics::{Arm, FrameMap, JointRanges, LINKS, Pose};
                let map = FrameMap::default();
                let target = map.pose_to_robot(&Pose::new(x, z, pitch));
                let arm = Arm::default();
                let ik = arm.inverse(&target, &Pose::new(0.0, 0.0, 0.0), &JointRanges::default());
                let p = manipulator_points(
                    [LINKS[0].length, LINKS[1].length],
                    arm.ee.tip_length,
                    [map.x, map.z, map.angle],
                    [ik.q[0], ik.q[1], ik.q[2]],
                );
                let mut links = line(&p[..3], 0.012, "#9fb7c9");
                links["role"] = json!("arm");
                items.push(links);
            }
            // The foot from its heel (the wrist axis) to its tip, along `pitch`
            // (from -z towards +x).
            let (s, c) = pitch.sin_cos();
            let heel = (x - foot * s, z + foot * c);
            let mut foot_line = line(&[heel, (x, z)], 0.008, "#e08214");
            foot_line["role"] = json!("foot");
            items.push(foot_line);
            items.push(line(&[heel, heel], 0.02, "#1f5f8b"));
            items.push(json!({"type": "text", "at": [heel.0, heel.1 + 0.02], "text": format!("{} (robot)", d.instance)}));
            felt_force(get("wrench.fx"), get("wrench.fz"), (x, z), items);
        }
        Part::Surface { z, label } => {
            items.push(json!({"type": "ground", "z": z, "label": label}));
        }
        Part::Foot => {
            let Some(theta) = get("theta") else { return };
            // Top view: the ankle at the origin, the body swimming towards +x; the
            // toe at `theta` from the body's axis (0 forward: the stroke sweeps it
            // back, the water's normal force on it has the thrust F sin(theta)).
            let (s, c) = theta.sin_cos();
            let toe = (c, s);
            items.push(line(&[(0.0, 0.0), toe], 0.12, "#1b7837"));
            if let Some(f) = get("F_normal") {
                let mid = (0.5 * toe.0, 0.5 * toe.1);
                // The force on the plate along its normal: (sin, -cos) F, whose x is
                // the thrust.
                let n = (s, -c);
                items.push(arrow(
                    mid,
                    (n.0 * f * FROG_FORCE_SCALE, n.1 * f * FROG_FORCE_SCALE),
                    format!("{:.3} N", f),
                ));
            }
        }
        Part::Frog { po } => {
            if let Some(vb) = get("body_velocity") {
                items.push(line(&[(0.0, 0.0), (1.2, 0.0)], 0.35, "#8c96c6"));
                items.push(arrow(
                    (1.2, 0.0),
                    (vb * 1.0, 0.0),
                    format!("body {:.3} m/s", vb),
                ));
            }
            if let Some(f) = get("muscle.force") {
                let po = if *po > 0.0 { *po } else { 1.0 };
                items.push(muscle(&[(0.9, 0.25), (0.05, 0.1)], f / po, "plantaris"));
            }
        }
        Part::Muscles { names, fmax } => {
            for (k, n) in names.iter().enumerate() {
                let Some(f) = get(&format!("{n}.force")) else {
                    continue;
                };
                let a = get(&format!("{n}.activation"));
                let fmax = if fmax[k] > 0.0 { fmax[k] } else { 1.0 };
                let value = match a {
                    Some(a) => format!("{f:.0} N, a {a:.2}"),
                    None => format!("{f:.0} N"),
                };
                items.push(json!({"type": "bar", "label": format!("{}.{n}", d.instance), "level": (f / fmax).clamp(0.0, 1.0), "value": value}));
            }
        }
        Part::Hinge { f0 } => {
            let Some(angle) = get("angle") else { return };
            let (s, c) = angle.sin_cos();
            let limb = (0.11 * c, 0.11 * s);
            items.push(line(&[(-0.11, 0.0), (0.0, 0.0)], 0.012, "#7f7f7f"));
            items.push(line(&[(0.0, 0.0), limb], 0.01, "#4d4d4d"));
            let insertion = (0.04 * c, 0.04 * s);
            for (k, (name, origin)) in [("flexor", (-0.08, 0.025)), ("extensor", (-0.08, -0.025))]
                .into_iter()
                .enumerate()
            {
                if let Some(f) = get(&format!("{name}.force")) {
                    let f0 = if f0[k] > 0.0 { f0[k] } else { 1.0 };
                    items.push(muscle(&[origin, insertion], f / f0, name));
                }
            }
            items.push(json!({"type": "text", "at": [-0.12, 0.11], "text": format!("{}: {:.1} deg", d.instance, angle.to_degrees())}));
        }
    }
}

fn felt_force(fx: Option<f64>, fz: Option<f64>, at: (f64, f64), items: &mut Vec<Value>) {
    if let (Some(fx), Some(fz)) = (fx, fz)
        && fx.hypot(fz) > 1e-3
    {
        items.push(arrow(
            at,
            (fx * FORCE_SCALE, fz * FORCE_SCALE),
            format!("felt {:.1} N", fx.hypot(fz)),
        ));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn inst(name: &str, model: &str) -> Instance {
        Instance {
            name: name.into(),
            model: model.into(),
            constants: BTreeMap::new(),
        }
    }

    #[test]
    fn the_jumper_chain_hangs_straight_at_zero_angles() {
        let p = jumper_points([0.06, 0.06, 0.04], 0.0, 0.2, [0.0; 3]);
        for (got, want) in p
            .iter()
            .zip([(0.0, 0.2), (0.0, 0.14), (0.0, 0.08), (0.0, 0.04)])
        {
            assert!((got.0 - want.0).abs() < 1e-15 && (got.1 - want.1).abs() < 1e-15);
        }
        // The hip folded a quarter turn forward: the thigh along +x, the shank and
        // foot too when knee and ankle are 0.
        let p = jumper_points(
            [0.06, 0.06, 0.04],
            0.0,
            0.2,
            [std::f64::consts::FRAC_PI_2, 0.0, 0.0],
        );
        assert!((p[3].0 - 0.16).abs() < 1e-15 && (p[3].1 - 0.2).abs() < 1e-15);
    }

    #[test]
    fn the_manipulators_default_middle_pose_puts_its_foot_tip_at_the_interface_origin() {
        use manipulator::kinematics::{FrameMap, LINKS};
        let d = FrameMap::default();
        let p = manipulator_points(
            [LINKS[0].length, LINKS[1].length],
            0.06,
            [d.x, d.z, d.angle],
            [0.0, 0.0, -std::f64::consts::FRAC_PI_2],
        );
        assert!(p[3].0.abs() < 1e-12 && p[3].1.abs() < 1e-12, "{:?}", p[3]);
        // The base: the interface origin's robot-frame position, negated.
        assert!((p[0].0 + d.x).abs() < 1e-15 && (p[0].1 + d.z).abs() < 1e-15);
    }

    #[test]
    fn a_model_whose_pose_is_not_recorded_is_named_and_left_out() {
        let i = [inst("jumper", "jumper"), inst("leg", "musculotendon")];
        let cols: Vec<String> = ["jumper.hip.angle", "leg.knee.moment"]
            .map(String::from)
            .to_vec();
        let p = Picture::new(&i, &cols);
        assert_eq!(p.missing.len(), 2, "{:?}", p.missing);
        assert!(p.missing[0].contains("knee.angle"), "{:?}", p.missing);
        assert!(p.views().is_empty());
    }

    #[test]
    fn the_link_verdict_follows_the_adapters_outputs() {
        let i = [inst("robot", "robot_adapter")];
        let cols: Vec<String> = [
            "robot.ee.x",
            "robot.ee.z",
            "robot.ee.pitch",
            "robot.link.connected",
            "robot.link.success_rate",
            "robot.robot.status",
        ]
        .map(String::from)
        .to_vec();
        let p = Picture::new(&i, &cols);
        let verdict = |v: &[f64]| p.link(v).unwrap()["verdict"].as_str().unwrap().to_owned();
        assert_eq!(verdict(&[0.0, 0.0, 0.0, 1.0, 1.0, 1.0]), "ok");
        assert_eq!(verdict(&[0.0, 0.0, 0.0, 1.0, 0.95, 1.0]), "degraded");
        assert_eq!(verdict(&[0.0, 0.0, 0.0, 1.0, 1.0, 1.0 + 8.0]), "lost");
        assert_eq!(verdict(&[0.0, 0.0, 0.0, 0.0, 1.0, 1.0]), "lost");
        // The foot hanging straight down (pitch 0) 1 cm ahead of the interface
        // origin: its tip there, its heel 6 cm above; the arm that the manipulator's
        // inverse kinematics finds ends at that heel (its wrist axis).
        let items = p.draw(&[0.01, 0.0, 0.0, 1.0, 1.0, 1.0]);
        let items = items[0].as_array().unwrap();
        assert_eq!(
            items[0]["type"], "ground",
            "the robot's substrate, under the rest"
        );
        let pts = |role: &str| -> Vec<f64> {
            let item = items.iter().find(|i| i["role"] == role).unwrap();
            serde_json::from_value(item["pts"].clone()).unwrap()
        };
        let foot = pts("foot");
        let close = |a: f64, b: f64| (a - b).abs() < 1e-12;
        assert!(close(foot[2], 0.01) && close(foot[3], 0.0), "{foot:?}");
        assert!(close(foot[0], 0.01) && close(foot[1], 0.06), "{foot:?}");
        let arm = pts("arm");
        let n = arm.len();
        assert!(
            close(arm[n - 2], foot[0]) && close(arm[n - 1], foot[1]),
            "{arm:?} {foot:?}"
        );
    }
}
