//! Compiles the C half of the master's logger callback (`csrc/logger.c`).
//!
//! The FMI 2.0 logger is a C-variadic function, which stable Rust cannot define;
//! the shim formats the message with `vsnprintf` and hands the finished string to
//! `cosim_fmi2_log_sink` in `src/fmu/logging.rs`.

fn main() {
    println!("cargo:rerun-if-changed=build.rs");
    println!("cargo:rerun-if-changed=csrc/logger.c");
    cc::Build::new()
        .file("csrc/logger.c")
        .warnings(true)
        .extra_warnings(true)
        .compile("cosim_fmi2_logger");
}
