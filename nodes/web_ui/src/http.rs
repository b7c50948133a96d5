//! The HTTP side of the page: reading one request head from a socket with limits (size and
//! time), the token check, the routes, and the few responses the server writes.
//!
//! Nothing here trusts the client: a head larger than [`MAX_HEAD`] bytes, a malformed
//! request line, a method other than GET or a missing token each get their own error,
//! which the server answers with a status code and a one-line reason.

use std::io::{Read, Write};

/// The largest request head read (request line and headers).
pub const MAX_HEAD: usize = 8192;

/// A parsed request head.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Request {
    /// The path, without the query.
    pub path: String,
    /// The query's `key=value` pairs, percent-decoded.
    pub query: Vec<(String, String)>,
    /// Headers, names lower-cased.
    pub headers: Vec<(String, String)>,
}

impl Request {
    /// A query parameter.
    pub fn query(&self, key: &str) -> Option<&str> {
        self.query
            .iter()
            .find(|(k, _)| k == key)
            .map(|(_, v)| v.as_str())
    }

    /// A header (name in lower case).
    pub fn header(&self, name: &str) -> Option<&str> {
        self.headers
            .iter()
            .find(|(k, _)| k == name)
            .map(|(_, v)| v.as_str())
    }

    /// Whether this asks for a WebSocket (`Upgrade: websocket`, a `Sec-WebSocket-Key`).
    pub fn is_websocket(&self) -> bool {
        self.header("upgrade")
            .is_some_and(|u| u.eq_ignore_ascii_case("websocket"))
            && self.header("sec-websocket-key").is_some()
    }
}

/// Why a request head was refused.
#[derive(Debug, thiserror::Error)]
pub enum HeadError {
    /// The peer closed before a whole head came.
    #[error("connection closed before the request was complete")]
    Closed,
    /// More than [`MAX_HEAD`] bytes without the end of the head.
    #[error("request head larger than {MAX_HEAD} bytes")]
    TooLarge,
    /// Not HTTP/1.x.
    #[error("malformed request: {0}")]
    Malformed(String),
    /// Only GET is served.
    #[error("method {0} not allowed (only GET)")]
    Method(String),
    /// Reading failed (a timeout included).
    #[error("reading the request: {0}")]
    Io(#[from] std::io::Error),
}

impl HeadError {
    /// The status line to answer with (none when the peer is gone).
    pub fn status(&self) -> Option<&'static str> {
        match self {
            Self::Closed | Self::Io(_) => None,
            Self::TooLarge => Some("431 Request Header Fields Too Large"),
            Self::Malformed(_) => Some("400 Bad Request"),
            Self::Method(_) => Some("405 Method Not Allowed"),
        }
    }
}

/// Reads one request head from `r` (the socket has its read timeout set by the caller).
pub fn read_head(r: &mut impl Read) -> Result<Request, HeadError> {
    let mut buf = Vec::with_capacity(1024);
    let mut chunk = [0u8; 1024];
    loop {
        let n = r.read(&mut chunk)?;
        if n == 0 {
            return Err(HeadError::Closed);
        }
        buf.extend_from_slice(&chunk[..n]);
        if let Some(req) = parse_head(&buf)? {
            return Ok(req);
        }
        if buf.len() > MAX_HEAD {
            return Err(HeadError::TooLarge);
        }
    }
}

