//! `cosim ssp export EXPERIMENT -o SYSTEM.ssp` (an experiment as a
//! self-contained SSP) and `cosim ssp check FILE` (an .ssp, .ssd, .ssv or .ssm
//! against the SSP 1.0 schema rules, and an SSP read as the master would run it).
//! `cosim run SYSTEM.ssp` runs one.

use std::path::{Path, PathBuf};

use super::{EXIT_INVALID_INPUT, EXIT_OK};

#[derive(clap::Args, Debug, Clone)]
pub struct Args {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(clap::Subcommand, Debug, Clone)]
pub enum Command {
    /// Write an experiment (with --set overrides) as a self-contained .ssp: every
    /// FMU, SystemStructure.ssd, one .ssv per instance; signal sources become
    /// instances of the signals FMU.
    Export(ExportArgs),
    /// Check an .ssp, .ssd, .ssv or .ssm: the SSP 1.0 schema rules (errors with
    /// line:col), and for a system, everything `cosim run` would refuse.
    Check(CheckArgs),
}

#[derive(clap::Args, Debug, Clone)]
pub struct ExportArgs {
    /// The experiment file.
    pub experiment: PathBuf,
    /// The SSP to write.
    #[arg(short, long, value_name = "FILE")]
    pub output: PathBuf,
    /// Change a value before exporting (as `cosim run --set`).
    #[arg(long = "set", value_name = "NAME=VALUE")]
    pub set: Vec<String>,
    /// The signals FMU (default: $BIOCOSIM_SIGNALS_FMU, else fmus/signals.fmu
    /// beside the cosim program's folder: target/fmus/signals.fmu in a build).
    #[arg(long, value_name = "FILE")]
    pub signals_fmu: Option<PathBuf>,
    #[arg(skip)]
    pub quiet: bool,
}

#[derive(clap::Args, Debug, Clone)]
pub struct CheckArgs {
    /// The file to check.
    pub file: PathBuf,
    #[arg(skip)]
    pub quiet: bool,
}

pub fn run(args: &Args, cache: &Path) -> u8 {
    match &args.command {
        Command::Export(a) => export(a, cache),
        Command::Check(a) => check(a, cache),
    }
}

/// Where the signals FMU is when not named.
fn default_signals_fmu() -> Option<PathBuf> {
    if let Some(p) = std::env::var_os("BIOCOSIM_SIGNALS_FMU") {
        return Some(PathBuf::from(p));
    }
    let exe = std::env::current_exe().ok()?;
    let dir = exe.parent()?;
    [
        dir.join("../fmus/signals.fmu"),
        dir.join("fmus/signals.fmu"),
        dir.join("signals.fmu"),
    ]
    .into_iter()
    .find(|p| p.is_file())
}

fn export(a: &ExportArgs, cache: &Path) -> u8 {
    let result = (|| -> Result<cosim_ssp::Exported, String> {
        let mut exp = cosim_file::load_experiment(&a.experiment).map_err(|e| e.to_string())?;
        for s in &a.set {
            cosim_file::apply_set(&mut exp, s).map_err(|e| e.to_string())?;
        }
        let options = cosim_ssp::ExportOptions {
            signals_fmu: a.signals_fmu.clone().or_else(default_signals_fmu),
            cache_dir: cache.to_path_buf(),
        };
        cosim_ssp::export(&exp, &a.output, &options).map_err(|e| e.to_string())
    })();
    match result {
        Ok(done) => {
            if !a.quiet {
                eprintln!(
                    "cosim ssp export: {} components ({} signal sources as signals FMU instances), {} files",
                    done.components.len(),
                    done.signals,
                    done.entries.len()
                );
            }
            println!("{}", a.output.display());
            EXIT_OK
        }
        Err(e) => {
            eprintln!("cosim ssp export: {e}");
            EXIT_INVALID_INPUT
        }
    }
}

fn check(a: &CheckArgs, cache: &Path) -> u8 {
    let ext = a
        .file
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    let result = match ext.as_deref() {
        Some("ssv" | "ssm") => cosim_ssp::xml::read_file(&a.file)
            .and_then(|doc| cosim_ssp::schema::check(&doc))
            .map(|()| Vec::new()),
        _ => cosim_ssp::check(&a.file, cache).map(|i| i.warnings),
    };
    match result {
        Ok(warnings) => {
            for w in warnings {
                eprintln!("warning: {w}");
            }
            println!("{}: valid", a.file.display());
            EXIT_OK
        }
        Err(e) => {
            eprintln!("cosim ssp check: {e}");
            EXIT_INVALID_INPUT
        }
    }
}
