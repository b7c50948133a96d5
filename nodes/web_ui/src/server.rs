//! The page's server, free of DDS: a listener thread (`web-accept`) and one thread per
//! connection (`web-client`, at most [`MAX_CLIENTS`] at once), sharing a [`Hub`] with the
//! node's loop.
//!
//! The hub holds the newest view (JSON) and the newest plate image (JPEG), each with a
//! sequence number: a screen's thread sends whatever is newer than what it sent last, so a
//! slow phone gets the newest image rather than a queue of old ones. Commands from screens
//! go to the node through a bounded channel; when it is full the screen is told so. A
//! message for one screen (a refusal) waits in that screen's own bounded queue.

use std::collections::{HashMap, VecDeque};
use std::io::ErrorKind;
use std::net::{TcpListener, TcpStream};
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::sync::mpsc::{SyncSender, TrySendError};
use std::sync::{Arc, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use tungstenite::protocol::{Role, WebSocket};
use tungstenite::{Bytes, Message};

use crate::http::{self, Route};
use crate::session::{refusal_json, ClientId, Command};

/// Screens served at once; more get 503.
pub const MAX_CLIENTS: usize = 8;
/// Messages kept for one screen (refusals); more are an error and close that screen.
const DIRECT_QUEUE: usize = 16;
/// The largest message a screen may send.
const MAX_MESSAGE: usize = 4096;

/// The page, embedded in the binary.
pub const PAGE: &str = include_str!("page.html");

#[derive(Default)]
struct HubState {
    view: (u64, Arc<String>),
    image: (u64, Bytes),
    direct: HashMap<ClientId, VecDeque<String>>,
}

/// What the node's loop and the screens' threads share.
#[derive(Default)]
pub struct Hub {
    state: Mutex<HubState>,
    next_client: AtomicU64,
    clients: AtomicUsize,
    refused_unauthorized: AtomicU64,
}

impl Hub {
    /// An empty hub.
    pub fn new() -> Arc<Self> {
        Arc::new(Self::default())
    }

    fn lock(&self) -> MutexGuard<'_, HubState> {
        // Every change under the lock is one assignment: a panic elsewhere leaves it whole.
        self.state
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
    }

    /// A new view for every screen.
    pub fn set_view(&self, json: String) {
        let mut st = self.lock();
        st.view = (st.view.0 + 1, Arc::new(json));
    }

    /// A new plate image (JPEG) for every screen.
    pub fn set_image(&self, jpeg: Vec<u8>) {
        let mut st = self.lock();
        st.image = (st.image.0 + 1, Bytes::from(jpeg));
    }

    /// The newest image, if any.
    pub fn image(&self) -> Option<Bytes> {
        let st = self.lock();
        (st.image.0 > 0).then(|| st.image.1.clone())
    }

    /// A message for screen `client` only. False when that screen is gone or its queue is
    /// full (it is then closed: it would have missed a message).
    pub fn tell(&self, client: ClientId, json: String) -> bool {
        let mut st = self.lock();
        match st.direct.get_mut(&client) {
            Some(q) if q.len() < DIRECT_QUEUE => {
                q.push_back(json);
                true
            }
            Some(_) => {
                st.direct.remove(&client);
                false
            }
            None => false,
        }
    }

    /// Screens connected now.
    pub fn clients(&self) -> usize {
        self.clients.load(Ordering::Relaxed)
    }

    /// Requests refused for a missing or wrong token so far.
    pub fn refused_unauthorized(&self) -> u64 {
        self.refused_unauthorized.load(Ordering::Relaxed)
    }
}

/// The running server; dropping it stops the listener (connections end with it).
pub struct Server {
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
    /// Where it listens.
    pub addr: std::net::SocketAddr,
}

