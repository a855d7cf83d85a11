//! `cosim`: run, sweep, validate and inspect FMI 2.0 co-simulations.

fn main() -> std::process::ExitCode {
    // A run of a sweep (or a Dask task): it ends with the process that started it.
    if let Ok(parent) = std::env::var(cosim_core::isolation::DIE_WITH_PARENT_ENV)
        && !cosim_core::isolation::die_with_parent(Some(&parent))
    {
        eprintln!("cosim: the process that started this one (pid {parent}) has ended; not running");
        return std::process::ExitCode::from(1);
    }
    // `cosim fmu-worker ...`: an isolated FMU instance's process, started by the
    // master (not a user command, so not among the subcommands).
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.first().map(String::as_str) == Some(cosim_core::isolation::WORKER_COMMAND) {
        let code = cosim_core::isolation::worker_main(&args[1..]);
        return std::process::ExitCode::from(code.clamp(0, 255) as u8);
    }
    cosim::cli::main()
}
