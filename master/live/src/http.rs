//! The page's HTTP server: GET only, one request per connection, Server-Sent
//! Events for the live stream.
//!
//! Written over std's TcpListener with `httparse` for the request head, by hand
//! for the rest: tiny_http buffers a streamed body (an event reaches the page only
//! when a buffer fills), and hyper or axum would bring an async runtime for a
//! server that answers a handful of GETs and streams to at most 16 pages. What is
//! left is a status line, a few headers and the event stream's framing.

use std::io::{Read, Write};
use std::net::{SocketAddr, TcpListener, TcpStream};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use serde_json::{Value, json};

use crate::feed::Row;
use crate::{Site, Source};

/// Pages served at once; more are answered 503.
pub const MAX_PAGES: usize = 16;

/// Connections open at once (pages included); more are closed at once, so a
/// client that opens many and sends slowly ties up at most this many threads.
pub const MAX_CONNECTIONS: usize = 32;

/// The whole request head must arrive within this.
const HEAD_TIMEOUT: Duration = Duration::from_secs(3);

/// How often a page's thread sends the newest row: 50 updates/s.
pub const UPDATE_PERIOD: Duration = Duration::from_millis(20);

const INDEX_HTML: &str = include_str!("../assets/index.html");
const APP_JS: &str = include_str!("../assets/app.js");
const STYLE_CSS: &str = include_str!("../assets/style.css");

/// The running server; [`Server::stop`] (or dropping it) ends it.
#[derive(Debug)]
pub struct Server {
    addr: SocketAddr,
    token: Option<String>,
    stop: Arc<AtomicBool>,
    accept: Option<std::thread::JoinHandle<()>>,
}

impl Server {
    /// Binds `addr` (`HOST:PORT`; port 0 picks a free one) and serves `site`.
    /// Any address but loopback gets a random token that every data request must
    /// carry.
    pub fn start(addr: &str, site: Site) -> std::io::Result<Server> {
        let listener = TcpListener::bind(addr)
            .map_err(|e| std::io::Error::new(e.kind(), format!("cannot listen on {addr}: {e}")))?;
        let local = listener.local_addr()?;
        let token = (!local.ip().is_loopback()).then(random_token).transpose()?;
        listener.set_nonblocking(true)?;
        let stop = Arc::new(AtomicBool::new(false));
        let shared = Arc::new(Shared {
            site,
            token: token.clone(),
            local,
            stop: stop.clone(),
            data: std::sync::OnceLock::new(),
            open: std::sync::atomic::AtomicUsize::new(0),
        });
        let accept = std::thread::Builder::new()
            .name("cosim-live".into())
            .spawn(move || accept_loop(listener, shared))?;
        Ok(Server {
            addr: local,
            token,
            stop,
            accept: Some(accept),
        })
    }

    pub fn addr(&self) -> SocketAddr {
        self.addr
    }

    /// The page's address, with the token if one is needed.
    pub fn url(&self) -> String {
        let host = match self.addr {
            SocketAddr::V6(a) => format!("[{}]", a.ip()),
            SocketAddr::V4(a) => a.ip().to_string(),
        };
        match &self.token {
            Some(t) => format!("http://{host}:{}/?token={t}", self.addr.port()),
            None => format!("http://{host}:{}/", self.addr.port()),
        }
    }

    /// Stops accepting; pages still streaming end at their next tick.
    pub fn stop(mut self) {
        self.shutdown();
    }

    fn shutdown(&mut self) {
        self.stop.store(true, Ordering::Release);
        if let Some(t) = self.accept.take() {
            let _ = t.join();
        }
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        self.shutdown();
    }
}

/// 128 bits from the system's random source, as hex.
fn random_token() -> std::io::Result<String> {
    let mut bytes = [0u8; 16];
    getrandom::fill(&mut bytes)
        .map_err(|e| std::io::Error::other(format!("no random token for the live view: {e}")))?;
    Ok(bytes.iter().map(|b| format!("{b:02x}")).collect())
}

struct Shared {
    site: Site,
    token: Option<String>,
    local: SocketAddr,
    stop: Arc<AtomicBool>,
    /// A replay's `/data`, made at the first request.
    data: std::sync::OnceLock<String>,
    /// Connections being served.
    open: std::sync::atomic::AtomicUsize,
}

