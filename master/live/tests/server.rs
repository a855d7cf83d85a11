//! The live view's server over plain TCP: what it answers, what it refuses, and
//! the event stream of a run (rows pushed through the run's observer).

use std::io::{BufRead, BufReader, Read, Write};
use std::net::TcpStream;
use std::time::Duration;

use cosim_core::observer::{Column, Observer, Results};
use cosim_live::{Feed, Instance, RunState, Server, Site, Times};

fn request(addr: std::net::SocketAddr, head: &str) -> (u16, String) {
    let mut s = TcpStream::connect(addr).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(10))).unwrap();
    s.write_all(head.as_bytes()).unwrap();
    let mut out = String::new();
    s.read_to_string(&mut out).unwrap();
    let status = out
        .split(' ')
        .nth(1)
        .and_then(|c| c.parse().ok())
        .unwrap_or(0);
    let body = out.split_once("\r\n\r\n").map_or("", |(_, b)| b).to_owned();
    (status, body)
}

fn get(addr: std::net::SocketAddr, path: &str) -> (u16, String) {
    request(
        addr,
        &format!(
            "GET {path} HTTP/1.1\r\nHost: 127.0.0.1:{}\r\n\r\n",
            addr.port()
        ),
    )
}

fn replay_site() -> Site {
    let results = Results {
        columns: vec![
            Column::new("time", None),
            Column::new("leg.tibialis_anterior.force", Some("N".into())),
        ],
        rows: vec![vec![0.0, 1.0], vec![0.5, 2.5], vec![1.0, f64::NAN]],
    };
    let leg = Instance {
        name: "leg".into(),
        model: "musculotendon".into(),
        constants: [("tibialis_anterior.max_isometric_force".to_string(), 10.0)].into(),
    };
    Site::replay("test", results, &[leg]).unwrap()
}

#[test]
fn a_replay_serves_the_page_its_meta_and_its_rows() {
    let server = Server::start("127.0.0.1:0", replay_site()).unwrap();
    let addr = server.addr();
    assert_eq!(server.url(), format!("http://127.0.0.1:{}/", addr.port()));
    let (code, html) = get(addr, "/");
    assert_eq!(code, 200);
    assert!(html.contains("<html") || html.contains("<!DOCTYPE") || html.contains("<!doctype"));
    assert_eq!(get(addr, "/app.js").0, 200);
    assert_eq!(get(addr, "/style.css").0, 200);
    let (code, meta) = get(addr, "/meta");
    assert_eq!(code, 200);
    let meta: serde_json::Value = serde_json::from_str(&meta).unwrap();
    assert_eq!(meta["mode"], "replay");
    assert_eq!(meta["columns"][0]["name"], "leg.tibialis_anterior.force");
    assert_eq!(meta["columns"][0]["unit"], "N");
    assert_eq!(meta["views"][0]["name"], "muscles");
    let (code, data) = get(addr, "/data");
    assert_eq!(code, 200);
    let data: serde_json::Value = serde_json::from_str(&data).unwrap();
    assert_eq!(data["t"], serde_json::json!([0.0, 0.5, 1.0]));
    assert_eq!(data["v"][1][0], 2.5);
    assert!(data["v"][2][0].is_null(), "NaN travels as null");
    // The bar's level is the force over the muscle's maximum.
    assert_eq!(data["pic"][1][0][0]["type"], "bar");
    assert_eq!(data["pic"][1][0][0]["level"], 0.25);
    assert_eq!(get(addr, "/events").0, 404, "a replay has no stream");
    assert_eq!(get(addr, "/nothing").0, 404);
    server.stop();
}

#[test]
fn the_page_only_watches_and_loopback_answers_only_to_loopback_names() {
    let server = Server::start("127.0.0.1:0", replay_site()).unwrap();
    let addr = server.addr();
    let port = addr.port();
    for method in ["POST", "PUT", "DELETE", "PATCH", "OPTIONS"] {
        let (code, _) = request(
            addr,
            &format!(
                "{method} /meta HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nContent-Length: 1\r\n\r\nx"
            ),
        );
        assert_eq!(code, 405, "{method}");
    }
    let (code, body) = request(
        addr,
        &format!("GET /meta HTTP/1.1\r\nHost: evil.example:{port}\r\n\r\n"),
    );
    assert_eq!(code, 403, "{body}");
    assert!(
        body.contains("answers only to a loopback host name (127.0.0.1, localhost, [::1]) or the address it is bound to"),
        "{body}"
    );
    let (code, _) = request(addr, "GET /meta HTTP/1.1\r\n\r\n");
    assert_eq!(code, 403, "no Host");
    let (code, _) = request(
        addr,
        &format!("GET /meta HTTP/1.1\r\nHost: localhost:{port}\r\n\r\n"),
    );
    assert_eq!(code, 200);
    let (code, _) = request(addr, "NOT HTTP AT ALL\r\n\r\n");
    assert_eq!(code, 400);
}