/// Parses a head from `buf`: `None` while it is incomplete.
pub fn parse_head(buf: &[u8]) -> Result<Option<Request>, HeadError> {
    let mut headers = [httparse::EMPTY_HEADER; 48];
    let mut req = httparse::Request::new(&mut headers);
    let status = req
        .parse(buf)
        .map_err(|e| HeadError::Malformed(e.to_string()))?;
    if status.is_partial() {
        return Ok(None);
    }
    let method = req.method.unwrap_or_default();
    if method != "GET" {
        return Err(HeadError::Method(method.chars().take(16).collect()));
    }
    let target = req.path.unwrap_or("/");
    let (path, query) = target.split_once('?').unwrap_or((target, ""));
    let query = query
        .split('&')
        .filter(|kv| !kv.is_empty())
        .map(|kv| {
            let (k, v) = kv.split_once('=').unwrap_or((kv, ""));
            (percent_decode(k), percent_decode(v))
        })
        .collect();
    let headers = req
        .headers
        .iter()
        .map(|h| {
            (
                h.name.to_ascii_lowercase(),
                String::from_utf8_lossy(h.value).trim().to_owned(),
            )
        })
        .collect();
    Ok(Some(Request {
        path: percent_decode(path),
        query,
        headers,
    }))
}

/// `%XX` and `+` decoding; invalid escapes are kept as they are.
pub fn percent_decode(s: &str) -> String {
    let b = s.as_bytes();
    let hex = |c: u8| (c as char).to_digit(16);
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    while i < b.len() {
        match b[i] {
            b'+' => out.push(b' '),
            b'%' if i + 2 < b.len() => match (hex(b[i + 1]), hex(b[i + 2])) {
                (Some(h), Some(l)) => {
                    out.push((h * 16 + l) as u8);
                    i += 3;
                    continue;
                }
                _ => out.push(b'%'),
            },
            c => out.push(c),
        }
        i += 1;
    }
    String::from_utf8_lossy(&out).into_owned()
}

/// Compares a presented token with the node's in time that does not depend on where
/// they first differ.
pub fn token_matches(presented: Option<&str>, token: &str) -> bool {
    let Some(p) = presented else { return false };
    let (a, b) = (p.as_bytes(), token.as_bytes());
    let mut diff = a.len() ^ b.len();
    for (i, x) in b.iter().enumerate() {
        diff |= usize::from(a.get(i).copied().unwrap_or(0) ^ x);
    }
    diff == 0 && !token.is_empty()
}

/// What a request asks for.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Route {
    /// The page.
    Page,
    /// The newest annotated plate image (JPEG).
    Plate,
    /// The live channel.
    Socket,
    /// Liveness, no token needed (says nothing about the robot).
    Health,
    /// No token, or the wrong one.
    Unauthorized,
    /// Anything else.
    NotFound,
}

/// Routes `req` given the node's `token`.
pub fn route(req: &Request, token: &str) -> Route {
    if req.path == "/healthz" {
        return Route::Health;
    }
    let known = matches!(
        req.path.as_str(),
        "/" | "/index.html" | "/plate.jpg" | "/ws"
    );
    if !known {
        return Route::NotFound;
    }
    if !token_matches(req.query("token"), token) {
        return Route::Unauthorized;
    }
    match req.path.as_str() {
        "/plate.jpg" => Route::Plate,
        "/ws" if req.is_websocket() => Route::Socket,
        "/ws" => Route::NotFound,
        _ => Route::Page,
    }
}

/// Writes a whole response with a body.
pub fn respond(
    w: &mut impl Write,
    status: &str,
    content_type: &str,
    body: &[u8],
) -> std::io::Result<()> {
    write!(
        w,
        "HTTP/1.1 {status}\r\nContent-Type: {content_type}\r\nContent-Length: {}\r\n\
         Cache-Control: no-store\r\nX-Content-Type-Options: nosniff\r\n\
         Referrer-Policy: no-referrer\r\nConnection: close\r\n\r\n",
        body.len()
    )?;
    w.write_all(body)?;
    w.flush()
}

