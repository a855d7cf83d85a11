//! `cosim`: run, sweep, validate and inspect FMI 2.0 co-simulations.

fn main() -> std::process::ExitCode {
    cosim::cli::main()
}
