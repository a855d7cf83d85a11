//! Forward and inverse kinematics, workspace clamping, and the dynamics model
//! against the energies of the centre-of-mass list of fmus/manipulator/README.md.

use manipulator::dynamics::Dynamics;
use manipulator::kinematics::{ANGLE_SCALE, Arm, JointRanges, Pose, wrap};
use nalgebra::{Matrix3, Vector3};
use proptest::prelude::*;

/// A joint configuration strictly inside the default ranges.
fn inside() -> impl Strategy<Value = Vector3<f64>> {
    let r = JointRanges::default();
    let m = 1e-6;
    (
        r.min[0] + m..r.max[0] - m,
        r.min[1] + m..r.max[1] - m,
        r.min[2] + m..r.max[2] - m,
    )
        .prop_map(|(a, b, c)| Vector3::new(a, b, c))
}

fn rates() -> impl Strategy<Value = Vector3<f64>> {
    (-5.0..5.0, -5.0..5.0, -20.0..20.0).prop_map(|(a, b, c)| Vector3::new(a, b, c))
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    /// IK(FK(q)) = q and J^-1 (J qd) = qd everywhere in the joint ranges.
    #[test]
    fn inverse_kinematics_inverts_forward_kinematics(q in inside(), qd in rates(), tip in 0.0..0.1f64) {
        let mut arm = Arm::default();
        arm.ee.tip_length = tip;
        let r = JointRanges::default();
        let pose = arm.interface_pose(&q);
        let rate = arm.interface_rate(&q, &qd);
        let s = arm.inverse(&pose, &rate, &r);
        prop_assert!(!s.clamped);
        prop_assert!((s.q - q).norm() < 1e-9, "q {} -> {}", q, s.q);
        prop_assert!((s.qd - qd).norm() < 1e-7 * (1.0 + qd.norm()), "qd {} -> {}", qd, s.qd);
    }

    /// Any finite target gives finite joints inside the ranges; unreachable ones are
    /// flagged, and the clamped pose is no farther than any reachable neighbour.
    #[test]
    fn unreachable_targets_are_clamped_without_nan(
        x in -2.0..2.0f64, z in -2.0..2.0f64, rot in -10.0..10.0f64,
        vx in -1.0..1.0f64, vz in -1.0..1.0f64, w in -10.0..10.0f64,
    ) {
        let arm = Arm::default();
        let r = JointRanges::default();
        let target = Pose::new(x, z, rot);
        let s = arm.inverse(&target, &Pose::new(vx, vz, w), &r);
        prop_assert!(s.q.iter().chain(s.qd.iter()).all(|v| v.is_finite()));
        prop_assert!(r.contains(&s.q, 1e-12));
        let cost = |q: &Vector3<f64>| {
            let p = arm.interface_pose(q);
            (p.x - x).powi(2) + (p.z - z).powi(2) + (ANGLE_SCALE * wrap(p.angle - rot)).powi(2)
        };
        if s.clamped {
            let c = cost(&s.q);
            for i in 0..3 {
                for h in [-1e-4, 1e-4] {
                    let mut n = s.q;
                    n[i] += h;
                    let n = r.clamp(&n);
                    prop_assert!(cost(&n) >= c - 1e-12, "neighbour {} is nearer than {}", n, s.q);
                }
            }
        } else {
            prop_assert!(cost(&s.q) < 1e-20);
        }
    }
}

#[test]
fn far_and_out_of_range_targets_are_flagged() {
    let arm = Arm::default();
    let r = JointRanges::default();
    // Out of reach (1 m away), and reachable in distance but beyond the wrist range.
    for target in [Pose::new(1.0, 0.2, 0.0), Pose::new(0.25, 0.19, 1.5)] {
        let s = arm.inverse(&target, &Pose::new(0.1, 0.0, 0.0), &r);
        assert!(s.clamped, "{target:?}");
        assert!(s.q.iter().chain(s.qd.iter()).all(|v| v.is_finite()));
        println!(
            "clamped {target:?} -> q = {:?} deg, reached {:?}",
            s.q.map(f64::to_degrees),
            arm.interface_pose(&s.q)
        );
    }
    // Out of reach straight ahead: the arm stretches as far as its ranges allow
    // towards it (q0 = 40 deg, q1 = 40 deg is |q0 + q1| = 80 deg: folded, so the
    // nearest pose has the elbow as open as the box allows along the line of sight).
    let s = arm.inverse(&Pose::new(1.0, 0.25, 0.0), &Pose::default(), &r);
    let p = arm.interface_pose(&s.q);
    assert!(p.x > 0.45, "reached x = {}", p.x);
}

/// Central differences of `f` along `dq`.
fn directional(f: impl Fn(&Vector3<f64>) -> f64, q: &Vector3<f64>, dq: &Vector3<f64>) -> f64 {
    let h = 1e-6;
    (f(&(q + dq * h)) - f(&(q - dq * h))) / (2.0 * h)
}