#[test]
fn any_address_but_loopback_needs_the_random_token() {
    let a = Server::start("0.0.0.0:0", replay_site()).unwrap();
    let b = Server::start("0.0.0.0:0", replay_site()).unwrap();
    let url = a.url();
    let token = url
        .split_once("?token=")
        .expect("a token in the URL")
        .1
        .to_owned();
    assert_eq!(token.len(), 32);
    assert!(token.chars().all(|c| c.is_ascii_hexdigit()));
    assert_ne!(
        Some(token.as_str()),
        b.url().split_once("?token=").map(|t| t.1),
        "tokens are random"
    );
    let local = std::net::SocketAddr::from(([127, 0, 0, 1], a.addr().port()));
    let head = |path: &str| {
        request(
            local,
            &format!(
                "GET {path} HTTP/1.1\r\nHost: lab-pc.local:{}\r\n\r\n",
                local.port()
            ),
        )
        .0
    };
    assert_eq!(head("/"), 200, "the page itself holds no data");
    assert_eq!(head("/app.js"), 200);
    assert_eq!(head("/meta"), 403);
    let (_, body) = request(
        local,
        &format!("GET /meta HTTP/1.1\r\nHost: x:{}\r\n\r\n", local.port()),
    );
    assert!(
        body.contains("a token is needed: open the address cosim printed (with ?token=...)"),
        "{body}"
    );
    assert_eq!(head("/data?token=00"), 403);
    assert_eq!(head(&format!("/data?token={token}")), 200);
    assert_eq!(head(&format!("/meta?x=1&token={token}")), 200);
}

/// Reads server-sent events into `tx` as (event, data) pairs until the stream
/// ends.
fn events(stream: TcpStream, tx: std::sync::mpsc::Sender<(String, serde_json::Value)>) {
    let mut r = BufReader::new(stream);
    let mut line = String::new();
    // The response head.
    loop {
        line.clear();
        r.read_line(&mut line).unwrap();
        if line == "\r\n" {
            break;
        }
    }
    let mut name = String::new();
    loop {
        line.clear();
        if r.read_line(&mut line).unwrap_or(0) == 0 {
            return;
        }
        let l = line.trim_end();
        if let Some(n) = l.strip_prefix("event: ") {
            name = n.to_owned();
        } else if let Some(d) = l.strip_prefix("data: ") {
            let v: serde_json::Value = serde_json::from_str(d).unwrap();
            if tx.send((name.clone(), v)).is_err() {
                return;
            }
        }
    }
}

/// Events from `rx` until one that `done` accepts (which is returned last).
fn until(
    rx: &std::sync::mpsc::Receiver<(String, serde_json::Value)>,
    done: impl Fn(&str, &serde_json::Value) -> bool,
) -> Vec<(String, serde_json::Value)> {
    let mut out = Vec::new();
    loop {
        let e = rx
            .recv_timeout(Duration::from_secs(60))
            .expect("the stream went quiet");
        let stop = done(&e.0, &e.1);
        out.push(e);
        if stop {
            return out;
        }
    }
}

