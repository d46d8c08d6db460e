//! `firsthit view --serve`: the view driven from a web browser. The page (`view.html`, in
//! the binary) shows the picture, a slider per threshold and a command line; the mouse and
//! keys send the same commands a terminal session types. The commands run one at a time,
//! on the session's thread, against the one [`State`] and [`Viewer`] of the session.
//!
//! Routes: `GET /` the page, `GET /frame.png` the last picture, `GET /state` the view as
//! JSON, `POST /command` a command line (the body, at most [`MAX_LINE`] bytes), answered
//! with what it told and the view after it.
//!
//! Only the page the session printed the address of may see or drive the view: every route
//! needs the session's random token (in the query; for a command also as the `X-Firsthit`
//! header, which a page of another site cannot send without a CORS preflight, never
//! granted). A `Host` that is a name other than `localhost` (DNS rebinding) and a command
//! from another `Origin` are refused too, and `save` is: no page writes the server's files.
//!
//! Each connection has a thread of its own, at most [`MAX_CONNECTIONS`] at once (more are
//! refused at once, without waiting on them), which reads its request within [`READ_TIME`]
//! in all, a head of at most [`MAX_HEAD`] bytes and a body of at most [`MAX_LINE`], hands
//! it to the session over a bounded channel, and writes the answer within [`WRITE_TIME`] in
//! all; every answer closes its connection. The session's thread only runs commands: no
//! client's reading, writing or silence can hold it up.

use super::{MAX_LINE, Next, State, Told, Viewer, run_line, shown};
use crate::args::usage;
use anyhow::{Result, anyhow};
use firsthit_core::glam::DVec3;
use std::io::{Read, Write};
use std::net::{IpAddr, Shutdown, SocketAddr, TcpListener, TcpStream, ToSocketAddrs};
use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::mpsc;
use std::time::{Duration, Instant};

/// The page, with its script and style.
const PAGE: &str = include_str!("view.html");

/// The header every command must carry, holding the session's token.
const HEADER: &str = "X-Firsthit";

/// The most connections open at once; more are refused at once.
const MAX_CONNECTIONS: usize = 64;

/// The longest request head (request line and header fields) read.
const MAX_HEAD: usize = 16 * 1024;

/// The most header fields a request may have.
const MAX_FIELDS: usize = 64;

/// How long a client may take to send its whole request.
const READ_TIME: Duration = Duration::from_secs(10);

/// How long a client may take to take its whole answer.
const WRITE_TIME: Duration = Duration::from_secs(30);

/// How long, and how much, is read of what a client sends after its request, before the
/// connection is closed (closing on unread bytes resets the connection, and the client may
/// lose the answer).
const DRAIN_TIME: Duration = Duration::from_millis(100);
const DRAIN_BYTES: usize = 16 * 1024;

/// The address `--serve` names: `HOST:PORT` (a name is looked up; the first address it
/// has is taken).
pub(super) fn address(text: &str) -> Result<SocketAddr> {
    let bad = |why: String| {
        usage(format!(
            "--serve={text:?}: {why} (give HOST:PORT, e.g. --serve=127.0.0.1:8080; port 0 takes any free port)"
        ))
    };
    let mut found = text.to_socket_addrs().map_err(|e| bad(e.to_string()))?;
    found
        .next()
        .ok_or_else(|| bad("the name has no address".into()))
}

/// A request as read off its connection.
#[derive(Debug)]
struct Request {
    method: String,
    /// The path, without the query.
    path: String,
    query: String,
    /// Names lowercased.
    headers: Vec<(String, String)>,
    body: Vec<u8>,
}

impl Request {
    /// The value of the header `name` (lowercase), if the request has it.
    fn header(&self, name: &str) -> Option<&str> {
        self.headers
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, v)| v.as_str())
    }

    /// The value of the query's parameter `name`, if it has one.
    fn param(&self, name: &str) -> Option<&str> {
        self.query
            .split('&')
            .filter_map(|kv| kv.split_once('='))
            .find(|(k, _)| *k == name)
            .map(|(_, v)| v)
    }
}

/// What a request is answered with.
#[derive(Debug)]
struct Reply {
    status: u16,
    kind: &'static str,
    body: Arc<Vec<u8>>,
}

impl Reply {
    fn new(status: u16, kind: &'static str, body: impl Into<Vec<u8>>) -> Self {
        Reply {
            status,
            kind,
            body: Arc::new(body.into()),
        }
    }

