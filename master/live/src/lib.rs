//! cosim-live: watch a run in the browser (docs/live-view.md).
//!
//! A live run adds [`Feed::observer`] to its session's observers (in a real-time
//! run they run on the writer thread, fed through its ring) and starts a
//! [`Server`] over [`Site::live`]; `cosim view` serves [`Site::replay`] of a
//! results file. The page (assets/, embedded at build time) only watches.

mod feed;
mod http;
pub mod picture;

pub use feed::{Feed, LiveObserver, Row, RunState};
pub use http::{MAX_CONNECTIONS, MAX_PAGES, Server, UPDATE_PERIOD};
pub use picture::{Instance, Picture};

use std::sync::Arc;

use cosim_core::observer::Column;
use serde_json::{Value, json};

/// The column after the recorded ones in a live frame: how late the newest step
/// started (s).
pub const LATENESS: &str = "live.lateness";
/// And the deadlines missed so far.
pub const MISSED: &str = "live.missed";

/// Where the page's rows come from.
#[derive(Debug)]
pub enum Source {
    /// A run going on.
    Live(Arc<Feed>),
    /// A finished run's rows.
    Replay(ReplayRows),
}

/// What the server serves: `/meta`, the picture, and the rows.
#[derive(Debug)]
pub struct Site {
    pub meta: Value,
    pub picture: Picture,
    pub source: Source,
}

/// The run's times and pacing, for `/meta`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Times {
    pub start: f64,
    pub stop: f64,
    pub step: f64,
    /// The slow-down of a paced run (`None`: not paced).
    pub slowdown: Option<f64>,
}

/// How often the page redraws: 25 times a second, 5 for a paced run on a machine
/// of 2 CPUs or fewer, where a browser on the same machine takes the CPU time the
/// run's loop and the robot need (docs/benchmarks.md, "The live view").
fn draw_hz(paced: bool) -> u32 {
    let cpus = std::thread::available_parallelism().map_or(1, |n| n.get());
    if paced && cpus <= 2 { 5 } else { 25 }
}

fn meta(
    mode: &str,
    title: &str,
    columns: &[Column],
    defaults: &[String],
    times: Times,
    picture: &Picture,
) -> Value {
    json!({
        "mode": mode,
        "title": title,
        "columns": columns.iter().map(|c| json!({"name": c.name, "unit": c.unit})).collect::<Vec<_>>(),
        "defaults": defaults,
        "start": times.start,
        "stop": times.stop,
        "step": times.step,
        "paced": times.slowdown.is_some(),
        "slowdown": times.slowdown,
        "update_hz": (1.0 / UPDATE_PERIOD.as_secs_f64()).round(),
        "draw_hz": draw_hz(times.slowdown.is_some()),
        "views": picture.views_json(),
    })
}

impl Site {
    /// A run going on: `columns` are its recorded columns (the feed's rows).
    pub fn live(
        title: &str,
        columns: &[Column],
        instances: &[Instance],
        times: Times,
        feed: Arc<Feed>,
    ) -> Site {
        let names: Vec<String> = columns.iter().map(|c| c.name.clone()).collect();
        let picture = Picture::new(instances, &names);
        let mut defaults = picture::defaults(instances, &names);
        // The loop's own, after the recorded ones in every frame.
        let mut shown = columns.to_vec();
        shown.push(Column::new(LATENESS, Some("s".into())));
        shown.push(Column::new(MISSED, None));
        if picture.has_link() {
            defaults.push(LATENESS.into());
        }
        Site {
            meta: meta("live", title, &shown, &defaults, times, &picture),
            picture,
            source: Source::Live(feed),
        }
    }

    /// A finished run: its results file read back (`time` first), and the
    /// experiment's instances if known (else no picture).
    pub fn replay(
        title: &str,
        results: cosim_core::observer::Results,
        instances: &[Instance],
    ) -> Result<Site, String> {
        let mut columns = results.columns;
        if columns.first().map(|c| c.name.as_str()) != Some("time") {
            return Err("the first column is not `time`: not a cosim results file".into());
        }
        columns.remove(0);
        let names: Vec<String> = columns.iter().map(|c| c.name.clone()).collect();
        let picture = Picture::new(instances, &names);
        let defaults = picture::defaults(instances, &names);
        let (t, rows): (Vec<f64>, Vec<Vec<f64>>) = results
            .rows
            .into_iter()
            .filter(|r| !r.is_empty())
            .map(|mut r| {
                let t = r.remove(0);
                (t, r)
            })
            .unzip();
        let (start, stop) = (
            t.first().copied().unwrap_or(0.0),
            t.last().copied().unwrap_or(0.0),
        );
        let step = if t.len() > 1 { t[1] - t[0] } else { 0.0 };
        let times = Times {
            start,
            stop,
            step,
            slowdown: None,
        };
        Ok(Site {
            meta: meta("replay", title, &columns, &defaults, times, &picture),
            picture,
            source: Source::Replay(ReplayRows { t, rows }),
        })
    }
}

/// A finished run's rows.
#[derive(Debug)]
pub struct ReplayRows {
    pub t: Vec<f64>,
    pub rows: Vec<Vec<f64>>,
}

/// Rows a replay hands the page at most (evenly chosen, the last always in).
pub const REPLAY_ROWS: usize = 5000;

impl ReplayRows {
    /// The indices of the rows served.
    pub fn chosen(&self) -> Vec<usize> {
        let n = self.t.len();
        if n <= REPLAY_ROWS {
            return (0..n).collect();
        }
        let every = n.div_ceil(REPLAY_ROWS - 1);
        let mut out: Vec<usize> = (0..n).step_by(every).collect();
        if out.last() != Some(&(n - 1)) {
            out.push(n - 1);
        }
        out
    }

    /// `/data`: `{"t": [...], "v": [[...]], "pic": [[...]]}`.
    fn data_json(&self, picture: &Picture) -> String {
        let chosen = self.chosen();
        let t: Vec<Value> = chosen.iter().map(|&i| http::finite(self.t[i])).collect();
        let v: Vec<Value> = chosen
            .iter()
            .map(|&i| Value::Array(self.rows[i].iter().map(|&x| http::finite(x)).collect()))
            .collect();
        let pic: Vec<Value> = chosen
            .iter()
            .map(|&i| picture.draw(&self.rows[i]))
            .collect();
        json!({"t": t, "v": v, "pic": pic}).to_string()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_long_replay_is_thinned_evenly_and_keeps_its_last_row() {
        let n = 12_345;
        let r = ReplayRows {
            t: (0..n).map(|i| i as f64).collect(),
            rows: vec![Vec::new(); n],
        };
        let c = r.chosen();
        assert!(c.len() <= REPLAY_ROWS, "{}", c.len());
        assert_eq!((c[0], *c.last().unwrap()), (0, n - 1));
        let gaps: Vec<usize> = c.windows(2).map(|w| w[1] - w[0]).collect();
        assert!(gaps[..gaps.len() - 1].iter().all(|&g| g == gaps[0]));
    }
}
