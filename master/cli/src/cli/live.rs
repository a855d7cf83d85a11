//! `cosim run --live`: the live view's server beside the run (cosim-live).

use std::time::Duration;

use cosim_core::experiment::Experiment;
use cosim_core::{Error, Session, Setup};
use cosim_live::{Feed, Instance, RunState, Server, Site, Times};

/// A `--live` address: `HOST:PORT` (port 0 for a free one).
pub fn check_address(addr: &str) -> Result<(), Error> {
    use std::net::ToSocketAddrs;
    match addr.to_socket_addrs().map(|mut a| a.next()) {
        Ok(Some(_)) => Ok(()),
        _ => Err(Error::Setup(format!(
            "--live {addr}: not an address to listen on; give HOST:PORT (e.g. 127.0.0.1:8090, or port 0 for a free one), or put --live after the experiment file"
        ))),
    }
}

/// Adds to an explicit `[record]` list the variables the picture draws from that
/// exist and are not recorded; the names added, if any.
pub fn record_for_picture(exp: &mut Experiment, setup: &Setup) -> Option<Vec<String>> {
    let instances = Instance::of_setup(setup);
    let recorded: Vec<&str> = setup
        .resolved()
        .recorded
        .iter()
        .map(|r| r.name.as_str())
        .collect();
    let more: Vec<String> = cosim_live::picture::wanted(&instances)
        .into_iter()
        .filter(|n| !recorded.contains(&n.as_str()) && setup.variable(n).is_ok())
        .collect();
    let variables = exp.record.as_mut()?.variables.as_mut()?;
    if more.is_empty() {
        return None;
    }
    variables.extend(more.iter().cloned());
    Some(more)
}

/// The server of a run's live view, and the feed the run hands its rows.
pub struct LiveRun {
    feed: std::sync::Arc<Feed>,
    server: Server,
}

impl LiveRun {
    /// Starts the server on `addr` and adds the feed to the session's observers.
    pub fn start(addr: &str, setup: &Setup, session: &mut Session) -> Result<LiveRun, Error> {
        let resolved = setup.resolved();
        let instances = Instance::of_setup(setup);
        let feed = Feed::new();
        session.observe(Box::new(feed.observer()));
        feed.attach(session.liveness());
        let title = resolved.name.clone().unwrap_or_else(|| {
            resolved
                .file
                .file_stem()
                .map_or_else(|| "run".into(), |s| s.to_string_lossy().into_owned())
        });
        let times = Times {
            start: resolved.start,
            stop: resolved.stop,
            step: resolved.step,
            slowdown: resolved.realtime.as_ref().map(|r| r.slowdown),
        };
        let site = Site::live(&title, session.columns(), &instances, times, feed.clone());
        for m in &site.picture.missing {
            eprintln!("live view: no picture of {m}");
        }
        let server = Server::start(addr, site).map_err(|e| Error::Setup(format!("--live: {e}")))?;
        // Printed even with -q: the one way to find the page.
        eprintln!("live view: {}", server.url());
        Ok(LiveRun { feed, server })
    }

    /// With `wait` (`--live-wait`), holds until a page has connected, at most that
    /// long or until `stop` (a signal); then the page sees the run start.
    pub fn wait(&self, wait: Option<f64>, stop: &std::sync::atomic::AtomicBool, quiet: bool) {
        if let Some(seconds) = wait {
            if !quiet {
                eprintln!("live view: waiting up to {seconds} s for a page to connect");
            }
            let waited = Duration::try_from_secs_f64(seconds.max(0.0)).unwrap_or(Duration::MAX);
            let connected = self.feed.wait_for_page_unless(waited, stop);
            if !connected && !quiet && !stop.load(std::sync::atomic::Ordering::Relaxed) {
                eprintln!("live view: no page connected; starting the run");
            }
        }
        self.feed.set_state(RunState::Running, "");
    }

    /// The run is over: the pages get its last row and state, then the server
    /// stops (a page keeps what it shows).
    pub fn end(self, error: Option<&Error>) {
        match error {
            None => self.feed.set_state(RunState::Finished, ""),
            Some(e) => self.feed.set_state(RunState::Failed, e.to_string()),
        }
        self.feed.wait_for_pages_to_leave(Duration::from_secs(2));
        self.server.stop();
    }
}