    /// A refusal, its reason as plain text.
    fn refused(status: u16, why: impl Into<String>) -> Self {
        Reply::new(status, "text/plain; charset=utf-8", why.into() + "\n")
    }

    fn json(value: &serde_json::Value) -> Self {
        Reply::new(200, "application/json", value.to_string())
    }

    /// The answer's status line and header fields, as sent before its body.
    fn head(&self) -> String {
        let reason = match self.status {
            200 => "OK",
            204 => "No Content",
            400 => "Bad Request",
            403 => "Forbidden",
            404 => "Not Found",
            405 => "Method Not Allowed",
            408 => "Request Timeout",
            411 => "Length Required",
            413 => "Content Too Large",
            431 => "Request Header Fields Too Large",
            503 => "Service Unavailable",
            _ => "Error",
        };
        format!(
            "HTTP/1.1 {} {reason}\r\nContent-Type: {}\r\nContent-Length: {}\r\nConnection: close\r\n\
             Cache-Control: no-store\r\nX-Content-Type-Options: nosniff\r\nX-Frame-Options: DENY\r\n\
             Cross-Origin-Resource-Policy: same-origin\r\nReferrer-Policy: no-referrer\r\n\r\n",
            self.status,
            self.kind,
            self.body.len()
        )
    }
}

/// What the session does after a request.
enum Flow {
    Go,
    Quit,
    Fail(anyhow::Error),
}

/// A request for the session, and where its answer goes: to the connection's thread, which
/// writes it, then says so on the second channel (which the session waits on before it
/// ends, so that the last answer is not lost).
struct Incoming {
    request: Request,
    answer: mpsc::Sender<(Reply, mpsc::Sender<()>)>,
}

/// A token no one can guess: 128 bits from the operating system's random source.
fn token() -> Result<String> {
    let mut bytes = [0u8; 16];
    getrandom::fill(&mut bytes).map_err(|e| anyhow!("--serve: no random token: {e}"))?;
    Ok(bytes.iter().map(|b| format!("{b:02x}")).collect())
}

/// Whether `given` is `token`, compared in a time that does not depend on where they differ.
fn same_token(given: Option<&str>, token: &str) -> bool {
    given.is_some_and(|g| {
        g.len() == token.len()
            && g.bytes()
                .zip(token.bytes())
                .fold(0u8, |acc, (a, b)| acc | (a ^ b))
                == 0
    })
}

/// Serves the view at `address` until a `quit` command, or a failure while working (the
/// picture cannot be rendered), which ends the session with its error.
pub(super) fn run(address: SocketAddr, state: &mut State, viewer: &mut Viewer) -> Result<()> {
    let listener = TcpListener::bind(address)
        .map_err(|e| anyhow!("--serve={address}: cannot listen there: {e}"))?;
    let bound = listener
        .local_addr()
        .map_err(|e| anyhow!("--serve={address}: {e}"))?;
    let shown_at = match bound.ip() {
        IpAddr::V4(ip) if ip.is_unspecified() => SocketAddr::from(([127, 0, 0, 1], bound.port())),
        IpAddr::V6(ip) if ip.is_unspecified() => {
            SocketAddr::from(([0, 0, 0, 0, 0, 0, 0, 1], bound.port()))
        }
        _ => bound,
    };
    let token = token()?;
    note!(
        "serving {} at http://{shown_at}/?token={token} : open it in a web browser (quit, or Ctrl-C, ends it)",
        viewer.name
    );
    if !bound.ip().is_loopback() {
        note!(
            "warning: --serve={address} is reachable from other machines: whoever has the address above can drive this view and see the volume"
        );
    }
    let (send, incoming) = mpsc::sync_channel(MAX_CONNECTIONS);
    std::thread::Builder::new()
        .name("firsthit-accept".into())
        .spawn(move || accept(&listener, &send))
        .map_err(|e| anyhow!("--serve: cannot start the server's thread: {e}"))?;
    viewer.told = Some(Vec::new());
    let mut png: Option<(u64, Arc<Vec<u8>>)> = None;
    let mut slices: Option<(String, Arc<Vec<u8>>)> = None;
    for Incoming {
        request,
        answer: to,
    } in incoming
    {
        let (reply, flow) = answer(&request, &token, state, viewer, &mut png, &mut slices);
        let (written, done) = mpsc::channel();
        // A connection gone before its answer is no failure of the session.
        let sent = to.send((reply, written)).is_ok();
        if matches!(flow, Flow::Go) {
            continue;
        }
        // The last answer written (or given up) before the process ends.
        if sent {
            let _ = done.recv_timeout(WRITE_TIME);
        }
        match flow {
            Flow::Fail(e) => return Err(e),
            _ => return Ok(()),
        }
    }
    Err(anyhow!("--serve: the server's thread has stopped"))
}