fn accept_loop(listener: TcpListener, shared: Arc<Shared>) {
    while !shared.stop.load(Ordering::Acquire) {
        match listener.accept() {
            Ok((stream, _)) => {
                if shared.open.fetch_add(1, Ordering::AcqRel) >= MAX_CONNECTIONS {
                    shared.open.fetch_sub(1, Ordering::AcqRel);
                    drop(stream); // closed: too many at once
                    continue;
                }
                let worker = shared.clone();
                let spawned = std::thread::Builder::new()
                    .name("cosim-live-page".into())
                    .spawn(move || {
                        // Given back however the thread ends (a panic included).
                        let _slot = Slot(&worker.open);
                        let _ = handle(stream, &worker);
                    });
                if let Err(e) = spawned {
                    shared.open.fetch_sub(1, Ordering::AcqRel);
                    eprintln!("live view: cannot serve a request: {e}");
                }
            }
            Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => {
                std::thread::sleep(Duration::from_millis(10));
            }
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => {
                eprintln!("live view: accept failed: {e}");
                std::thread::sleep(Duration::from_millis(100));
            }
        }
    }
}

/// A connection's place in [`MAX_CONNECTIONS`], given back when dropped.
struct Slot<'a>(&'a std::sync::atomic::AtomicUsize);

impl Drop for Slot<'_> {
    fn drop(&mut self) {
        self.0.fetch_sub(1, Ordering::AcqRel);
    }
}

/// A page counted by the feed, let go when dropped.
struct Page<'a>(&'a crate::Feed);

impl Drop for Page<'_> {
    fn drop(&mut self) {
        self.0.page_left();
    }
}

/// The request's method, path, query and `Host`, or the status to refuse it with.
struct Request {
    method: String,
    path: String,
    query: String,
    host: Option<String>,
}

fn read_request(stream: &mut TcpStream) -> Result<Request, (u16, &'static str)> {
    let mut buf = Vec::with_capacity(1024);
    let mut chunk = [0u8; 1024];
    let deadline = Instant::now() + HEAD_TIMEOUT;
    loop {
        // One deadline for the whole head, not one per read.
        let left = deadline.saturating_duration_since(Instant::now());
        if left.is_zero() {
            return Err((408, "the request head did not arrive in time"));
        }
        stream
            .set_read_timeout(Some(left))
            .map_err(|_| (400, "no request"))?;
        let n = stream
            .read(&mut chunk)
            .map_err(|_| (408, "no request in time"))?;
        if n == 0 {
            return Err((400, "the request ended early"));
        }
        buf.extend_from_slice(&chunk[..n]);
        let mut headers = [httparse::EMPTY_HEADER; 48];
        let mut req = httparse::Request::new(&mut headers);
        match req.parse(&buf) {
            Ok(httparse::Status::Complete(_)) => {
                let target = req.path.unwrap_or("/");
                let (path, query) = target.split_once('?').unwrap_or((target, ""));
                let host = req
                    .headers
                    .iter()
                    .find(|h| h.name.eq_ignore_ascii_case("host"))
                    .and_then(|h| std::str::from_utf8(h.value).ok())
                    .map(str::to_owned);
                return Ok(Request {
                    method: req.method.unwrap_or("").to_owned(),
                    path: path.to_owned(),
                    query: query.to_owned(),
                    host,
                });
            }
            Ok(httparse::Status::Partial) if buf.len() < 16 * 1024 => continue,
            Ok(httparse::Status::Partial) => return Err((431, "request head too large")),
            Err(_) => return Err((400, "malformed request")),
        }
    }
}

fn respond(
    stream: &mut TcpStream,
    status: u16,
    content_type: &str,
    body: &[u8],
    head_only: bool,
    extra: &str,
) -> std::io::Result<()> {
    let reason = match status {
        200 => "OK",
        204 => "No Content",
        400 => "Bad Request",
        403 => "Forbidden",
        404 => "Not Found",
        405 => "Method Not Allowed",
        408 => "Request Timeout",
        431 => "Request Header Fields Too Large",
        503 => "Service Unavailable",
        _ => "Error",
    };
    let head = format!(
        "HTTP/1.1 {status} {reason}\r\nContent-Type: {content_type}\r\nContent-Length: {}\r\n{SECURITY}{extra}Connection: close\r\n\r\n",
        body.len()
    );
    stream.write_all(head.as_bytes())?;
    if !head_only {
        stream.write_all(body)?;
    }
    stream.flush()
}

