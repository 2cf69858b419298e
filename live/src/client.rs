//! One viewer's connection: the WebSocket handshake, its requests and its subscriptions, and
//! what is sent to it. Every socket is non-blocking: the live view's one thread serves all
//! viewers, and a viewer that reads slowly fills only its own bounded buffer.

use crate::protocol::{
    self, choose_subprotocol, parse_client, ClientOp, StatusLevel, Subscription, SUBPROTOCOL,
};
use std::io::ErrorKind;
use std::net::{SocketAddr, TcpStream};
use std::time::{Duration, Instant};
use tungstenite::handshake::server::{Callback, ErrorResponse, Request, Response, ServerHandshake};
use tungstenite::handshake::{HandshakeError, MidHandshake};
use tungstenite::http::{header::SEC_WEBSOCKET_PROTOCOL, HeaderValue, StatusCode};
use tungstenite::protocol::WebSocketConfig;
use tungstenite::{Error as WsError, Message, WebSocket};

/// A connection that has not completed its handshake by then is dropped.
const HANDSHAKE_TIMEOUT: Duration = Duration::from_secs(5);
/// Requests read from one viewer per round, so a flooding one cannot hold the thread.
const MAX_READS_PER_ROUND: usize = 64;
/// The largest request a viewer may send: requests are a few hundred bytes.
const MAX_REQUEST_BYTES: usize = 64 << 10;
/// Subscriptions one viewer may hold: a few per channel is already more than any panel
/// layout asks for.
const MAX_SUBSCRIPTIONS: usize = 256;

/// Answers the handshake with the protocol's subprotocol, or refuses it.
struct Negotiate;

impl Callback for Negotiate {
    fn on_request(
        self,
        request: &Request,
        mut response: Response,
    ) -> Result<Response, ErrorResponse> {
        let offered = request
            .headers()
            .get_all(SEC_WEBSOCKET_PROTOCOL)
            .iter()
            .filter_map(|v| v.to_str().ok());
        match choose_subprotocol(offered) {
            Some(chosen) => {
                response
                    .headers_mut()
                    .insert(SEC_WEBSOCKET_PROTOCOL, HeaderValue::from_static(chosen));
                Ok(response)
            }
            None => {
                let mut refusal = ErrorResponse::new(Some(format!(
                    "a Foxglove WebSocket server: offer the subprotocol {SUBPROTOCOL}\n"
                )));
                *refusal.status_mut() = StatusCode::BAD_REQUEST;
                Err(refusal)
            }
        }
    }
}

enum State {
    Handshake {
        mid: Box<MidHandshake<ServerHandshake<TcpStream, Negotiate>>>,
        since: Instant,
    },
    Open(Box<WebSocket<TcpStream>>),
    Closed,
}

/// What one round of reading a viewer brought.
#[derive(Debug, Default)]
pub(crate) struct Requests {
    /// Subscriptions made this round, to be sent the latest message of their channel.
    pub subscribed: Vec<Subscription>,
}

pub(crate) struct Client {
    peer: SocketAddr,
    state: State,
    subscriptions: Vec<Subscription>,
    pub sent: u64,
    pub dropped: u64,
}

impl Client {
    /// Starts the handshake on an accepted connection; the buffer bounds what may wait to be
    /// sent to this viewer.
    pub fn start(stream: TcpStream, peer: SocketAddr, buffer_bytes: usize) -> Self {
        let state = match configure(&stream) {
            Ok(()) => {
                // Written to the socket at once (no write batching): the round flushes anyway.
                let config = WebSocketConfig::default()
                    .write_buffer_size(0)
                    .max_write_buffer_size(buffer_bytes)
                    .max_message_size(Some(MAX_REQUEST_BYTES))
                    .max_frame_size(Some(MAX_REQUEST_BYTES));
                let mid = ServerHandshake::start(stream, Negotiate, Some(config));
                State::Handshake {
                    mid: Box::new(mid),
                    since: Instant::now(),
                }
            }
            Err(e) => {
                tracing::debug!("viewer {peer}: cannot set up the socket: {e}");
                State::Closed
            }
        };
        Self {
            peer,
            state,
            subscriptions: Vec::new(),
            sent: 0,
            dropped: 0,
        }
    }

    pub fn peer(&self) -> SocketAddr {
        self.peer
    }

    pub fn is_closed(&self) -> bool {
        matches!(self.state, State::Closed)
    }

    /// Continues the handshake; true when it completed in this call.
    pub fn advance_handshake(&mut self) -> bool {
        let State::Handshake { since, .. } = &self.state else {
            return false;
        };
        let since = *since;
        let State::Handshake { mid, .. } = std::mem::replace(&mut self.state, State::Closed) else {
            unreachable!("matched above");
        };
        match mid.handshake() {
            Ok(ws) => {
                self.state = State::Open(Box::new(ws));
                true
            }
            Err(HandshakeError::Interrupted(mid)) if since.elapsed() < HANDSHAKE_TIMEOUT => {
                self.state = State::Handshake {
                    mid: Box::new(mid),
                    since,
                };
                false
            }
            Err(HandshakeError::Interrupted(_)) => {
                tracing::debug!(
                    "viewer {}: no handshake within {HANDSHAKE_TIMEOUT:?}",
                    self.peer
                );
                false
            }
            Err(HandshakeError::Failure(e)) => {
                tracing::debug!("viewer {}: handshake failed: {e}", self.peer);
                false
            }
        }
    }

