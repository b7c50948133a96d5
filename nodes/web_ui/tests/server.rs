//! The page's server over real sockets on loopback, without DDS: the token on every route,
//! bad requests, the WebSocket view and image push, commands reaching the node's channel,
//! a bad command answered to its screen only, and the connection limit.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::io::{Read, Write};
use std::net::{TcpListener, TcpStream};
use std::sync::mpsc::{sync_channel, Receiver};
use std::time::{Duration, Instant};

use feeding_web_ui::server::{Hub, Server, MAX_CLIENTS};
use feeding_web_ui::session::{ClientId, Command};
use tungstenite::Message;

const TOKEN: &str = "test-token-123";

fn start() -> (Server, std::sync::Arc<Hub>, Receiver<(ClientId, Command)>) {
    let listener = TcpListener::bind("127.0.0.1:0").unwrap();
    let hub = Hub::new();
    let (tx, rx) = sync_channel(4);
    let server = Server::start(listener, hub.clone(), TOKEN.into(), tx).unwrap();
    (server, hub, rx)
}

fn get(server: &Server, raw: &str) -> String {
    let mut s = TcpStream::connect(server.addr).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(10))).unwrap();
    s.write_all(raw.as_bytes()).unwrap();
    let mut out = Vec::new();
    let _ = s.read_to_end(&mut out);
    String::from_utf8_lossy(&out).into_owned()
}

fn ws(server: &Server, token: &str) -> tungstenite::WebSocket<TcpStream> {
    let stream = TcpStream::connect(server.addr).unwrap();
    stream
        .set_read_timeout(Some(Duration::from_secs(10)))
        .unwrap();
    let url = format!("ws://{}/ws?token={token}", server.addr);
    tungstenite::client(url, stream).map(|(ws, _)| ws).unwrap()
}

fn next_text(ws: &mut tungstenite::WebSocket<TcpStream>) -> String {
    loop {
        match ws.read().unwrap() {
            Message::Text(t) => return t.as_str().to_owned(),
            Message::Binary(_) | Message::Ping(_) | Message::Pong(_) => {}
            m => panic!("unexpected {m:?}"),
        }
    }
}

#[test]
fn every_route_needs_the_token() {
    let (server, hub, _rx) = start();
    let r = get(&server, "GET / HTTP/1.1\r\nHost: x\r\n\r\n");
    assert!(r.starts_with("HTTP/1.1 401"), "{r}");
    let r = get(&server, "GET /?token=wrong HTTP/1.1\r\nHost: x\r\n\r\n");
    assert!(r.starts_with("HTTP/1.1 401"), "{r}");
    let r = get(&server, "GET /plate.jpg HTTP/1.1\r\n\r\n");
    assert!(r.starts_with("HTTP/1.1 401"), "{r}");
    let r = get(
        &server,
        &format!("GET /?token={TOKEN} HTTP/1.1\r\nHost: x\r\n\r\n"),
    );
    assert!(
        r.starts_with("HTTP/1.1 200") && r.contains("Choose a bite"),
        "{}",
        &r[..200.min(r.len())]
    );
    let r = get(
        &server,
        &format!("GET /plate.jpg?token={TOKEN} HTTP/1.1\r\n\r\n"),
    );
    assert!(r.starts_with("HTTP/1.1 503"), "no image yet: {r}");
    hub.set_image(vec![0xff, 0xd8, 0xff, 0xd9]);
    let r = get(
        &server,
        &format!("GET /plate.jpg?token={TOKEN} HTTP/1.1\r\n\r\n"),
    );
    assert!(
        r.starts_with("HTTP/1.1 200") && r.contains("image/jpeg"),
        "{r}"
    );
    assert!(hub.refused_unauthorized() >= 3);
    // A WebSocket without the token is refused before the upgrade.
    let stream = TcpStream::connect(server.addr).unwrap();
    let e = tungstenite::client(format!("ws://{}/ws", server.addr), stream).unwrap_err();
    assert!(e.to_string().contains("401"), "{e}");
}