/// Every answer: never cached, nothing but this server's own script and style,
/// never framed by another site.
const SECURITY: &str = "Cache-Control: no-store\r\nX-Content-Type-Options: nosniff\r\nX-Frame-Options: DENY\r\nReferrer-Policy: no-referrer\r\nContent-Security-Policy: default-src 'none'; script-src 'self'; style-src 'self'; connect-src 'self'; img-src 'self' data:\r\n";

fn text(stream: &mut TcpStream, status: u16, message: &str) -> std::io::Result<()> {
    respond(
        stream,
        status,
        "text/plain; charset=utf-8",
        format!("{message}\n").as_bytes(),
        false,
        "",
    )
}

fn query_param<'a>(query: &'a str, key: &str) -> Option<&'a str> {
    query
        .split('&')
        .filter_map(|kv| kv.split_once('='))
        .find(|(k, _)| *k == key)
        .map(|(_, v)| v)
}

/// Without a token (loopback), a page must name this server by a loopback host
/// (or the address it is bound to): a site that rebinds its own name to 127.0.0.1
/// gets no answer.
fn loopback_host(host: Option<&str>, local: SocketAddr) -> bool {
    let Some(host) = host else { return false };
    let bound = match local {
        SocketAddr::V6(a) => format!("[{}]", a.ip()),
        SocketAddr::V4(a) => a.ip().to_string(),
    };
    let port = local.port();
    ["127.0.0.1", "localhost", "[::1]", bound.as_str()]
        .iter()
        .any(|h| host == format!("{h}:{port}") || host == *h)
}

/// Equal, in a time that does not tell how much of a guess was right.
fn same_token(given: Option<&str>, token: &str) -> bool {
    let Some(given) = given else { return false };
    given.len() == token.len()
        && given
            .bytes()
            .zip(token.bytes())
            .fold(0u8, |acc, (a, b)| acc | (a ^ b))
            == 0
}

fn handle(mut stream: TcpStream, shared: &Shared) -> std::io::Result<()> {
    stream.set_nonblocking(false)?;
    stream.set_read_timeout(Some(Duration::from_secs(5)))?;
    stream.set_write_timeout(Some(Duration::from_secs(5)))?;
    let _ = stream.set_nodelay(true);
    let req = match read_request(&mut stream) {
        Ok(r) => r,
        Err((status, why)) => return text(&mut stream, status, why),
    };
    let head_only = req.method == "HEAD";
    if req.method != "GET" && !head_only {
        // The page only watches: nothing it sends reaches the run.
        return respond(
            &mut stream,
            405,
            "text/plain; charset=utf-8",
            b"the live view only answers GET\n",
            false,
            "Allow: GET, HEAD\r\n",
        );
    }
    // The page and its script and style hold no data: served to anyone who may
    // connect; what a run shows (/meta, /events, /data) needs the token.
    let asset = matches!(
        req.path.as_str(),
        "/" | "/index.html" | "/app.js" | "/style.css" | "/favicon.ico"
    );
    match &shared.token {
        None if !loopback_host(req.host.as_deref(), shared.local) => {
            return text(
                &mut stream,
                403,
                "this live view answers only to a loopback host name (127.0.0.1, localhost, [::1]) or the address it is bound to",
            );
        }
        Some(t) if !asset && !same_token(query_param(&req.query, "token"), t) => {
            return text(
                &mut stream,
                403,
                "a token is needed: open the address cosim printed (with ?token=...)",
            );
        }
        _ => {}
    }
    let site = &shared.site;
    match req.path.as_str() {
        "/" | "/index.html" => respond(
            &mut stream,
            200,
            "text/html; charset=utf-8",
            INDEX_HTML.as_bytes(),
            head_only,
            "",
        ),
        "/app.js" => respond(
            &mut stream,
            200,
            "text/javascript; charset=utf-8",
            APP_JS.as_bytes(),
            head_only,
            "",
        ),
        "/style.css" => respond(
            &mut stream,
            200,
            "text/css; charset=utf-8",
            STYLE_CSS.as_bytes(),
            head_only,
            "",
        ),
        "/favicon.ico" => respond(&mut stream, 204, "image/x-icon", b"", head_only, ""),
        "/meta" => respond(
            &mut stream,
            200,
            "application/json",
            site.meta.to_string().as_bytes(),
            head_only,
            "",
        ),
        "/data" => match &site.source {
            Source::Replay(r) => {
                let body = shared.data.get_or_init(|| r.data_json(&site.picture));
                respond(
                    &mut stream,
                    200,
                    "application/json",
                    body.as_bytes(),
                    head_only,
                    "",
                )
            }
            Source::Live(_) => text(&mut stream, 404, "a live run streams /events"),
        },
        "/events" => match &site.source {
            Source::Live(_) if head_only => {
                respond(&mut stream, 200, "text/event-stream", b"", true, "")
            }
            Source::Live(feed) => {
                if !feed.page_connected(MAX_PAGES) {
                    return text(
                        &mut stream,
                        503,
                        &format!("{MAX_PAGES} pages are watching already"),
                    );
                }
                let _page = Page(feed);
                stream_events(&mut stream, shared, feed)
            }
            Source::Replay(_) => text(&mut stream, 404, "a replay has no events; see /data"),
        },
        _ => text(&mut stream, 404, "not found"),
    }
}