/// Accepts connections, each served on a thread of its own, at most [`MAX_CONNECTIONS`]
/// at once. Nothing here waits on a client.
fn accept(listener: &TcpListener, send: &mpsc::SyncSender<Incoming>) {
    let open = Arc::new(AtomicUsize::new(0));
    for stream in listener.incoming() {
        let Ok(stream) = stream else {
            // Out of file descriptors, say: wait for connections to close.
            std::thread::sleep(Duration::from_millis(50));
            continue;
        };
        if open.load(Ordering::SeqCst) >= MAX_CONNECTIONS {
            // Told in one write that does not wait, then closed.
            let busy = Reply::refused(503, "too many connections at once");
            let busy = [busy.head().as_bytes(), &busy.body].concat();
            if stream.set_nonblocking(true).is_ok() {
                let _ = (&stream).write(&busy);
            }
            continue;
        }
        open.fetch_add(1, Ordering::SeqCst);
        let (send, count) = (send.clone(), Arc::clone(&open));
        // A thread that cannot be started drops its connection, and the count with it.
        let _ = std::thread::Builder::new()
            .name("firsthit-conn".into())
            .spawn(move || {
                connection(stream, &send);
                count.fetch_sub(1, Ordering::SeqCst);
            })
            .map_err(|_| open.fetch_sub(1, Ordering::SeqCst));
    }
}

/// Serves one connection: its request read, answered by the session (or refused here), the
/// answer written.
fn connection(mut stream: TcpStream, send: &mpsc::SyncSender<Incoming>) {
    let reply = match read_request(&mut stream, Instant::now() + READ_TIME) {
        Err(refusal) => refusal,
        Ok(request) => {
            let (answer, answered) = mpsc::channel();
            // Waits while the session has MAX_CONNECTIONS requests queued.
            if send.send(Incoming { request, answer }).is_err() {
                return;
            }
            match answered.recv() {
                Ok((reply, written)) => {
                    write_reply(&mut stream, &reply, Instant::now() + WRITE_TIME);
                    let _ = written.send(());
                    return;
                }
                Err(_) => return,
            }
        }
    };
    write_reply(&mut stream, &reply, Instant::now() + WRITE_TIME);
}

/// The time left until `deadline` as a socket timeout (none left: refused as timed out).
fn left(deadline: Instant) -> std::io::Result<Duration> {
    let left = deadline.saturating_duration_since(Instant::now());
    if left.is_zero() {
        return Err(std::io::ErrorKind::TimedOut.into());
    }
    Ok(left)
}

/// Reads into `buf` what `stream` has, waiting no later than `deadline`.
fn read_until(stream: &mut TcpStream, buf: &mut [u8], deadline: Instant) -> std::io::Result<usize> {
    stream.set_read_timeout(Some(left(deadline)?))?;
    stream.read(buf)
}

