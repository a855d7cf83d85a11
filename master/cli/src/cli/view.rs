//! `cosim view RESULTS.csv`: a finished run in the live view's page (scrub, play).

use std::path::{Path, PathBuf};

use cosim_core::observer::Results;
use cosim_core::{SessionOptions, Setup};
use cosim_live::{Instance, Server, Site};

use super::{EXIT_INVALID_INPUT, EXIT_OK, EXIT_RUN_FAILED};

#[derive(clap::Args, Debug, Clone)]
pub struct Args {
    /// A results file `cosim run` wrote.
    pub results: PathBuf,
    /// Where to serve the page: ADDR:PORT (default 127.0.0.1 and a free port). Any
    /// address but loopback needs the random token printed in the URL.
    #[arg(long, value_name = "ADDR:PORT", default_value = "127.0.0.1:0")]
    pub addr: String,
    /// The experiment the results came from, for the picture (default: the one
    /// named in the results' X.provenance.json, with its --set overrides).
    #[arg(long, value_name = "FILE")]
    pub experiment: Option<PathBuf>,
    /// Serve for this many seconds, then exit (default: until Ctrl-C).
    #[arg(long, value_name = "SECONDS")]
    pub serve_for: Option<f64>,
    #[arg(skip)]
    pub quiet: bool,
}

/// The experiment (file and overrides) of a results file, from its provenance.
fn from_provenance(results: &Path) -> Option<(PathBuf, Vec<String>)> {
    let p = super::run::provenance_path(results);
    let json: serde_json::Value = serde_json::from_slice(&std::fs::read(p).ok()?).ok()?;
    let file = json["experiment"]["file"].as_str()?;
    let overrides = json["overrides"]
        .as_array()
        .map(|a| {
            a.iter()
                .filter_map(|v| v.as_str().map(str::to_owned))
                .collect()
        })
        .unwrap_or_default();
    Some((PathBuf::from(file), overrides))
}

/// The instances of the experiment, for the picture; none (and why) if it
/// cannot be set up.
fn instances(file: &Path, overrides: &[String], cache: &Path) -> Result<Vec<Instance>, String> {
    let mut exp = cosim_file::load_experiment(file).map_err(|e| e.to_string())?;
    for o in overrides {
        cosim_file::apply_set(&mut exp, o).map_err(|e| e.to_string())?;
    }
    let options = SessionOptions {
        cache_dir: cache.to_owned(),
        companions: false,
        ..SessionOptions::default()
    };
    let setup = Setup::new(&exp, &options).map_err(|e| e.to_string())?;
    Ok(Instance::of_setup(&setup))
}

pub fn run(args: &Args, cache: &Path) -> u8 {
    let results = match Results::read(&args.results) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("cosim view: {e}");
            return EXIT_INVALID_INPUT;
        }
    };
    let experiment = match &args.experiment {
        Some(f) => Some((f.clone(), Vec::new())),
        None => from_provenance(&args.results),
    };
    let instances = match &experiment {
        Some((file, overrides)) => match instances(file, overrides, cache) {
            Ok(i) => i,
            Err(e) => {
                eprintln!(
                    "cosim view: no picture: the experiment {} cannot be set up: {e}",
                    file.display()
                );
                Vec::new()
            }
        },
        None => {
            if !args.quiet {
                eprintln!(
                    "cosim view: no picture: no experiment named (no {} beside the results; give --experiment FILE)",
                    super::run::provenance_path(&args.results).display()
                );
            }
            Vec::new()
        }
    };
    let title = args
        .results
        .file_stem()
        .map_or_else(|| "results".into(), |s| s.to_string_lossy().into_owned());
    let site = match Site::replay(&title, results, &instances) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("cosim view: {}: {e}", args.results.display());
            return EXIT_INVALID_INPUT;
        }
    };
    for m in &site.picture.missing {
        eprintln!("cosim view: no picture of {m}");
    }
    let server = match Server::start(&args.addr, site) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("cosim view: {e}");
            return EXIT_RUN_FAILED;
        }
    };
    eprintln!("live view: {}", server.url());
    match args.serve_for {
        Some(s) => std::thread::sleep(
            std::time::Duration::try_from_secs_f64(s.max(0.0)).unwrap_or(std::time::Duration::MAX),
        ),
        None => loop {
            std::thread::park();
        },
    }
    server.stop();
    EXIT_OK
}
