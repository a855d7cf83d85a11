//! Companion processes an experiment asks for (`[[companions]]`): programs the run
//! needs beside its FMUs, such as the robot emulator a hardware-adapter experiment
//! talks to on loopback. `cosim run` starts each before loading the FMUs, waits for
//! the line on its standard error that says it is ready, and after the run waits for
//! it to end (it should, once the adapter has said bye) or stops it.

use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::sync::mpsc;
use std::time::Duration;

use crate::experiment::CompanionSpec;

/// A started companion.
#[derive(Debug)]
pub struct Companion {
    name: String,
    child: Child,
    /// Its standard error after the ready line, for messages.
    log: mpsc::Receiver<String>,
}

impl Companion {
    /// Starts `spec` (a relative program path is taken relative to `dir`, the
    /// experiment file's folder) and waits for its ready line.
    pub fn start(spec: &CompanionSpec, dir: &Path) -> Result<Companion, String> {
        let Some(program) = spec.command.first() else {
            return Err(
                "[[companions]] command is empty: give the program and its arguments".into(),
            );
        };
        let path = if program.contains('/') {
            dir.join(program)
        } else {
            program.into()
        };
        let name = path.display().to_string();
        let mut child = Command::new(&path)
            .args(&spec.command[1..])
            .current_dir(dir)
            .stdin(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .map_err(|e| format!("[[companions]] cannot start {name}: {e} (build it first, e.g. `cargo build --release -p robot-emulator`)"))?;
        let stderr = child.stderr.take().expect("piped");
        let (tx, rx) = mpsc::channel();
        std::thread::spawn(move || {
            for line in BufReader::new(stderr).lines().map_while(Result::ok) {
                eprintln!("{line}");
                if tx.send(line).is_err() {
                    break;
                }
            }
        });
        let timeout = Duration::from_secs_f64(spec.timeout.max(0.0));
        if let Some(ready) = &spec.ready {
            let deadline = std::time::Instant::now() + timeout;
            loop {
                let left = deadline.saturating_duration_since(std::time::Instant::now());
                match rx.recv_timeout(left) {
                    Ok(line) if line.contains(ready.as_str()) => break,
                    Ok(_) => {}
                    Err(mpsc::RecvTimeoutError::Timeout) => {
                        let _ = child.kill();
                        return Err(format!(
                            "[[companions]] {name} did not print {ready:?} within {timeout:?}: is it the right program, and is its port free?"
                        ));
                    }
                    Err(mpsc::RecvTimeoutError::Disconnected) => {
                        let status = child.wait().map(|s| s.to_string()).unwrap_or_default();
                        return Err(format!(
                            "[[companions]] {name} ended ({status}) before printing {ready:?}"
                        ));
                    }
                }
            }
        }
        Ok(Companion {
            name,
            child,
            log: rx,
        })
    }

    /// After the run: waits up to `grace` for it to end, else stops it. Returns an
    /// error if it ended with a failure.
    pub fn finish(mut self, grace: Duration) -> Result<(), String> {
        let deadline = std::time::Instant::now() + grace;
        loop {
            match self.child.try_wait() {
                Ok(Some(status)) if status.success() => return Ok(()),
                Ok(Some(status)) => {
                    let last: Vec<String> = self.log.try_iter().collect();
                    return Err(format!(
                        "[[companions]] {} ended with {status}{}",
                        self.name,
                        last.last().map(|l| format!(": {l}")).unwrap_or_default()
                    ));
                }
                Ok(None) if std::time::Instant::now() < deadline => {
                    std::thread::sleep(Duration::from_millis(10))
                }
                _ => {
                    let _ = self.child.kill();
                    let _ = self.child.wait();
                    return Ok(());
                }
            }
        }
    }
}

impl Drop for Companion {
    fn drop(&mut self) {
        // Never leave one running behind a failed run.
        if let Ok(None) = self.child.try_wait() {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }
}