/// Reads one request off `stream` by `deadline`: a head of at most [`MAX_HEAD`] bytes and a
/// body of at most [`MAX_LINE`] (by its Content-Length; a chunked body is refused, as are a
/// second Content-Length or Host).
fn read_request(stream: &mut TcpStream, deadline: Instant) -> Result<Request, Reply> {
    let slow = |e: std::io::Error| match e.kind() {
        std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut => Reply::refused(
            408,
            format!("the request took longer than {} s", READ_TIME.as_secs()),
        ),
        _ => Reply::refused(400, format!("reading the request: {e}")),
    };
    let mut buf = Vec::with_capacity(2048);
    let mut chunk = [0u8; 4096];
    let (mut request, start) = loop {
        let mut fields = [httparse::EMPTY_HEADER; MAX_FIELDS];
        let mut head = httparse::Request::new(&mut fields);
        match head.parse(&buf) {
            Ok(httparse::Status::Complete(n)) => {
                let target = head.path.unwrap_or("/");
                let (path, query) = target.split_once('?').unwrap_or((target, ""));
                let headers = head
                    .headers
                    .iter()
                    .map(|h| {
                        let value = String::from_utf8_lossy(h.value).trim().to_string();
                        (h.name.to_ascii_lowercase(), value)
                    })
                    .collect();
                let request = Request {
                    method: head.method.unwrap_or_default().to_string(),
                    path: path.to_string(),
                    query: query.to_string(),
                    headers,
                    body: Vec::new(),
                };
                break (request, n);
            }
            Ok(httparse::Status::Partial) => {}
            Err(httparse::Error::TooManyHeaders) => {
                return Err(Reply::refused(
                    431,
                    format!("more than {MAX_FIELDS} header fields"),
                ));
            }
            Err(e) => return Err(Reply::refused(400, format!("not an HTTP request: {e}"))),
        }
        if buf.len() >= MAX_HEAD {
            return Err(Reply::refused(
                431,
                format!("the request's head is longer than {MAX_HEAD} bytes"),
            ));
        }
        let n = read_until(stream, &mut chunk, deadline).map_err(slow)?;
        if n == 0 {
            return Err(Reply::refused(400, "the request ended before its head did"));
        }
        buf.extend_from_slice(&chunk[..n]);
    };
    for once in ["host", "content-length"] {
        if request.headers.iter().filter(|(n, _)| n == once).count() > 1 {
            return Err(Reply::refused(400, format!("{once} given twice")));
        }
    }
    if request.header("transfer-encoding").is_some() {
        return Err(Reply::refused(
            411,
            "a body needs a Content-Length (no Transfer-Encoding)",
        ));
    }
    let length = match request.header("content-length") {
        None => 0,
        Some(v) if !v.is_empty() && v.bytes().all(|b| b.is_ascii_digit()) => {
            v.parse::<usize>().unwrap_or(usize::MAX)
        }
        Some(v) => {
            return Err(Reply::refused(
                400,
                format!("Content-Length {:?} is not a length", shown(v)),
            ));
        }
    };
    if length > MAX_LINE {
        return Err(Reply::refused(
            413,
            format!("the command line is longer than {MAX_LINE} bytes"),
        ));
    }
    let mut body = buf[start..].to_vec();
    while body.len() < length {
        let n = read_until(stream, &mut chunk, deadline).map_err(slow)?;
        if n == 0 {
            return Err(Reply::refused(400, "the request ended before its body did"));
        }
        body.extend_from_slice(&chunk[..n]);
    }
    body.truncate(length);
    request.body = body;
    Ok(request)
}

/// Writes `reply` to `stream` by `deadline` and closes the connection (what the client sent
/// beyond its request read off first, within [`DRAIN_TIME`] and [`DRAIN_BYTES`], so that
/// closing does not reset the connection before the reply is read).
fn write_reply(stream: &mut TcpStream, reply: &Reply, deadline: Instant) {
    let head = reply.head();
    let pieces = std::iter::once(head.as_bytes()).chain(reply.body.chunks(64 * 1024));
    for piece in pieces {
        let written = left(deadline)
            .and_then(|t| stream.set_write_timeout(Some(t)))
            .and_then(|()| stream.write_all(piece));
        if written.is_err() {
            return;
        }
    }
    if stream.flush().is_err() || stream.shutdown(Shutdown::Write).is_err() {
        return;
    }
    let drain = Instant::now() + DRAIN_TIME;
    let (mut sink, mut read) = ([0u8; 4096], 0);
    while read < DRAIN_BYTES {
        match read_until(stream, &mut sink, drain) {
            Ok(0) | Err(_) => break,
            Ok(n) => read += n,
        }
    }
}

/// Whether `host` (a `Host` header) names this server by an IP address or as `localhost`,
/// on any port (a forwarded port is another): no other name, so that a page of another site
/// whose name was made to point here (DNS rebinding) is refused.
fn host_allowed(host: &str) -> bool {
    // `[v6]:port`, `[v6]`, `name:port` or `name`.
    let name = match host.strip_prefix('[') {
        Some(rest) => match rest.split_once(']') {
            Some((v6, tail)) if tail.is_empty() || tail.starts_with(':') => {
                return v6.parse::<std::net::Ipv6Addr>().is_ok() && port_ok(tail);
            }
            _ => return false,
        },
        None => match host.split_once(':') {
            Some((name, port)) if port_ok(&format!(":{port}")) => name,
            Some(_) => return false,
            None => host,
        },
    };
    name.eq_ignore_ascii_case("localhost") || name.parse::<std::net::Ipv4Addr>().is_ok()
}