#[test]
fn bad_requests_get_a_status_and_a_reason() {
    let (server, _hub, _rx) = start();
    let r = get(
        &server,
        "POST /?token=x HTTP/1.1\r\nContent-Length: 0\r\n\r\n",
    );
    assert!(r.starts_with("HTTP/1.1 405"), "{r}");
    let r = get(&server, "\u{1}\u{2} garbage\r\n\r\n");
    assert!(r.starts_with("HTTP/1.1 400"), "{r}");
    let r = get(
        &server,
        &format!("GET / HTTP/1.1\r\nX: {}\r\n\r\n", "a".repeat(20_000)),
    );
    assert!(r.starts_with("HTTP/1.1 431"), "{}", &r[..60.min(r.len())]);
    let r = get(
        &server,
        &format!("GET /../../etc/passwd?token={TOKEN} HTTP/1.1\r\n\r\n"),
    );
    assert!(r.starts_with("HTTP/1.1 404"), "{r}");
    let r = get(&server, "GET /healthz HTTP/1.1\r\n\r\n");
    assert!(r.starts_with("HTTP/1.1 200"), "{r}");
}

#[test]
fn screens_get_the_view_and_images_and_their_commands_reach_the_node() {
    let (server, hub, rx) = start();
    hub.set_view(r#"{"type":"state","version":1}"#.into());
    let mut a = ws(&server, TOKEN);
    assert_eq!(next_text(&mut a), r#"{"type":"state","version":1}"#);
    hub.set_image(vec![1, 2, 3]);
    let got = loop {
        if let Message::Binary(b) = a.read().unwrap() {
            break b.to_vec();
        }
    };
    assert_eq!(got, [1, 2, 3]);
    a.send(Message::text(r#"{"type":"acquire","item_id":"carrot_1"}"#))
        .unwrap();
    let (client, cmd) = rx.recv_timeout(Duration::from_secs(5)).unwrap();
    assert_eq!(
        cmd,
        Command::Acquire {
            item_id: "carrot_1".into()
        }
    );
    // A command the page does not know is answered to that screen, and goes nowhere.
    a.send(Message::text(r#"{"type":"move_arm","joint":3}"#))
        .unwrap();
    let t = next_text(&mut a);
    assert!(t.contains("refused") && t.contains("not a command"), "{t}");
    assert!(rx.recv_timeout(Duration::from_millis(300)).is_err());
    // A message for one screen reaches only it.
    let mut b = ws(&server, TOKEN);
    assert!(next_text(&mut b).contains("state"));
    assert!(hub.tell(client, r#"{"type":"refused","message":"for a"}"#.into()));
    assert!(next_text(&mut a).contains("for a"));
    hub.set_view(r#"{"type":"state","version":2}"#.into());
    assert!(
        next_text(&mut b).contains("\"version\":2"),
        "b got the new view, not a's message"
    );
    // Oversized messages close the screen instead of being read.
    b.send(Message::text("x".repeat(100_000))).unwrap();
    let deadline = Instant::now() + Duration::from_secs(5);
    let closed = loop {
        match b.read() {
            Err(_) | Ok(Message::Close(_)) => break true,
            Ok(_) if Instant::now() > deadline => break false,
            Ok(_) => {}
        }
    };
    assert!(closed);
}

#[test]
fn more_screens_than_the_limit_are_refused() {
    let (server, hub, _rx) = start();
    let screens: Vec<_> = (0..MAX_CLIENTS).map(|_| ws(&server, TOKEN)).collect();
    let deadline = Instant::now() + Duration::from_secs(5);
    while hub.clients() < MAX_CLIENTS && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(20));
    }
    let r = get(&server, &format!("GET /?token={TOKEN} HTTP/1.1\r\n\r\n"));
    assert!(r.starts_with("HTTP/1.1 503"), "{r}");
    drop(screens);
}
