//! Parameters: bad values are refused naming the variable; table files replace the
//! preset's curve, resolved absolute or against the resources folder, and their
//! errors name the file and the line.

mod common;

use std::f64::consts::FRAC_PI_2;
use std::io::Write;

use common::{Fmu, Setup, flat_z};
use fmu_kit::Status;

fn refused(setup: &Setup, words: &[&str]) {
    let (fmu, status) = Fmu::try_new(setup);
    assert_eq!(status, Status::Error, "{:?}", fmu.problems());
    let msg = fmu.problems().join("\n");
    for w in words {
        assert!(msg.contains(w), "\"{w}\" not in: {msg}");
    }
}

#[test]
fn bad_parameters_name_the_variable() {
    refused(
        &Setup::preset(0).with("foot_radius", -0.01),
        &["foot_radius", "min=0"],
    );
    refused(&Setup::preset(0).with("foot_length", 0.0), &["foot_length"]);
    refused(
        &Setup::preset(0).with("rate_coefficient", -0.5),
        &["rate_coefficient = -0.5", "-1 for the preset"],
    );
    refused(
        &Setup::preset(0).with("friction_coefficient", -0.2),
        &["friction_coefficient"],
    );
    refused(
        &Setup::preset(0).with("residual_fraction", 0.99),
        &["residual_fraction", "max=0.95"],
    );
    refused(
        &Setup::preset(0)
            .with("plastic.x_min", 0.1)
            .with("plastic.x_max", -0.1),
        &["plastic.x_max", "plastic.x_min"],
    );
    refused(
        &Setup::preset(2)
            .with("plastic.cell", 1e-6)
            .with("plastic.x_max", 100.0),
        &["cells", "plastic.cell"],
    );
    refused(&Setup::preset(5), &["preset", "max=4"]);
}

#[test]
fn parameters_override_the_preset() {
    let mut fmu = Fmu::new(
        &Setup::preset(0)
            .with("friction_coefficient", 0.3)
            .with("rate_coefficient", 0.0)
            .with("residual_fraction", 0.5),
    );
    assert_eq!(fmu.get(fmu.v.material_friction_coefficient), 0.3);
    assert_eq!(fmu.get(fmu.v.material_rate_coefficient), 0.0);
    assert_eq!(fmu.get(fmu.v.material_residual_fraction), 0.5);
    // Plastic rubber now: load to 1 mm, back to 0.75 mm is at the unloading curve's
    // (1 mm (0.75 - 0.5)/(1 - 0.5)) = 0.5 mm point: 10 N.
    fmu.pose(0.0, flat_z(1e-3), FRAC_PI_2, 0.0, -1.0, 0.0);
    fmu.step(1e-3);
    assert!(
        (fmu.get(fmu.v.fz) - 20.0).abs() < 1e-12,
        "no rate effect at 1 m/s"
    );
    fmu.pose(0.0, flat_z(0.75e-3), FRAC_PI_2, 0.0, 0.0, 0.0);
    assert!((fmu.get(fmu.v.fz) - 10.0).abs() < 1e-9);
    let defaults = Fmu::new(&Setup::preset(3));
    let mut d = defaults;
    assert_eq!(d.get(d.v.material_friction_coefficient), 1.0);
    assert_eq!(d.get(d.v.material_residual_fraction), 0.5);
}

fn write(dir: &std::path::Path, name: &str, text: &str) -> std::path::PathBuf {
    let path = dir.join(name);
    std::fs::File::create(&path)
        .unwrap()
        .write_all(text.as_bytes())
        .unwrap();
    path
}