#[test]
fn a_live_stream_sends_the_newest_row_and_ends_with_the_runs_state() {
    let feed = Feed::new();
    let mut observer = feed.observer();
    let columns = [
        Column::new("robot.ee.x", Some("m".into())),
        Column::new("robot.ee.z", Some("m".into())),
        Column::new("robot.ee.pitch", Some("rad".into())),
        Column::new("robot.link.connected", None),
        Column::new("robot.link.success_rate", None),
    ];
    observer.start(&columns).unwrap();
    let robot = Instance {
        name: "robot".into(),
        model: "robot_adapter".into(),
        constants: Default::default(),
    };
    let times = Times {
        start: 0.0,
        stop: 1.0,
        step: 0.001,
        slowdown: Some(1.0),
    };
    let site = Site::live("t", &columns, &[robot], times, feed.clone());
    let server = Server::start("127.0.0.1:0", site).unwrap();
    let addr = server.addr();
    let mut s = TcpStream::connect(addr).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(60))).unwrap();
    write!(
        s,
        "GET /events HTTP/1.1\r\nHost: 127.0.0.1:{}\r\n\r\n",
        addr.port()
    )
    .unwrap();
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || events(s, tx));
    assert!(
        feed.wait_for_page(Duration::from_secs(60)),
        "the page is counted"
    );
    until(&rx, |n, v| n == "state" && v["state"] == "waiting");
    feed.set_state(RunState::Running, "");
    observer
        .observe(0.25, &[0.01, 0.02, 0.0, 1.0, 1.0])
        .unwrap();
    // Each row is sent once it is the newest: wait for it before the next.
    let first = until(&rx, |n, v| n == "frame" && v["t"] == 0.25);
    let frame = &first.last().unwrap().1;
    // The recorded values, then the loop's lateness and missed deadlines (none
    // here: no run attached).
    assert_eq!(
        frame["v"],
        serde_json::json!([0.01, 0.02, 0.0, 1.0, 1.0, 0.0, 0])
    );
    assert_eq!(frame["link"]["verdict"], "ok");
    observer
        .observe(0.5, &[0.03, 0.0, 0.1, 0.0, f64::NAN])
        .unwrap();
    let second = until(&rx, |n, v| n == "frame" && v["t"] == 0.5);
    let frame = &second.last().unwrap().1;
    assert_eq!(
        frame["v"],
        serde_json::json!([0.03, 0.0, 0.1, 0.0, null, 0.0, 0]),
        "not finite: null"
    );
    assert_eq!(frame["link"]["verdict"], "lost", "not connected");
    assert!(
        second.iter().all(|(n, v)| n != "frame" || v["t"] == 0.5),
        "no row twice: {second:?}"
    );
    // The foot's pose as the robot reports it: its tip at the reported point.
    let foot = frame["pic"][0]
        .as_array()
        .unwrap()
        .iter()
        .find(|i| i["role"] == "foot")
        .unwrap();
    let pts: Vec<f64> = serde_json::from_value(foot["pts"].clone()).unwrap();
    assert_eq!(&pts[2..], &[0.03, 0.0]);
    feed.set_state(RunState::Finished, "");
    let end = until(&rx, |n, v| n == "state" && v["state"] == "finished");
    assert!(end.iter().all(|(n, _)| n == "state"), "{end:?}");
    // The states in order (a state and a row of one tick go row first).
    let states: Vec<&str> = first
        .iter()
        .chain(&second)
        .chain(&end)
        .filter(|(n, _)| n == "state")
        .map(|(_, v)| v["state"].as_str().unwrap())
        .collect();
    assert_eq!(states, ["running", "finished"], "after the waiting one");
    feed.wait_for_pages_to_leave(Duration::from_secs(60));
    assert_eq!(feed.pages(), 0, "the page's thread ended with the run");
}

#[test]
fn more_pages_than_the_limit_are_refused() {
    let feed = Feed::new();
    let times = Times {
        start: 0.0,
        stop: 1.0,
        step: 0.1,
        slowdown: None,
    };
    let site = Site::live("t", &[], &[], times, feed.clone());
    let server = Server::start("127.0.0.1:0", site).unwrap();
    let addr = server.addr();
    let mut open = Vec::new();
    for _ in 0..cosim_live::MAX_PAGES {
        let mut s = TcpStream::connect(addr).unwrap();
        write!(
            s,
            "GET /events HTTP/1.1\r\nHost: 127.0.0.1:{}\r\n\r\n",
            addr.port()
        )
        .unwrap();
        let mut r = BufReader::new(s.try_clone().unwrap());
        let mut status = String::new();
        r.read_line(&mut status).unwrap();
        assert!(status.starts_with("HTTP/1.1 200"), "{status}");
        open.push(s);
    }
    assert_eq!(get(addr, "/events").0, 503);
    feed.set_state(RunState::Finished, "");
    feed.wait_for_pages_to_leave(Duration::from_secs(10));
    assert_eq!(feed.pages(), 0);
}

#[test]
fn a_client_that_sends_nothing_is_cut_off_and_connections_are_capped() {
    let server = Server::start("127.0.0.1:0", replay_site()).unwrap();
    let addr = server.addr();
    // Connections that never send their request head fill every slot...
    let idle: Vec<TcpStream> = (0..cosim_live::MAX_CONNECTIONS)
        .map(|_| TcpStream::connect(addr).unwrap())
        .collect();
    std::thread::sleep(Duration::from_millis(200));
    // ...so one more is closed at once, unanswered.
    let mut extra = TcpStream::connect(addr).unwrap();
    extra
        .set_read_timeout(Some(Duration::from_secs(30)))
        .unwrap();
    let mut got = Vec::new();
    let _ = extra.read_to_end(&mut got);
    assert!(got.is_empty(), "{}", String::from_utf8_lossy(&got));
    // The idle ones are answered 408 once the head's time is up, and closed.
    for mut s in idle {
        s.set_read_timeout(Some(Duration::from_secs(30))).unwrap();
        let mut out = String::new();
        s.read_to_string(&mut out).unwrap();
        assert!(out.starts_with("HTTP/1.1 408"), "{out}");
    }
    // Then the slots are free again.
    std::thread::sleep(Duration::from_millis(200));
    assert_eq!(get(addr, "/meta").0, 200);
}