/// A value for JSON: `null` for one that is not finite.
pub(crate) fn finite(v: f64) -> Value {
    if v.is_finite() { json!(v) } else { Value::Null }
}

fn event(stream: &mut TcpStream, name: &str, data: &Value) -> std::io::Result<()> {
    let text = format!("event: {name}\ndata: {data}\n\n");
    stream.write_all(text.as_bytes())?;
    stream.flush()
}

/// The newest row every [`UPDATE_PERIOD`], until the run is over or the page goes.
fn stream_events(
    stream: &mut TcpStream,
    shared: &Shared,
    feed: &crate::Feed,
) -> std::io::Result<()> {
    stream.write_all(
        format!(
            "HTTP/1.1 200 OK\r\nContent-Type: text/event-stream\r\n{SECURITY}Connection: close\r\n\r\n"
        )
        .as_bytes(),
    )?;
    stream.write_all(b"retry: 1000\n\n")?;
    let mut row = Row {
        seq: 0,
        time: 0.0,
        values: Vec::new(),
    };
    let mut state_seen = u64::MAX;
    // (wall, model time) over the last second: the real-time factor.
    let mut recent: std::collections::VecDeque<(Instant, f64)> = Default::default();
    let mut next = Instant::now();
    loop {
        if shared.stop.load(Ordering::Acquire) {
            return Ok(());
        }
        let (state, message, state_seq) = feed.state();
        if feed.newest(row.seq, &mut row) {
            // Stamped here, when this thread sees it (within a tick of its arrival):
            // the run's observer reads no clock.
            let w = Instant::now();
            recent.push_back((w, row.time));
            while recent.len() > 2 && w.duration_since(recent[0].0) > Duration::from_secs(1) {
                recent.pop_front();
            }
            let rtf = match (recent.front(), recent.back()) {
                (Some(a), Some(b)) if b.0.duration_since(a.0) >= Duration::from_millis(200) => {
                    finite((b.1 - a.1) / b.0.duration_since(a.0).as_secs_f64())
                }
                _ => Value::Null,
            };
            let (steps, missed, late, wall) = feed.counters();
            // The recorded values, then the loop's own two (live.lateness, live.missed).
            let mut v: Vec<Value> = row.values.iter().map(|&v| finite(v)).collect();
            v.push(finite(late));
            v.push(json!(missed));
            let frame = json!({
                "t": row.time,
                "v": v,
                "wall": wall,
                "steps": steps,
                "missed": missed,
                "late_us": late * 1e6,
                "rtf": rtf,
                "link": shared.site.picture.link(&row.values),
                "pic": shared.site.picture.draw(&row.values),
            });
            event(stream, "frame", &frame)?;
        }
        if state_seq != state_seen {
            state_seen = state_seq;
            event(
                stream,
                "state",
                &json!({"state": state.as_str(), "message": message}),
            )?;
        }
        if state.is_over() {
            return Ok(());
        }
        next += UPDATE_PERIOD;
        let now = Instant::now();
        if next > now {
            std::thread::sleep(next - now);
        } else {
            next = now;
        }
    }
}