#[test]
fn a_table_file_replaces_the_preset_curve() {
    let dir = tempfile::tempdir().unwrap();
    let path = write(
        dir.path(),
        "soil.csv",
        "# a soft soil\ndepth_m,force_N\n0,0\n0.004,2\n0.008,10\n",
    );
    let mut setup = Setup::preset(2); // foam's rate, friction and plasticity stay
    setup.table_file = Some(path.display().to_string());
    let mut fmu = Fmu::new(&setup.with("rate_coefficient", 0.0));
    fmu.pose(0.0, flat_z(6e-3), FRAC_PI_2, 0.0, 0.0, 0.0);
    assert!((fmu.get(fmu.v.fz) - 6.0).abs() < 1e-12);
    assert_eq!(fmu.get(fmu.v.material_residual_fraction), 0.3);

    // Relative to the resources folder.
    write(dir.path(), "rel.csv", "depth_m,force_N\n0,0\n0.001,50\n");
    let setup = Setup {
        preset: 0,
        table_file: Some("rel.csv".into()),
        resources: Some(dir.path().to_path_buf()),
        ..Setup::default()
    };
    let mut fmu = Fmu::new(&setup);
    fmu.pose(0.0, flat_z(0.5e-3), FRAC_PI_2, 0.0, 0.0, 0.0);
    assert!((fmu.get(fmu.v.fz) - 25.0).abs() < 1e-12);
}

#[test]
fn bad_table_files_name_the_file_and_line() {
    let dir = tempfile::tempdir().unwrap();
    let with_file = |file: String| Setup {
        preset: 0,
        table_file: Some(file),
        resources: Some(dir.path().to_path_buf()),
        ..Setup::default()
    };
    refused(
        &with_file("missing.csv".into()),
        &[
            "table_file \"missing.csv\"",
            "missing.csv",
            "cannot be read",
        ],
    );
    write(
        dir.path(),
        "bad_line.csv",
        "depth_m,force_N\n0,0\n0.001 5\n",
    );
    refused(
        &with_file("bad_line.csv".into()),
        &["bad_line.csv", "line 3", "0.001 5"],
    );
    write(
        dir.path(),
        "back.csv",
        "depth_m,force_N\n0,0\n0.002,5\n0.001,6\n",
    );
    refused(
        &with_file("back.csv".into()),
        &["back.csv", "line 4", "increase strictly"],
    );
    write(dir.path(), "mm.csv", "depth_mm,force_N\n0,0\n1.5,30\n");
    refused(
        &with_file("mm.csv".into()),
        &["mm.csv", "line 1", "depth_m,force_N"],
    );
    write(dir.path(), "neg.csv", "depth_m,force_N\n0,0\n0.001,-2\n");
    refused(
        &with_file("neg.csv".into()),
        &["neg.csv", "line 3", "negative"],
    );
    // A relative path without a resources folder cannot be resolved.
    let mut setup = Setup::preset(0);
    setup.table_file = Some("rel.csv".into());
    refused(
        &setup,
        &[
            "table_file \"rel.csv\"",
            "resources folder",
            "absolute path",
        ],
    );
}

/// Outside the plastic memory's extent the substrate has no memory: it behaves
/// elastically there, and the first step that gets there warns, once.
#[test]
fn contact_outside_the_plastic_memory_warns_once() {
    let mut fmu = Fmu::new(&Setup::preset(2).with("plastic.x_max", 0.2));
    for x in [0.3, 0.3, 0.31] {
        fmu.pose(x, flat_z(1e-3), FRAC_PI_2, 0.0, 0.0, 0.0);
        let status = fmu.h.instance.do_step(fmu.h.instance.time(), 1e-3, false);
        assert!(status <= Status::Warning);
    }
    let problems = fmu.problems();
    assert_eq!(problems.len(), 1, "{problems:?}");
    assert!(
        problems[0].contains("outside the plastic memory [-0.1000 m, 0.2000 m)"),
        "{problems:?}"
    );
    // No dent was remembered there: unloading follows the loading curve.
    fmu.pose(0.3, flat_z(0.5e-3), FRAC_PI_2, 0.0, 0.0, 0.0);
    assert!((fmu.get(fmu.v.fz) - 3.0).abs() < 1e-12);
    assert_eq!(fmu.get(fmu.v.residual_depth), 0.0);
}