fn dynamics_with_offsets(a: f64, b: f64) -> Dynamics {
    let mut d = Dynamics::default();
    d.arm.ee.cx = a;
    d.arm.ee.cz = b;
    d.arm.ee.inertia = d.arm.ee.mass * (a * a + b * b) + 1.2e-5;
    d
}

/// Kinetic energy from the centre-of-mass list: translational of each centre of mass
/// (velocities by central differences) plus rotational about it.
fn kinetic_energy(d: &Dynamics, q: &Vector3<f64>, qd: &Vector3<f64>) -> f64 {
    let l = &d.arm.links;
    let e = &d.arm.ee;
    let masses = [
        l[0].mass, l[1].mass, l[2].mass, l[3].mass, l[4].mass, e.mass,
    ];
    let com_inertia = [
        l[0].inertia - l[0].mass * (l[0].cx.powi(2) + l[0].cz.powi(2)),
        l[1].inertia - l[1].mass * (l[1].cx.powi(2) + l[1].cz.powi(2)),
        l[2].inertia - l[2].mass * (l[2].cx.powi(2) + l[2].cz.powi(2)),
        l[3].inertia - l[3].mass * (l[3].cx.powi(2) + l[3].cz.powi(2)),
        l[4].inertia - l[4].mass * (l[4].cx.powi(2) + l[4].cz.powi(2)),
        e.inertia - e.mass * (e.cx.powi(2) + e.cz.powi(2)),
    ];
    (0..6)
        .map(|i| {
            let vx = directional(|q| d.arm.centres_of_mass(q)[i].0, q, qd);
            let vz = directional(|q| d.arm.centres_of_mass(q)[i].1, q, qd);
            let w = directional(|q| d.arm.centres_of_mass(q)[i].2, q, qd);
            0.5 * masses[i] * (vx * vx + vz * vz) + 0.5 * com_inertia[i] * w * w
        })
        .sum()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(300))]

    /// G = dV/dq of the centre-of-mass list, with any EE offset.
    #[test]
    fn gravity_torque_is_the_gradient_of_the_potential(q in inside(), a in -0.05..0.05f64, b in -0.05..0.05f64) {
        let d = dynamics_with_offsets(a, b);
        let g = d.gravity_torque(&q);
        for i in 0..3 {
            let fd = directional(|q| d.potential_energy(q), &q, &Vector3::ith(i, 1.0));
            prop_assert!((fd - g[i]).abs() < 1e-8, "G[{i}] = {} but dV/dq = {fd}", g[i]);
        }
    }

    /// The analytic slopes of the Lagrangian mass matrix equal its central
    /// differences (step 1e-6 rad: truncation and rounding about 1e-10 here).
    #[test]
    fn mass_matrix_slopes_against_central_differences(q in inside(), a in -0.05..0.05f64, b in -0.05..0.05f64) {
        let d = dynamics_with_offsets(a, b);
        let (m, slopes) = d.lagrangian_mass_matrix_and_slopes(&q);
        prop_assert_eq!(m, d.lagrangian_mass_matrix(&q));
        let h = 1e-6;
        for (k, slope) in slopes.iter().enumerate() {
            let e = Vector3::ith(k, h);
            let numeric = (d.lagrangian_mass_matrix(&(q + e)) - d.lagrangian_mass_matrix(&(q - e))) / (2.0 * h);
            prop_assert!((slope - numeric).norm() < 1e-8, "dM/dq{k}: {slope} vs {numeric}");
        }
    }

    /// The Lagrangian mass matrix is the kinetic energy's quadratic form, and the published M
    /// differs from it by exactly the forearm coupling and the EE offset terms, so it
    /// equals it where q0 + q1 = 0 with the EE's centre of mass on the wrist axis.
    #[test]
    fn mass_matrix_against_the_kinetic_energy(q in inside(), qd in rates(), a in -0.05..0.05f64, b in -0.05..0.05f64) {
        let d = dynamics_with_offsets(a, b);
        let ke = kinetic_energy(&d, &q, &qd);
        let full = d.lagrangian_mass_matrix(&q);
        prop_assert!((0.5 * qd.dot(&(full * qd)) - ke).abs() < 1e-7 * (1.0 + ke), "KE {ke}");

        let plain = dynamics_with_offsets(0.0, 0.0);
        let on_diagonal = Vector3::new(q[0], -q[0], q[2]);
        let ke = kinetic_energy(&plain, &on_diagonal, &qd);
        let m = plain.mass_matrix(&on_diagonal);
        prop_assert!((0.5 * qd.dot(&(m * qd)) - ke).abs() < 1e-7 * (1.0 + ke), "the published M off the KE at q0 + q1 = 0");
    }
}

