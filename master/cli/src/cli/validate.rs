//! `cosim validate FMU`: every check an import makes, each problem reported with
//! file, line and column.

use std::path::{Path, PathBuf};

use super::{EXIT_INVALID_INPUT, EXIT_OK};
use cosim_fmi::description;
use cosim_fmi::fmu::{self, Fmi2Binary, Fmi2Instance};

#[derive(clap::Args, Debug, Clone)]
pub struct Args {
    /// An .fmu file or an unpacked FMU directory.
    pub fmu: PathBuf,
}

pub fn run(args: &Args, cache: &Path) -> u8 {
    match check(&args.fmu, cache) {
        Ok(summary) => {
            println!("{summary}");
            EXIT_OK
        }
        Err(problems) => {
            for p in &problems {
                eprintln!("{p}");
            }
            eprintln!(
                "cosim validate: {} problem(s) in {}",
                problems.len(),
                args.fmu.display()
            );
            EXIT_INVALID_INPUT
        }
    }
}

/// Runs the checks; `Ok` holds a one-line summary, `Err` every problem found.
pub fn check(path: &Path, cache: &Path) -> Result<String, Vec<String>> {
    let dir = fmu::unpack(path, cache).map_err(|e| vec![e.to_string()])?;
    let md = description::parse_file(&dir.join("modelDescription.xml"))
        .map_err(|e| vec![e.to_string()])?;
    let problems: Vec<String> = description::validate(&md)
        .iter()
        .map(|p| p.to_string())
        .collect();
    if !problems.is_empty() {
        return Err(problems);
    }
    let id = md.model_identifier().unwrap_or_default().to_owned();
    let binary_path = fmu::binary_path(&dir, &id).map_err(|e| vec![e.to_string()])?;
    let binary = Fmi2Binary::load(&binary_path).map_err(|e| vec![e.to_string()])?;
    // The URI of the resources directory, also when the FMU has none (FMUs that
    // take it as a string crash on NULL).
    let resources = dir.join("resources");
    Fmi2Instance::instantiate(
        binary,
        "cosim-validate",
        &md.guid,
        Some(&resources),
        false,
        cosim_core::tracing_sink(),
    )
    .map_err(|e| {
        vec![format!(
            "fmi2Instantiate with the modelDescription's GUID {} failed: {e}",
            md.guid
        )]
    })?;
    Ok(format!(
        "{}: ok ({} \"{}\", FMI {}, {} variables, GUID {})",
        path.display(),
        id,
        md.model_name,
        md.fmi_version,
        md.variables.len(),
        md.guid
    ))
}
