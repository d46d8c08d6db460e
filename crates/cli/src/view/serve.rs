//! `firsthit view --serve`: the view driven from a web browser. The page (`view.html`, in
//! the binary) shows the picture, a slider per threshold and a command line; the mouse and
//! keys send the same commands a terminal session types. One request is handled at a time,
//! on this thread, against the one [`State`] and [`Viewer`] of the session.
//!
//! Routes: `GET /` the page, `GET /frame.png` the last picture, `GET /state` the view as
//! JSON, `POST /command` a command line (the body, at most [`MAX_LINE`] bytes), answered
//! with what it told and the view after it.
//!
//! Only the page itself may drive the view. A request whose `Host` is a name other than
//! `localhost` is refused (a DNS-rebinding page names its own host), as is a `POST` without
//! the `X-Firsthit` header (a page of another origin cannot send one without a CORS
//! preflight, which is never granted) or from another `Origin`. `save` is refused: no page
//! writes the server's files.

use super::{MAX_LINE, Next, State, Told, Viewer, run_line, shown};
use crate::args::usage;
use anyhow::{Result, anyhow};
use firsthit_core::glam::DVec3;
use std::io::Read;
use std::net::{IpAddr, SocketAddr, ToSocketAddrs};

/// The page, with its script and style.
const PAGE: &str = include_str!("view.html");

/// The header every command must carry.
const HEADER: &str = "X-Firsthit";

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

/// What a request is answered with.
struct Reply {
    status: u16,
    kind: &'static str,
    body: Vec<u8>,
}

impl Reply {
    fn new(status: u16, kind: &'static str, body: impl Into<Vec<u8>>) -> Self {
        Reply {
            status,
            kind,
            body: body.into(),
        }
    }

    /// A refusal, its reason as plain text.
    fn refused(status: u16, why: impl Into<String>) -> Self {
        Reply::new(status, "text/plain; charset=utf-8", why.into() + "\n")
    }

    fn json(value: &serde_json::Value) -> Self {
        Reply::new(200, "application/json", value.to_string())
    }
}

/// What the session does after a request.
enum Flow {
    Go,
    Quit,
    Fail(anyhow::Error),
}

/// Serves the view at `address` until a `quit` command, or a failure while working (the
/// picture cannot be rendered), which ends the session with its error.
pub(super) fn run(address: SocketAddr, state: &mut State, viewer: &mut Viewer) -> Result<()> {
    let server = tiny_http::Server::http(address)
        .map_err(|e| anyhow!("--serve={address}: cannot listen there: {e}"))?;
    let bound = server
        .server_addr()
        .to_ip()
        .ok_or_else(|| anyhow!("--serve={address}: not an IP address"))?;
    let shown_at = match bound.ip() {
        ip if ip.is_unspecified() => SocketAddr::new(IpAddr::from([127, 0, 0, 1]), bound.port()),
        _ => bound,
    };
    note!(
        "serving {} at http://{shown_at}/ : open it in a web browser (quit, or Ctrl-C, ends it)",
        viewer.name
    );
    if !bound.ip().is_loopback() {
        note!(
            "warning: --serve={address} is reachable from other machines: whoever reaches it can drive this view and see the volume"
        );
    }
    viewer.told = Some(Vec::new());
    let mut png: Option<(u64, Vec<u8>)> = None;
    for mut request in server.incoming_requests() {
        let (reply, flow) = answer(&mut request, bound.port(), state, viewer, &mut png);
        let response = tiny_http::Response::from_data(reply.body)
            .with_status_code(reply.status)
            .with_header(header("Content-Type", reply.kind))
            .with_header(header("Cache-Control", "no-store"))
            .with_header(header("X-Content-Type-Options", "nosniff"))
            .with_header(header("X-Frame-Options", "DENY"));
        // A browser gone away before its answer is no failure of the session.
        let _ = request.respond(response);
        match flow {
            Flow::Go => {}
            Flow::Quit => return Ok(()),
            Flow::Fail(e) => return Err(e),
        }
    }
    Ok(())
}

/// A header of fixed, valid text.
fn header(name: &str, value: &str) -> tiny_http::Header {
    tiny_http::Header::from_bytes(name.as_bytes(), value.as_bytes())
        .unwrap_or_else(|()| unreachable!("a fixed header is valid"))
}