/// How far the published simplified M is from the Lagrangian's over the workspace (default EE).
#[test]
fn simplified_mass_matrix_error_over_the_workspace() {
    let d = Dynamics::default();
    let r = JointRanges::default();
    let (mut worst, mut at) = (0.0f64, Vector3::zeros());
    let n = 20;
    for i in 0..=n {
        for j in 0..=n {
            for k in 0..=n {
                let f = |lo: f64, hi: f64, t: usize| lo + (hi - lo) * t as f64 / n as f64;
                let q = Vector3::new(
                    f(r.min[0], r.max[0], i),
                    f(r.min[1], r.max[1], j),
                    f(r.min[2], r.max[2], k),
                );
                let (m, full) = (d.mass_matrix(&q), d.lagrangian_mass_matrix(&q));
                let rel = (m - full).norm() / full.norm();
                if rel > worst {
                    worst = rel;
                    at = q;
                }
            }
        }
    }
    println!(
        "published M vs Lagrangian M: worst relative Frobenius difference {worst:.3} at q = {:?} deg",
        at.map(f64::to_degrees)
    );
    // Dominated by the forearm coupling m1 l0 cx1 sin(q0 + q1) (up to 0.0143 kg.m2 at
    // |q0 + q1| = 80 deg, against M00 = 0.032 kg.m2).
    assert!(worst > 0.1 && worst < 0.6, "{worst}");
}

/// The published model prints M and G for the opposite sense of q1 and q2 (positive downwards):
/// this crate's M, G are them under q1 -> -q1, q2 -> -q2.
#[test]
fn model_is_section_4_with_q1_and_q2_mirrored() {
    let d = dynamics_with_offsets(0.03, 0.01);
    let l = &d.arm.links;
    let e = &d.arm.ee;
    let g = d.gravity;
    let (l0, l1, l2) = (l[0].length, l[1].length, l[2].length);
    let (m0, m1, m2, m3, m4) = (l[0].mass, l[1].mass, l[2].mass, l[3].mass, l[4].mass);
    let (cz0, cx1, cz2, cz3, cz4) = (l[0].cz, l[1].cx, l[2].cz, l[3].cz, l[4].cz);
    let (i0, i1, i2, i3, i4) = (
        l[0].inertia,
        l[1].inertia,
        l[2].inertia,
        l[3].inertia,
        l[4].inertia,
    );
    let (mee, iee, cxe, cze) = (e.mass, e.inertia, e.cx, e.cz);
    let section4_m = |q: &Vector3<f64>| {
        let c = l0 * l1 * mee * (q[0] - q[1]).sin();
        Matrix3::new(
            i0 + i3 + i4 + m1 * l0 * l0 + mee * l0 * l0,
            c,
            0.0,
            c,
            i1 + i2 + l2 * l2 * (m3 + m4) + iee + l1 * l1 * mee,
            iee,
            0.0,
            iee,
            iee,
        )
    };
    let section4_g = |q: &Vector3<f64>| {
        let r = q[1] + q[2];
        Vector3::new(
            -g * q[0].sin() * (cz0 * m0 + l0 * m1 + cz3 * m3 + cz4 * m4)
                - g * l0 * mee * q[0].sin(),
            -g * (cx1 * m1 * q[1].cos() + cz2 * m2 * q[1].sin())
                - g * mee * (cxe * r.cos() + cze * r.sin() + l1 * q[1].cos()),
            -g * mee * (cxe * r.cos() + cze * r.sin()),
        )
    };
    let s = Matrix3::from_diagonal(&Vector3::new(1.0, -1.0, -1.0));
    for q in [
        Vector3::new(0.1, -0.3, -1.2),
        Vector3::new(-0.5, 0.6, 0.2),
        Vector3::new(0.3, 0.2, -2.0),
    ] {
        let mirrored = s * q;
        assert!((d.mass_matrix(&q) - s * section4_m(&mirrored) * s).norm() < 1e-15);
        assert!((d.gravity_torque(&q) - s * section4_g(&mirrored)).norm() < 1e-14);
    }
}

/// Two targets the property above once found where the clamped Newton search
/// stalled at a corner of the joint box short of the nearest pose.
#[test]
fn clamped_targets_that_stalled_the_newton_search() {
    let arm = Arm::default();
    let r = JointRanges::default();
    for (x, z, rot) in [
        (0.03887773928953404, -0.36441760880029594, 6.750732640666425),
        (0.8604567118981049, 1.8619013812888485, -9.333899501074484),
    ] {
        let s = arm.inverse(&Pose::new(x, z, rot), &Pose::new(0.0, 0.0, 0.0), &r);
        assert!(s.clamped);
        let cost = |q: &Vector3<f64>| {
            let p = arm.interface_pose(q);
            (p.x - x).powi(2) + (p.z - z).powi(2) + (ANGLE_SCALE * wrap(p.angle - rot)).powi(2)
        };
        let c = cost(&s.q);
        for i in 0..3 {
            for h in [-1e-4, 1e-4] {
                let mut n = s.q;
                n[i] += h;
                assert!(
                    cost(&r.clamp(&n)) >= c - 1e-12,
                    "({x}, {z}, {rot}): joint {i} {h:+}"
                );
            }
        }
    }
}
