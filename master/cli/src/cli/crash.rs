//! A crash inside an FMU, reported: when an FMU's code kills the process (a
//! segmentation fault, an abort, a bus error, an illegal instruction, a floating
//! point trap) or ends it (`exit()` in a call), `cosim run` says which instance and
//! which call, and exits with [`EXIT_FMU_CRASHED`], instead of dying silently with
//! the signal's status or the FMU's own code. The results file keeps the rows
//! flushed so far (whole lines).
//!
//! The handler may only do what is async-signal-safe: it reads the run's
//! [`Liveness`] (atomics) and the messages made before the run, writes them with
//! write(2) and ends the process with _exit(2). Hand-written over libc: the
//! signal-hook crate refuses these signals by design (a handler cannot recover
//! from them), and reporting before exiting is all this does.

use std::sync::{Arc, OnceLock};

use cosim_core::system::{Activity, Liveness};

use super::EXIT_FMU_CRASHED;

/// What the handlers read: the run's liveness and, per instance, the start of its
/// message.
struct Crash {
    live: Arc<Liveness>,
    instances: Vec<Vec<u8>>,
}

static CRASH: OnceLock<Crash> = OnceLock::new();

/// Set when cosim itself ends the process during a call (the step_timeout
/// watchdog): the exit is then not an FMU's.
static EXITING: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

/// Says that the coming exit is cosim's own, not an FMU's `exit()`.
pub fn exiting() {
    EXITING.store(true, std::sync::atomic::Ordering::SeqCst);
}

use cosim_core::isolation::CRASH_SIGNALS as SIGNALS;
pub use cosim_core::isolation::signal_name;

/// Reports crashes of the session's instances from now on (once per process).
pub fn report_crashes_of(session: &cosim_core::Session) {
    let instances = session
        .instance_names()
        .iter()
        .map(|n| format!("cosim run: instance '{n}'").into_bytes())
        .collect();
    if CRASH
        .set(Crash {
            live: session.liveness(),
            instances,
        })
        .is_err()
    {
        return;
    }
    for (signal, _) in SIGNALS {
        // SAFETY: `on_signal` has the signature sigaction's sa_sigaction takes
        // (SA_SIGINFO) and does only async-signal-safe work; the struct is zeroed
        // and then filled as sigaction(2) asks.
        unsafe {
            let mut action: libc::sigaction = std::mem::zeroed();
            action.sa_sigaction = on_signal as *const () as libc::sighandler_t;
            action.sa_flags = libc::SA_SIGINFO | libc::SA_RESETHAND;
            libc::sigemptyset(&mut action.sa_mask);
            libc::sigaction(signal, &action, std::ptr::null_mut());
        }
    }
    // SAFETY: `on_exit` is an `extern "C" fn()`, as atexit(3) takes.
    unsafe {
        libc::atexit(on_exit);
    }
}

/// The run's state at the crash, as bytes on stderr.
fn report(what: &str) {
    let Some(crash) = CRASH.get() else {
        return;
    };
    let mut buf = [0u8; 512];
    let mut n = 0;
    let mut put = |bytes: &[u8]| {
        let k = bytes.len().min(buf.len() - n);
        buf[n..n + k].copy_from_slice(&bytes[..k]);
        n += k;
    };
    match crash.live.now() {
        Activity::Stepping { slave, time } => {
            put(crash
                .instances
                .get(slave)
                .map_or(b"cosim run: an instance".as_slice(), Vec::as_slice));
            put(b" crashed in fmi2DoStep from t = ");
            put_time(&mut put, time);
            put(b" s: ");
        }
        Activity::SteppingAll { time } => {
            put(
                b"cosim run: an instance crashed while the instances stepped in parallel from t = ",
            );
            put_time(&mut put, time);
            put(b" s: ");
        }
        Activity::Initializing { slave } => {
            put(crash
                .instances
                .get(slave)
                .map_or(b"cosim run: an instance".as_slice(), Vec::as_slice));
            put(b" crashed in its initialization: ");
        }
        Activity::Between => {
            put(b"cosim run: the process crashed outside fmi2DoStep (in the initialization, a get/set call or the master) after ");
            put_integer(&mut put, crash.live.steps());
            put(b" steps: ");
        }
    }
    put(what.as_bytes());
    put(b"; the results flushed so far are kept\n");
    // SAFETY: write(2) on stderr from a buffer of `n` initialized bytes.
    unsafe {
        libc::write(2, buf.as_ptr().cast(), n);
    }
}

/// Writes `t` (s) with up to 9 decimals, without allocating.
fn put_time(put: &mut impl FnMut(&[u8]), t: f64) {
    if !t.is_finite() {
        put(b"?");
        return;
    }
    if t < 0.0 {
        put(b"-");
    }
    let ns = (t.abs() * 1e9).round() as u64;
    put_integer(put, ns / 1_000_000_000);
    let mut frac = ns % 1_000_000_000;
    if frac != 0 {
        let mut digits = [b'0'; 9];
        for d in digits.iter_mut().rev() {
            *d = b'0' + (frac % 10) as u8;
            frac /= 10;
        }
        let keep = 9 - digits.iter().rev().take_while(|&&d| d == b'0').count();
        put(b".");
        put(&digits[..keep]);
    }
}

fn put_integer(put: &mut impl FnMut(&[u8]), mut x: u64) {
    let mut digits = [0u8; 20];
    let mut k = digits.len();
    loop {
        k -= 1;
        digits[k] = b'0' + (x % 10) as u8;
        x /= 10;
        if x == 0 {
            break;
        }
    }
    put(&digits[k..]);
}

extern "C" fn on_signal(signal: libc::c_int, _: *mut libc::siginfo_t, _: *mut libc::c_void) {
    let what = SIGNALS
        .iter()
        .find(|(s, _)| *s == signal)
        .map_or("a fatal signal", |(_, w)| w);
    report(what);
    // SAFETY: _exit(2) is async-signal-safe and ends the process at once.
    unsafe { libc::_exit(i32::from(EXIT_FMU_CRASHED)) }
}

/// exit() called inside an FMU's call: said, with the crash's code. A normal end
/// of cosim (no call in progress) passes through.
extern "C" fn on_exit() {
    if let Some(crash) = CRASH.get()
        && !EXITING.load(std::sync::atomic::Ordering::SeqCst)
        && crash.live.now() != Activity::Between
    {
        report("the FMU called exit()");
        // SAFETY: _exit(2) ends the process without running further exit handlers.
        unsafe { libc::_exit(i32::from(EXIT_FMU_CRASHED)) }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn times_are_written_as_seconds_with_their_decimals() {
        let text = |t: f64| {
            let mut out = Vec::new();
            put_time(&mut |b: &[u8]| out.extend_from_slice(b), t);
            String::from_utf8(out).unwrap()
        };
        assert_eq!(text(0.0), "0");
        assert_eq!(text(0.005), "0.005");
        assert_eq!(text(12.25), "12.25");
        assert_eq!(text(1e-9), "0.000000001");
        assert_eq!(text(-0.5), "-0.5");
        assert_eq!(text(f64::NAN), "?");
    }

    #[test]
    fn signals_are_named() {
        assert_eq!(signal_name(libc::SIGSEGV), Some("SIGSEGV"));
        assert_eq!(signal_name(libc::SIGABRT), Some("SIGABRT"));
        assert_eq!(signal_name(libc::SIGKILL), Some("SIGKILL"));
        assert_eq!(signal_name(12345), None);
    }
}