    /// Reads what the viewer sent and applies it; `advertised` says whether a channel id
    /// exists. Requests it cannot serve are answered with a `status` message.
    pub fn read_requests(&mut self, advertised: impl Fn(u32) -> bool) -> Requests {
        let mut requests = Requests::default();
        for _ in 0..MAX_READS_PER_ROUND {
            let State::Open(ws) = &mut self.state else {
                break;
            };
            match ws.read() {
                Ok(Message::Text(text)) => match parse_client(text.as_str()) {
                    Ok(op) => self.apply(op, &advertised, &mut requests),
                    Err(e) => self.status(StatusLevel::Error, &e.to_string()),
                },
                Ok(Message::Binary(_)) => self.status(
                    StatusLevel::Error,
                    "binary requests (publishing, service calls) are not supported: this server only publishes",
                ),
                // Pings are answered by the library; a close is answered and ends the
                // connection on the next read.
                Ok(_) => {}
                Err(WsError::Io(e)) if e.kind() == ErrorKind::WouldBlock => break,
                Err(e) => self.lost(&e),
            }
        }
        requests
    }

    fn apply(&mut self, op: ClientOp, advertised: &impl Fn(u32) -> bool, out: &mut Requests) {
        match op {
            ClientOp::Subscribe(subscriptions) => {
                for s in subscriptions {
                    if !advertised(s.channel_id) {
                        let msg = format!("subscription {}: no channel {}", s.id, s.channel_id);
                        self.status(StatusLevel::Warning, &msg);
                    } else if self.subscriptions.iter().any(|t| t.id == s.id) {
                        let msg = format!("subscription id {} is already in use", s.id);
                        self.status(StatusLevel::Error, &msg);
                    } else if self.subscriptions.len() >= MAX_SUBSCRIPTIONS {
                        let msg = format!(
                            "subscription {}: a viewer may hold {MAX_SUBSCRIPTIONS} subscriptions",
                            s.id
                        );
                        self.status(StatusLevel::Error, &msg);
                    } else {
                        self.subscriptions.push(s);
                        out.subscribed.push(s);
                    }
                }
            }
            ClientOp::Unsubscribe(ids) => {
                for id in ids {
                    let before = self.subscriptions.len();
                    self.subscriptions.retain(|s| s.id != id);
                    if self.subscriptions.len() == before {
                        let msg = format!("unsubscribe: no subscription {id}");
                        self.status(StatusLevel::Warning, &msg);
                    }
                }
            }
            ClientOp::Unsupported(op) => {
                let msg = format!("'{op}' is not supported: this server only publishes");
                self.status(StatusLevel::Warning, &msg);
            }
        }
    }

    /// Whether any of this viewer's subscriptions is on `channel_id`.
    pub fn wants(&self, channel_id: u32) -> bool {
        self.subscriptions
            .iter()
            .any(|s| s.channel_id == channel_id)
    }

    /// Sends a text message (protocol JSON).
    pub fn send_text(&mut self, text: &str) {
        self.write(Message::text(text));
    }

    fn status(&mut self, level: StatusLevel, message: &str) {
        tracing::debug!("viewer {}: {message}", self.peer);
        self.send_text(&protocol::status(level, message));
    }

    /// Sends `payload` to every subscription of this viewer on `channel_id`.
    pub fn send_data(&mut self, channel_id: u32, log_time_ns: u64, payload: &[u8]) {
        for i in 0..self.subscriptions.len() {
            let s = self.subscriptions[i];
            if s.channel_id == channel_id {
                self.send_to(s.id, log_time_ns, payload);
            }
        }
    }

    /// Sends `payload` to one subscription.
    pub fn send_to(&mut self, subscription_id: u32, log_time_ns: u64, payload: &[u8]) {
        let frame = protocol::message_data(subscription_id, log_time_ns, payload);
        self.write(Message::binary(frame));
    }

    fn write(&mut self, message: Message) {
        let State::Open(ws) = &mut self.state else {
            return;
        };
        match ws.write(message) {
            Ok(()) => self.sent += 1,
            // Queued: the socket takes it when the viewer reads.
            Err(WsError::Io(e)) if e.kind() == ErrorKind::WouldBlock => self.sent += 1,
            // The viewer does not keep up: this message is lost to it, nothing waits.
            Err(WsError::WriteBufferFull(_)) => self.dropped += 1,
            Err(e) => self.lost(&e),
        }
    }

    /// Pushes what is queued to the socket, as far as it takes it.
    pub fn flush(&mut self) {
        if let State::Open(ws) = &mut self.state {
            match ws.flush() {
                Ok(()) => {}
                Err(WsError::Io(e)) if e.kind() == ErrorKind::WouldBlock => {}
                Err(e) => self.lost(&e),
            }
        }
    }

    /// Says goodbye (the server stops).
    pub fn close(&mut self) {
        if let State::Open(ws) = &mut self.state {
            let _ = ws.close(None);
            let _ = ws.flush();
        }
        self.state = State::Closed;
    }

    fn lost(&mut self, why: &WsError) {
        match why {
            WsError::ConnectionClosed | WsError::AlreadyClosed => {}
            e => tracing::debug!("viewer {}: connection lost: {e}", self.peer),
        }
        self.state = State::Closed;
    }
}

fn configure(stream: &TcpStream) -> std::io::Result<()> {
    // An accepted socket does not inherit the listener's non-blocking mode.
    stream.set_nonblocking(true)?;
    stream.set_nodelay(true)
}