/// Whether `tail` is empty or `:` and a port number.
fn port_ok(tail: &str) -> bool {
    match tail.strip_prefix(':') {
        None => tail.is_empty(),
        Some(p) => {
            !p.is_empty() && p.bytes().all(|b| b.is_ascii_digit()) && p.parse::<u16>().is_ok()
        }
    }
}

/// The reply to `request`, and what the session does next.
fn answer(
    request: &Request,
    token: &str,
    state: &mut State,
    viewer: &mut Viewer,
    png: &mut Option<(u64, Arc<Vec<u8>>)>,
    slices: &mut Option<(String, Arc<Vec<u8>>)>,
) -> (Reply, Flow) {
    let go = |reply| (reply, Flow::Go);
    let Some(host) = request.header("host") else {
        return go(Reply::refused(400, "no Host header"));
    };
    if !host_allowed(host) {
        return go(Reply::refused(
            403,
            format!("Host {:?} is not this server", shown(host)),
        ));
    }
    let path = request.path.as_str();
    let method = request.method.as_str();
    // Asked for by every browser; there is none.
    if (method, path) == ("GET", "/favicon.ico") {
        return go(Reply::new(204, "image/x-icon", Vec::new()));
    }
    if !same_token(request.param("token"), token) {
        return go(Reply::refused(
            403,
            "this needs the session's token: open the address firsthit printed (.../?token=...)",
        ));
    }
    let reply = match (method, path) {
        ("GET", "/" | "/index.html") => Reply::new(200, "text/html; charset=utf-8", PAGE),
        ("GET", "/frame.png") => frame_png(viewer, png),
        ("GET", "/slice.png") => slice_png(state, viewer, request.param("plane"), slices),
        ("GET", "/state") => Reply::json(&state_json(state, viewer)),
        ("POST", "/command") => return command(request, host, token, state, viewer),
        (_, "/" | "/index.html" | "/frame.png" | "/slice.png" | "/state" | "/command") => {
            Reply::refused(
                405,
                format!("{} is not taken at {}", shown(method), shown(path)),
            )
        }
        _ => Reply::refused(404, format!("no {}", shown(path))),
    };
    go(reply)
}

/// `rgb` (`w` x `h`) as a PNG, quickly compressed.
fn encoded(rgb: &[u8], w: u32, h: u32) -> Result<Vec<u8>, String> {
    use image::ImageEncoder;
    let mut bytes = Vec::new();
    image::codecs::png::PngEncoder::new_with_quality(
        &mut bytes,
        image::codecs::png::CompressionType::Fast,
        image::codecs::png::FilterType::Adaptive,
    )
    .write_image(rgb, w, h, image::ExtendedColorType::Rgb8)
    .map_err(|e| e.to_string())?;
    Ok(bytes)
}

/// The slice in `plane` (axial, coronal or sagittal) through the look-at point, as the
/// `slice` command draws it; the last one kept while what it is drawn from stays (found by
/// a review: each orbit drew it again).
fn slice_png(
    state: &State,
    viewer: &Viewer,
    plane: Option<&str>,
    kept: &mut Option<(String, Arc<Vec<u8>>)>,
) -> Reply {
    let plane = match plane.map(|p| (p, crate::args::Plane::parse(p))) {
        Some((_, Some(plane))) => plane,
        Some((other, None)) => {
            return Reply::refused(
                400,
                format!("plane={}: not axial, coronal or sagittal", shown(other)),
            );
        }
        None => return Reply::refused(400, "plane=axial, coronal or sagittal is needed"),
    };
    let key = format!(
        "{} {} {:?} {:?} {:?} {:?}",
        plane.name(),
        viewer.generation,
        state.look_at.to_array().map(f64::to_bits),
        state.iso.iter().map(|t| t.to_bits()).collect::<Vec<_>>(),
        state.groups.iter().map(|g| &g.text).collect::<Vec<_>>(),
        state.colors,
    );
    if let Some((k, bytes)) = kept.as_ref()
        && *k == key
    {
        return Reply {
            status: 200,
            kind: "image/png",
            body: Arc::clone(bytes),
        };
    }
    match viewer.slice(state, plane) {
        Ok(p) => match encoded(&p.rgb, p.w, p.h) {
            Ok(bytes) => {
                let bytes = Arc::new(bytes);
                *kept = Some((key, Arc::clone(&bytes)));
                Reply {
                    status: 200,
                    kind: "image/png",
                    body: bytes,
                }
            }
            Err(e) => Reply::refused(500, format!("encoding the slice: {e}")),
        },
        // The look-at point beyond the volume: no slice there (said, not fatal).
        Err(e) => Reply::refused(409, shown(&format!("{e:#}"))),
    }
}