impl Server {
    /// Serves on `listener` with `token`; commands go to `commands`.
    pub fn start(
        listener: TcpListener,
        hub: Arc<Hub>,
        token: String,
        commands: SyncSender<(ClientId, Command)>,
    ) -> std::io::Result<Self> {
        let addr = listener.local_addr()?;
        listener.set_nonblocking(true)?;
        let stop = Arc::new(AtomicBool::new(false));
        let flag = Arc::clone(&stop);
        let thread = std::thread::Builder::new()
            .name("web-accept".into())
            .spawn(move || accept_loop(&listener, &hub, &token, &commands, &flag))?;
        Ok(Self {
            stop,
            thread: Some(thread),
            addr,
        })
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

fn accept_loop(
    listener: &TcpListener,
    hub: &Arc<Hub>,
    token: &str,
    commands: &SyncSender<(ClientId, Command)>,
    stop: &Arc<AtomicBool>,
) {
    let mut workers: Vec<JoinHandle<()>> = Vec::new();
    while !stop.load(Ordering::Relaxed) {
        workers.retain(|w| !w.is_finished());
        match listener.accept() {
            Ok((mut stream, peer)) => {
                if stream.set_nonblocking(false).is_err() {
                    continue;
                }
                if workers.len() >= MAX_CLIENTS {
                    log::warn!(target: "feeding", "web: {peer} refused: {MAX_CLIENTS} connections already");
                    let _ = http::respond(
                        &mut stream,
                        "503 Service Unavailable",
                        "text/plain",
                        b"too many screens connected\n",
                    );
                    continue;
                }
                let (hub, token, commands, stop) = (
                    Arc::clone(hub),
                    token.to_owned(),
                    commands.clone(),
                    Arc::clone(stop),
                );
                match std::thread::Builder::new()
                    .name("web-client".into())
                    .spawn(move || connection(stream, &hub, &token, &commands, &stop))
                {
                    Ok(w) => workers.push(w),
                    Err(e) => log::error!(target: "feeding", "web: no thread for {peer}: {e}"),
                }
            }
            Err(e) if e.kind() == ErrorKind::WouldBlock => {
                std::thread::sleep(Duration::from_millis(20));
            }
            Err(e) => {
                log::error!(target: "feeding", "web: accept: {e}");
                std::thread::sleep(Duration::from_millis(200));
            }
        }
    }
    for w in workers {
        let _ = w.join();
    }
}

fn connection(
    mut stream: TcpStream,
    hub: &Arc<Hub>,
    token: &str,
    commands: &SyncSender<(ClientId, Command)>,
    stop: &AtomicBool,
) {
    let peer = stream
        .peer_addr()
        .map_or_else(|_| "?".to_owned(), |a| a.to_string());
    let _ = stream.set_read_timeout(Some(Duration::from_secs(5)));
    let _ = stream.set_write_timeout(Some(Duration::from_secs(5)));
    let req = match http::read_head(&mut stream) {
        Ok(r) => r,
        Err(e) => {
            if let Some(status) = e.status() {
                log::warn!(target: "feeding", "web: {peer}: {e}");
                let _ = http::respond(
                    &mut stream,
                    status,
                    "text/plain",
                    format!("{e}\n").as_bytes(),
                );
            }
            return;
        }
    };
    let r = match http::route(&req, token) {
        Route::Page => http::respond(
            &mut stream,
            "200 OK",
            "text/html; charset=utf-8",
            PAGE.as_bytes(),
        ),
        Route::Health => http::respond(&mut stream, "200 OK", "text/plain", b"ok\n"),
        Route::Plate => match hub.image() {
            Some(jpeg) => http::respond(&mut stream, "200 OK", "image/jpeg", &jpeg),
            None => http::respond(
                &mut stream,
                "503 Service Unavailable",
                "text/plain",
                b"no plate image yet\n",
            ),
        },
        Route::NotFound => {
            http::respond(&mut stream, "404 Not Found", "text/plain", b"not found\n")
        }
        Route::Unauthorized => {
            let n = hub.refused_unauthorized.fetch_add(1, Ordering::Relaxed);
            // One line for the first and then every 100th: a scan must not flood the log.
            if n.is_multiple_of(100) {
                log::warn!(target: "feeding", "web: {peer} asked for {} without the right token ({} refused so far)",
                    req.path, n + 1);
            }
            http::respond(
                &mut stream,
                "401 Unauthorized",
                "text/plain",
                b"this page needs the token from the robot's URL (?token=...)\n",
            )
        }
        Route::Socket => {
            if let Err(e) = http::websocket_accept(&mut stream, &req) {
                log::warn!(target: "feeding", "web: {peer}: handshake: {e}");
                return;
            }
            socket(stream, &peer, hub, commands, stop);
            Ok(())
        }
    };
    if let Err(e) = r {
        log::debug!(target: "feeding", "web: {peer}: {e}");
    }
}

fn socket(
    stream: TcpStream,
    peer: &str,
    hub: &Arc<Hub>,
    commands: &SyncSender<(ClientId, Command)>,
    stop: &AtomicBool,
) {
    let client = hub.next_client.fetch_add(1, Ordering::Relaxed) + 1;
    hub.clients.fetch_add(1, Ordering::Relaxed);
    hub.lock().direct.insert(client, VecDeque::new());
    log::info!(target: "feeding", "web: screen {client} connected from {peer}");
    let _ = stream.set_read_timeout(Some(Duration::from_millis(20)));
    let config = tungstenite::protocol::WebSocketConfig::default()
        .max_message_size(Some(MAX_MESSAGE))
        .max_frame_size(Some(MAX_MESSAGE));
    let mut ws = WebSocket::from_raw_socket(stream, Role::Server, Some(config));
    let why = serve_socket(&mut ws, client, hub, commands, stop);
    hub.lock().direct.remove(&client);
    hub.clients.fetch_sub(1, Ordering::Relaxed);
    let _ = ws.close(None);
    let _ = ws.flush();
    log::info!(target: "feeding", "web: screen {client} left: {why}");
}

fn serve_socket(
    ws: &mut WebSocket<TcpStream>,
    client: ClientId,
    hub: &Hub,
    commands: &SyncSender<(ClientId, Command)>,
    stop: &AtomicBool,
) -> String {
    let (mut sent_view, mut sent_image) = (0u64, 0u64);
    let mut last_ping = Instant::now();
    loop {
        if stop.load(Ordering::Relaxed) {
            return "server stopping".into();
        }
        match ws.read() {
            Ok(Message::Text(t)) => match serde_json::from_str::<Command>(t.as_str()) {
                Ok(cmd) => match commands.try_send((client, cmd)) {
                    Ok(()) => {}
                    Err(TrySendError::Full(_)) => {
                        hub.tell(
                            client,
                            refusal_json("the robot is busy with other requests: try again"),
                        );
                    }
                    Err(TrySendError::Disconnected(_)) => return "node stopping".into(),
                },
                Err(e) => {
                    log::warn!(target: "feeding", "web: screen {client}: bad command: {e}");
                    hub.tell(
                        client,
                        refusal_json(&format!("not a command this page knows: {e}")),
                    );
                }
            },
            Ok(Message::Close(_)) => return "closed by the screen".into(),
            Ok(_) => {}
            Err(tungstenite::Error::Io(e))
                if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut) => {}
            Err(tungstenite::Error::ConnectionClosed | tungstenite::Error::AlreadyClosed) => {
                return "connection closed".into();
            }
            Err(e) => return format!("{e}"),
        }
        let (view, image, direct) = {
            let mut st = hub.lock();
            let view = (st.view.0 > sent_view).then(|| (st.view.0, Arc::clone(&st.view.1)));
            let image = (st.image.0 > sent_image).then(|| (st.image.0, st.image.1.clone()));
            let direct: Vec<String> = match st.direct.get_mut(&client) {
                Some(q) => q.drain(..).collect(),
                None => return "its message queue overflowed".into(),
            };
            (view, image, direct)
        };
        // The view first: a refusal told with it refers to the state it shows.
        let mut out: Vec<Message> = Vec::new();
        if let Some((seq, v)) = view {
            sent_view = seq;
            out.push(Message::text(v.as_str()));
        }
        out.extend(direct.into_iter().map(Message::text));
        if let Some((seq, img)) = image {
            sent_image = seq;
            // Bytes: every screen shares the one encoded image, no copy per screen.
            out.push(Message::Binary(img));
        }
        if last_ping.elapsed() > Duration::from_secs(5) {
            last_ping = Instant::now();
            out.push(Message::Ping(Vec::new().into()));
        }
        for m in out {
            if let Err(e) = ws.send(m) {
                return format!("cannot send: {e}");
            }
        }
    }
}