/// The value of the request's header `name`, if it has one.
fn header_of<'r>(request: &'r tiny_http::Request, name: &'static str) -> Option<&'r str> {
    request
        .headers()
        .iter()
        .find(|h| h.field.equiv(name))
        .map(|h| h.value.as_str())
}

/// Whether `host` (a `Host` header) names this server by address or as `localhost` on
/// `port`: no other name, so that a page of another site whose name was made to point
/// here (DNS rebinding) is refused.
fn host_allowed(host: &str, port: u16) -> bool {
    let (name, given) = match host.rsplit_once(':') {
        // An IPv6 address without a port: its colons are inside the brackets.
        Some((_, p)) if p.ends_with(']') => (host, None),
        Some((name, p)) => (name, Some(p)),
        None => (host, None),
    };
    let port_ok = match given {
        Some(p) => p.parse::<u16>() == Ok(port),
        None => port == 80,
    };
    let bare = name
        .strip_prefix('[')
        .and_then(|n| n.strip_suffix(']'))
        .unwrap_or(name);
    port_ok && (bare.eq_ignore_ascii_case("localhost") || bare.parse::<IpAddr>().is_ok())
}

/// The reply to `request`, and what the session does next.
fn answer(
    request: &mut tiny_http::Request,
    port: u16,
    state: &mut State,
    viewer: &mut Viewer,
    png: &mut Option<(u64, Vec<u8>)>,
) -> (Reply, Flow) {
    let Some(host) = header_of(request, "Host").map(str::to_owned) else {
        return (Reply::refused(400, "no Host header"), Flow::Go);
    };
    if !host_allowed(&host, port) {
        return (
            Reply::refused(403, format!("Host {host:?} is not this server")),
            Flow::Go,
        );
    }
    let url = request.url().to_owned();
    let path = url.split(['?', '#']).next().unwrap_or_default();
    let method = request.method().clone();
    use tiny_http::Method::{Get, Post};
    let reply = match (&method, path) {
        (Get, "/" | "/index.html") => Reply::new(200, "text/html; charset=utf-8", PAGE),
        (Get, "/frame.png") => frame_png(viewer, png),
        (Get, "/state") => Reply::json(&state_json(state, viewer)),
        // Asked for by every browser; there is none.
        (Get, "/favicon.ico") => Reply::new(204, "image/x-icon", Vec::new()),
        (Post, "/command") => return command(request, &host, state, viewer),
        (_, "/" | "/index.html" | "/frame.png" | "/state" | "/command") => {
            Reply::refused(405, format!("{method} is not taken at {}", shown(path)))
        }
        _ => Reply::refused(404, format!("no {}", shown(path))),
    };
    (reply, Flow::Go)
}

/// The last picture as a PNG, encoded once per picture.
fn frame_png(viewer: &Viewer, png: &mut Option<(u64, Vec<u8>)>) -> Reply {
    let Some(drawn) = &viewer.drawn else {
        return Reply::refused(503, "no picture yet");
    };
    if png.as_ref().map(|(n, _)| *n) != Some(viewer.frames) {
        let mut bytes = Vec::new();
        let encoder = image::codecs::png::PngEncoder::new_with_quality(
            &mut bytes,
            image::codecs::png::CompressionType::Fast,
            image::codecs::png::FilterType::Adaptive,
        );
        let (w, h) = (drawn.hits.width(), drawn.hits.height());
        use image::ImageEncoder;
        if let Err(e) = encoder.write_image(&drawn.rgb, w, h, image::ExtendedColorType::Rgb8) {
            return Reply::refused(500, format!("encoding the picture: {e}"));
        }
        *png = Some((viewer.frames, bytes));
    }
    let bytes = png.as_ref().map(|(_, b)| b.clone()).unwrap_or_default();
    Reply::new(200, "image/png", bytes)
}