/// The WebSocket handshake answer for `req` (RFC 6455's accept key).
pub fn websocket_accept(w: &mut impl Write, req: &Request) -> std::io::Result<()> {
    let key = req.header("sec-websocket-key").unwrap_or_default();
    let accept = tungstenite::handshake::derive_accept_key(key.as_bytes());
    write!(
        w,
        "HTTP/1.1 101 Switching Protocols\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n\
         Sec-WebSocket-Accept: {accept}\r\n\r\n"
    )?;
    w.flush()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn head(s: &str) -> Request {
        parse_head(s.as_bytes()).unwrap().unwrap()
    }

    #[test]
    fn parses_path_query_and_headers() {
        let r = head("GET /ws?token=a%2Bb+c&x=1 HTTP/1.1\r\nHost: h\r\nUpgrade: WebSocket\r\nSec-WebSocket-Key: k\r\n\r\n");
        assert_eq!(r.path, "/ws");
        assert_eq!(r.query("token"), Some("a+b c"));
        assert_eq!(r.header("host"), Some("h"));
        assert!(r.is_websocket());
        assert!(parse_head(b"GET / HTTP/1.1\r\nHost: h\r\n")
            .unwrap()
            .is_none());
    }

    #[test]
    fn refuses_bad_heads() {
        assert!(matches!(
            parse_head(b"POST / HTTP/1.1\r\n\r\n"),
            Err(HeadError::Method(_))
        ));
        assert!(matches!(
            parse_head(b"\x00\x01 nonsense\r\n\r\n"),
            Err(HeadError::Malformed(_))
        ));
        let big = format!("GET / HTTP/1.1\r\nX: {}\r\n", "a".repeat(MAX_HEAD * 2));
        assert!(matches!(
            read_head(&mut big.as_bytes()),
            Err(HeadError::TooLarge)
        ));
        assert!(matches!(
            read_head(&mut &b"GET / HT"[..]),
            Err(HeadError::Closed)
        ));
    }

    #[test]
    fn percent_decoding_keeps_invalid_escapes() {
        assert_eq!(percent_decode("a%20b"), "a b");
        assert_eq!(percent_decode("100%"), "100%");
        assert_eq!(percent_decode("%zz%4"), "%zz%4");
        assert_eq!(percent_decode("%e2%9c%93"), "\u{2713}");
    }

    #[test]
    fn every_route_but_health_needs_the_token() {
        let t = "s3cret";
        assert_eq!(
            route(&head("GET /?token=s3cret HTTP/1.1\r\n\r\n"), t),
            Route::Page
        );
        assert_eq!(
            route(&head("GET /plate.jpg?token=s3cret HTTP/1.1\r\n\r\n"), t),
            Route::Plate
        );
        assert_eq!(
            route(&head("GET / HTTP/1.1\r\n\r\n"), t),
            Route::Unauthorized
        );
        assert_eq!(
            route(&head("GET /?token=s3cre HTTP/1.1\r\n\r\n"), t),
            Route::Unauthorized
        );
        assert_eq!(
            route(&head("GET /?token=s3cretX HTTP/1.1\r\n\r\n"), t),
            Route::Unauthorized
        );
        assert_eq!(
            route(&head("GET /ws?token=x HTTP/1.1\r\nUpgrade: websocket\r\nSec-WebSocket-Key: k\r\n\r\n"), t),
            Route::Unauthorized
        );
        assert_eq!(
            route(&head("GET /ws?token=s3cret HTTP/1.1\r\nUpgrade: websocket\r\nSec-WebSocket-Key: k\r\n\r\n"), t),
            Route::Socket
        );
        assert_eq!(
            route(&head("GET /healthz HTTP/1.1\r\n\r\n"), t),
            Route::Health
        );
        assert_eq!(
            route(&head("GET /etc/passwd?token=s3cret HTTP/1.1\r\n\r\n"), t),
            Route::NotFound
        );
        assert!(!token_matches(Some(""), ""), "an empty token never matches");
    }

    #[test]
    fn websocket_accept_key_is_rfc_6455s() {
        let r = head("GET /ws HTTP/1.1\r\nUpgrade: websocket\r\nSec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\n\r\n");
        let mut out = Vec::new();
        websocket_accept(&mut out, &r).unwrap();
        let s = String::from_utf8(out).unwrap();
        assert!(
            s.contains("Sec-WebSocket-Accept: s3pPLMBiTxaQ9kYGzzhZRbK+xOo="),
            "{s}"
        );
    }
}
