//! A small HTTP responder for the page and its WebSockets, one thread per connection.
//!
//! Routes: `GET /` (the page, self-contained: its script and style are inline, nothing is
//! fetched from elsewhere), `GET /state.json` (the run's state for scripts), `GET
//! /foxglove-layout.json` (the layout for Foxglove/Lichtblick), WebSocket `/live` (the page's
//! frames), and a WebSocket on any path that asks for a Foxglove subprotocol.

use crate::foxglove;
use crate::hub::{Cursor, Hub};
use anyhow::{bail, Result};
use std::io::{Read, Write};
use std::net::{IpAddr, SocketAddr, TcpListener, TcpStream};
use std::sync::Arc;
use std::time::{Duration, Instant};
use tungstenite::handshake::server::{ErrorResponse, Request, Response};
use tungstenite::Message;

pub const PAGE: &str = include_str!("../assets/index.html");
pub const LAYOUT: &str = include_str!("../foxglove-layout.json");

/// How often a page receives a frame.
const FRAME_EVERY: Duration = Duration::from_millis(50);

/// Binds the server's socket; the errors a user can act on are said plainly.
pub fn bind(addr: IpAddr, port: u16, allow_remote: bool) -> Result<TcpListener> {
    if !addr.is_loopback() && !allow_remote {
        bail!(
            "--bind {addr} is not a loopback address: the page and the WebSocket have no \
             authentication, so serving beyond this machine needs --allow-remote as well"
        );
    }
    match TcpListener::bind(SocketAddr::new(addr, port)) {
        Ok(l) => Ok(l),
        Err(e) if e.kind() == std::io::ErrorKind::AddrInUse => bail!(
            "port {port} on {addr} is in use (another maglev-scope?): pick another with --port N, \
             or --port 0 for any free port"
        ),
        Err(e) => bail!("cannot serve on {addr}:{port}: {e}"),
    }
}

/// Accepts connections forever, each on a thread of its own.
pub fn serve(listener: TcpListener, hub: Arc<Hub>) {
    for stream in listener.incoming().flatten() {
        let hub = hub.clone();
        let _ = std::thread::Builder::new()
            .name("client".into())
            .spawn(move || handle(stream, &hub));
    }
}

/// The request's head, read without consuming it (a WebSocket handshake reads it again).
fn peek_head(stream: &TcpStream) -> Option<String> {
    let mut buf = vec![0u8; 16 * 1024];
    let deadline = Instant::now() + Duration::from_secs(5);
    let _ = stream.set_read_timeout(Some(Duration::from_millis(100)));
    loop {
        let n = match stream.peek(&mut buf) {
            Ok(0) => return None,
            Ok(n) => n,
            Err(e)
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                ) =>
            {
                0
            }
            Err(_) => return None,
        };
        let text = String::from_utf8_lossy(&buf[..n]);
        if let Some(end) = text.find("\r\n\r\n") {
            return Some(text[..end + 4].to_string());
        }
        if n == buf.len() || Instant::now() > deadline {
            return None;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
}

fn header<'a>(head: &'a str, name: &str) -> Option<&'a str> {
    head.lines().skip(1).find_map(|l| {
        let (k, v) = l.split_once(':')?;
        k.trim().eq_ignore_ascii_case(name).then(|| v.trim())
    })
}

fn handle(mut stream: TcpStream, hub: &Hub) {
    let _ = stream.set_nodelay(true);
    let Some(head) = peek_head(&stream) else {
        return;
    };
    let mut first = head.lines().next().unwrap_or("").split_whitespace();
    let (method, target) = (first.next().unwrap_or(""), first.next().unwrap_or(""));
    let path = target.split('?').next().unwrap_or("");
    let upgrade = header(&head, "upgrade").is_some_and(|u| u.eq_ignore_ascii_case("websocket"));
    if upgrade {
        let fox = header(&head, "sec-websocket-protocol").and_then(foxglove::chosen);
        let _ = stream.set_read_timeout(None);
        let _ = stream.set_write_timeout(Some(Duration::from_secs(5)));
        let callback = |_: &Request, mut resp: Response| -> Result<Response, ErrorResponse> {
            if let Some(p) = fox {
                resp.headers_mut().insert(
                    "Sec-WebSocket-Protocol",
                    tungstenite::http::HeaderValue::from_static(p),
                );
            }
            Ok(resp)
        };
        if fox.is_none() && path != "/live" {
            respond(
                &mut stream,
                head.len(),
                404,
                "text/plain",
                b"no such WebSocket: /live for the page, or a Foxglove subprotocol\n",
            );
            return;
        }
        let Ok(ws) = tungstenite::accept_hdr(stream, callback) else {
            return;
        };
        if fox.is_some() {
            foxglove::serve(ws, hub);
        } else {
            page_session(ws, hub);
        }
        return;
    }
    if method != "GET" && method != "HEAD" {
        respond(&mut stream, head.len(), 405, "text/plain", b"only GET\n");
        return;
    }
    match path {
        "/" | "/index.html" => respond(
            &mut stream,
            head.len(),
            200,
            "text/html; charset=utf-8",
            PAGE.as_bytes(),
        ),
        "/state.json" => respond(
            &mut stream,
            head.len(),
            200,
            "application/json",
            hub.state_json().as_bytes(),
        ),
        "/foxglove-layout.json" => respond(
            &mut stream,
            head.len(),
            200,
            "application/json",
            LAYOUT.as_bytes(),
        ),
        _ => respond(&mut stream, head.len(), 404, "text/plain", b"not found\n"),
    }
}

fn respond(stream: &mut TcpStream, head_len: usize, code: u16, kind: &str, body: &[u8]) {
    // Consume the request head that was only peeked at.
    let mut sink = vec![0u8; head_len];
    let _ = stream.read_exact(&mut sink);
    let reason = match code {
        200 => "OK",
        404 => "Not Found",
        405 => "Method Not Allowed",
        _ => "Error",
    };
    let head = format!(
        "HTTP/1.1 {code} {reason}\r\nContent-Type: {kind}\r\nContent-Length: {}\r\nCache-Control: no-store\r\nConnection: close\r\n\r\n",
        body.len()
    );
    let _ = stream
        .write_all(head.as_bytes())
        .and_then(|()| stream.write_all(body))
        .and_then(|()| stream.flush());
}

/// Sends a page its frames until it goes away.
fn page_session(mut ws: tungstenite::WebSocket<TcpStream>, hub: &Hub) {
    let _ = ws.get_mut().set_read_timeout(Some(FRAME_EVERY));
    let mut cursor = Cursor::default();
    loop {
        if let Some(frame) = hub.frame(&mut cursor) {
            if ws.send(Message::text(frame)).is_err() {
                return;
            }
        }
        match ws.read() {
            Ok(Message::Close(_)) => return,
            Ok(_) => {}
            Err(tungstenite::Error::Io(e))
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                ) => {}
            Err(_) => return,
        }
    }
}