/// The last picture as a PNG, encoded once per picture.
fn frame_png(viewer: &Viewer, png: &mut Option<(u64, Arc<Vec<u8>>)>) -> Reply {
    let Some(drawn) = &viewer.drawn else {
        return Reply::refused(503, "no picture yet");
    };
    if png.as_ref().map(|(n, _)| *n) != Some(viewer.frames) {
        let (w, h) = (drawn.hits.width(), drawn.hits.height());
        match encoded(&drawn.rgb, w, h) {
            Ok(bytes) => *png = Some((viewer.frames, Arc::new(bytes))),
            Err(e) => return Reply::refused(500, format!("encoding the picture: {e}")),
        }
    }
    Reply {
        status: 200,
        kind: "image/png",
        body: png.as_ref().map(|(_, b)| Arc::clone(b)).unwrap_or_default(),
    }
}

/// Runs the command line in `request`'s body and answers with what it told and the view
/// after it. A refused command leaves the view as it was and the session going; a failure
/// while working ends the session, as it does at a terminal.
fn command(
    request: &Request,
    host: &str,
    token: &str,
    state: &mut State,
    viewer: &mut Viewer,
) -> (Reply, Flow) {
    let go = |reply| (reply, Flow::Go);
    if !same_token(request.header(&HEADER.to_ascii_lowercase()), token) {
        return go(Reply::refused(
            403,
            format!("a command needs the {HEADER} header, holding the session's token"),
        ));
    }
    if let Some(origin) = request.header("origin")
        && origin != format!("http://{host}")
    {
        return go(Reply::refused(
            403,
            format!("Origin {:?} is not this server", shown(origin)),
        ));
    }
    let Ok(text) = std::str::from_utf8(&request.body) else {
        return go(Reply::refused(400, "the command line is not UTF-8 text"));
    };
    let line = text.trim_end_matches(['\r', '\n']);
    if line.contains(['\r', '\n']) {
        return go(Reply::refused(
            400,
            "one command line at a time (join commands with ';')",
        ));
    }
    viewer.told = Some(Vec::new());
    let outcome = run_line(line, state, viewer);
    let told = viewer.told.replace(Vec::new()).unwrap_or_default();
    let (error, flow) = match outcome {
        Ok(Next::Go) => (None, Flow::Go),
        Ok(Next::Quit) => (None, Flow::Quit),
        Err(e) => {
            let message = shown(&format!("{e:#}"));
            if e.downcast_ref::<crate::args::Usage>().is_some() {
                (Some(message), Flow::Go)
            } else {
                (Some(message), Flow::Fail(e))
            }
        }
    };
    if let Some(e) = &error {
        note!("error: {e}");
    }
    let said = |out: bool| -> Vec<&str> {
        told.iter()
            .filter_map(|t| match (t, out) {
                (Told::Out(s), true) | (Told::Note(s), false) => Some(s.trim_end()),
                _ => None,
            })
            .collect()
    };
    let reply = serde_json::json!({
        "ok": error.is_none(),
        "error": error,
        "out": said(true),
        "notes": said(false),
        "quit": matches!(flow, Flow::Quit),
        "ended": matches!(flow, Flow::Fail(_)),
        "state": state_json(state, viewer),
    });
    (Reply::json(&reply), flow)
}