/// Runs the command line in `request`'s body and answers with what it told and the view
/// after it. A refused command leaves the view as it was and the session going; a failure
/// while working ends the session, as it does at a terminal.
fn command(
    request: &mut tiny_http::Request,
    host: &str,
    state: &mut State,
    viewer: &mut Viewer,
) -> (Reply, Flow) {
    if header_of(request, HEADER).is_none() {
        return (
            Reply::refused(403, format!("a command needs the {HEADER} header")),
            Flow::Go,
        );
    }
    if let Some(origin) = header_of(request, "Origin")
        && origin != format!("http://{host}")
    {
        return (
            Reply::refused(403, format!("Origin {origin:?} is not this server")),
            Flow::Go,
        );
    }
    let too_long = || {
        (
            Reply::refused(
                413,
                format!("the command line is longer than {MAX_LINE} bytes"),
            ),
            Flow::Go,
        )
    };
    if request.body_length().is_some_and(|n| n > MAX_LINE) {
        return too_long();
    }
    let mut body = Vec::new();
    let read = request
        .as_reader()
        .take(MAX_LINE as u64 + 1)
        .read_to_end(&mut body);
    if let Err(e) = read {
        return (
            Reply::refused(400, format!("reading the command: {e}")),
            Flow::Go,
        );
    }
    if body.len() > MAX_LINE {
        return too_long();
    }
    let Ok(text) = String::from_utf8(body) else {
        return (
            Reply::refused(400, "the command line is not UTF-8 text"),
            Flow::Go,
        );
    };
    let line = text.trim_end_matches(['\r', '\n']);
    if line.contains(['\r', '\n']) {
        return (
            Reply::refused(400, "one command line at a time (join commands with ';')"),
            Flow::Go,
        );
    }
    viewer.told = Some(Vec::new());
    let outcome = run_line(line, state, viewer);
    let told = viewer.told.replace(Vec::new()).unwrap_or_default();
    let (error, flow) = match outcome {
        Ok(Next::Go) => (None, Flow::Go),
        Ok(Next::Quit) => (None, Flow::Quit),
        Err(e) => {
            let message = shown(&format!("{e:#}"));
            match e.downcast_ref::<crate::args::Usage>() {
                Some(_) => (Some(message), Flow::Go),
                None => {
                    let fail = anyhow!("{message}");
                    (Some(message), Flow::Fail(fail))
                }
            }
        }
    };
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
    let index = volume
        .voxel_to_world()
        .inverse()
        .transform_point3(state.eye);
    let inside = (0..3).all(|a| index[a] >= 0.0 && index[a] <= (dims[a] as f64 - 1.0));
    let spacing = volume.voxel_to_world().matrix3;
    let finest = [spacing.x_axis, spacing.y_axis, spacing.z_axis]
        .iter()
        .map(|c| c.length())
        .fold(f64::INFINITY, f64::min);
    let float = volume.sample_type() == firsthit_core::SampleType::F32;
    viewer.range = Some((lo, hi));
    // The colour each threshold is drawn in: the palette's, by the threshold's rank.
    let colors: Vec<[f32; 3]> = state
        .colors
        .iter()
        .filter_map(|c| crate::args::parse_color(c).ok())
        .collect();
    let palette = crate::render::palette(viewer.demo, state.iso_given, &colors);
    let swatches: Vec<String> = state
        .iso
        .iter()
        .map(|t| {
            let rank = state.iso.iter().filter(|u| *u < t).count();
            let rgb = palette.surfaces[rank % palette.surfaces.len().max(1)];
            let byte = |c: f32| (c.clamp(0.0, 1.0) * 255.0).round() as u8;
            format!(
                "#{:02x}{:02x}{:02x}",
                byte(rgb[0]),
                byte(rgb[1]),
                byte(rgb[2])
            )
        })
        .collect();
    let v = |p: DVec3| [p.x, p.y, p.z];
    let drawn = viewer.drawn.as_ref();
    serde_json::json!({
        "name": viewer.name,
        "frame": viewer.frames,
        "iso": state.iso,
        "colors": state.colors,
        "swatches": swatches,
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
        "range": [lo, hi],
        "inside": inside,
        "seconds": drawn.map(|d| d.seconds),
        "pixels_hit": drawn.map(|d| d.pixels_hit),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_this_server_s_addresses_and_localhost_are_hosts() {
        for host in [
            "127.0.0.1:8080",
            "localhost:8080",
            "LocalHost:8080",
            "[::1]:8080",
            "192.168.1.20:8080",
        ] {
            assert!(host_allowed(host, 8080), "{host}");
        }
        assert!(host_allowed("localhost", 80));
        assert!(host_allowed("[::1]", 80));
        for host in [
            "evil.example:8080",
            "127.0.0.1:8081",
            "127.0.0.1",
            "localhost.evil.example:8080",
            "127.0.0.1.nip.io:8080",
            "[::1]",
            ":8080",
            "",
        ] {
            assert!(!host_allowed(host, 8080), "{host}");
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
}