/// The view as the page shows it: the thresholds and camera, the last picture's number and
/// cost, whether the eye is inside the volume, and the volume's value range (for the
/// sliders).
fn state_json(state: &State, viewer: &mut Viewer) -> serde_json::Value {
    let volume = viewer.volume();
    let (lo, hi) = match viewer.range {
        Some(r) => r,
        None => firsthit_core::with_volume!(volume, v => v.value_range()),
    };
    let dims = volume.dims();
    let inside = crate::render::value_at(volume, state.eye).is_some();
    let finest = firsthit_core::with_volume!(volume, v => v.spacing().min_element());
    let float = volume.sample_type() == firsthit_core::SampleType::F32;
    viewer.range = Some((lo, hi));
    // The colour each threshold is drawn in: the palette's, by the threshold's rank (the
    // colours were checked when given).
    let palette = state
        .palette(viewer.demo, viewer.table.as_ref())
        .unwrap_or_default();
    // As sRGB, as `color` takes it (found by a review: the linear values were shown, too
    // dark, and a threshold's removal sent them back as the others' colours, darker each time).
    let swatch = |i: usize| {
        let rgb = palette.surface(u8::try_from(i).unwrap_or(u8::MAX));
        format!("#{}", crate::args::hex(rgb).to_ascii_lowercase())
    };
    let swatches: Vec<String> = state
        .iso
        .iter()
        .map(|t| swatch(state.iso.iter().filter(|u| *u < t).count()))
        .collect();
    // The label groups drawn, each as typed, as pick names it, and in its colour.
    let labels: Vec<serde_json::Value> = state
        .groups
        .iter()
        .enumerate()
        .map(|(i, g)| {
            serde_json::json!({
                "text": g.text,
                "name": viewer.group_name(g),
                "swatch": swatch(i),
            })
        })
        .collect();
    // Thresholds as typed (an f32's shortest text), not as the f64 the f32 widens to.
    let iso: Vec<String> = state.iso.iter().map(|t| t.to_string()).collect();
    let v = |p: DVec3| [p.x, p.y, p.z];
    let drawn = viewer.drawn.as_ref();
    serde_json::json!({
        "name": viewer.name,
        "frame": viewer.frames,
        "iso": iso,
        "colors": state.colors,
        "swatches": swatches,
        "labels": labels,
        "smooth": state.smooth,
        "eye": v(state.eye),
        "look_at": v(state.look_at),
        "up": v(state.up),
        "fov": state.fov,
        "size": [state.size.0, state.size.1],
        "renderer": state.renderer.to_string(),
        "intersection": state.intersection.to_string(),
        "crop": viewer.crop.map(|c| c.text()),
        "volume_frame": viewer.options.frame,
        "dims": dims,
        "finest_spacing": finest,
        "float": float,
        "range": [lo.to_string(), hi.to_string()],
        "inside": inside,
        "seconds": drawn.map(|d| d.seconds),
        "pixels_hit": drawn.map(|d| d.pixels_hit),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_ip_addresses_and_localhost_are_hosts() {
        for host in [
            "127.0.0.1:8080",
            "127.0.0.1:9000",
            "127.0.0.1",
            "localhost:8080",
            "LocalHost",
            "[::1]:8080",
            "[::1]",
            "192.168.1.20:8080",
        ] {
            assert!(host_allowed(host), "{host}");
        }
        for host in [
            "evil.example:8080",
            "evil.example",
            "localhost.evil.example:8080",
            "127.0.0.1.nip.io:8080",
            "::1:8080",
            "[::1]x",
            "[evil]:80",
            "127.0.0.1:+80",
            "127.0.0.1:",
            "127.0.0.1:99999",
            ":8080",
            "",
        ] {
            assert!(!host_allowed(host), "{host}");
        }
    }

    #[test]
    fn a_bad_address_is_one_usage_error() {
        let e = address("no-port").unwrap_err();
        assert!(e.downcast_ref::<crate::args::Usage>().is_some());
        assert!(e.to_string().contains("--serve=\"no-port\""), "{e}");
        assert_eq!(
            address("127.0.0.1:0").ok(),
            Some(SocketAddr::from(([127, 0, 0, 1], 0)))
        );
    }

    #[test]
    fn tokens_differ_and_are_compared_whole() {
        let (a, b) = (token().unwrap(), token().unwrap());
        assert_eq!(a.len(), 32);
        assert!(a.bytes().all(|c| c.is_ascii_hexdigit()));
        assert_ne!(a, b);
        assert!(same_token(Some(&a), &a));
        for other in [&b, &a[..31], &format!("{a}0"), "", &a.to_uppercase()] {
            assert!(!same_token(Some(other), &a) || *other == a, "{other}");
        }
        assert!(!same_token(None, &a));
    }
}
