//! `skyfollow serve`: the embedded simulator behind AirSim's RPC API, so that
//! AirSim scripts and the official Python client fly in skyfollow's worlds.
//!
//! One thread per connection; all share one world behind a mutex.
//!
//! Time: when not paused, the world advances in real time (a clock thread
//! steps it every 10 ms by the wall time elapsed), as a real AirSim does.
//! `simPause(true)` freezes it; `simContinueForTime(s)` then advances exactly
//! `s` simulated seconds before answering and leaves the world paused, so
//! lock-step clients are deterministic and run faster than real time.
//! `simContinueForFrames(n)` advances `n` physics steps. `takeoff` is
//! executed at once (a kinematic climb), paused or not.
//!
//! Moves (`moveByVelocity*`, `rotateByYawRate`, `land`) are answered when the
//! motion ends (its duration passed in simulated time) or when another move
//! replaces it; the connection keeps serving other calls meanwhile, as the
//! `*Async` calls of the Python client expect.

mod args;
mod detect;
mod handlers;
mod images;
mod world;

pub use handlers::{EXTENSION_VERSION, METHODS, SERVER_VERSION};
pub use world::{Autopilot, VehicleView, PERSON_NAME, VEHICLE_NAME};

use crate::rpc::{encode_result_raw, Connection, Decoder, Limits, Message, RpcError};
use rmpv::Value;
use skyfollow_sim::{EmbeddedSim, SimError};
use std::net::{SocketAddr, TcpListener, TcpStream};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};
use world::ServedWorld;

/// Why the server could not start.
#[derive(Debug, thiserror::Error)]
pub enum ServeError {
    /// The address could not be bound (in use, not local, bad syntax).
    #[error("cannot listen on {addr}")]
    Bind {
        /// The address asked for.
        addr: String,
        /// Why binding failed.
        source: std::io::Error,
    },
    /// The embedded simulator could not reset the world for the seed.
    #[error(transparent)]
    Sim(#[from] SimError),
}

struct Shared {
    world: Mutex<ServedWorld>,
    stop: AtomicBool,
    limits: Limits,
}

impl Shared {
    fn lock(&self) -> MutexGuard<'_, ServedWorld> {
        // A handler that panicked leaves a usable world (every update is a
        // whole physics step): keep serving.
        self.world.lock().unwrap_or_else(|p| p.into_inner())
    }
}

/// A bound server, not yet serving.
pub struct Server {
    listener: TcpListener,
    shared: Arc<Shared>,
}

/// A running server; stops (and joins its threads) when dropped.
pub struct ServerHandle {
    addr: SocketAddr,
    shared: Arc<Shared>,
    threads: Vec<JoinHandle<()>>,
}

impl Server {
    /// Binds `addr` (use port 0 for an ephemeral port) and resets `sim` for
    /// `seed`; AirSim's `reset` repeats that episode.
    pub fn bind(sim: EmbeddedSim, seed: u64, addr: &str) -> Result<Server, ServeError> {
        let listener = TcpListener::bind(addr).map_err(|source| ServeError::Bind {
            addr: addr.to_string(),
            source,
        })?;
        let world = ServedWorld::new(sim, seed)?;
        Ok(Server {
            listener,
            shared: Arc::new(Shared {
                world: Mutex::new(world),
                stop: AtomicBool::new(false),
                limits: Limits::default(),
            }),
        })
    }

    /// The address the server listens on (the port chosen by the OS when bound
    /// to port 0).
    pub fn local_addr(&self) -> SocketAddr {
        self.listener
            .local_addr()
            .expect("a bound listener has an address")
    }

    /// Switches skyfollow's extension methods off, so that clients see a
    /// plain AirSim server (tests of the generic client path use this).
    pub fn without_extensions(self) -> Self {
        self.shared.lock().extensions = false;
        self
    }

    /// Puts a flight controller on the vehicle (`serve --mavlink`); it is
    /// reset with the world at once, and at every reset after.
    pub fn with_autopilot(self, autopilot: Box<dyn Autopilot>) -> Self {
        let mut autopilot = autopilot;
        let mut w = self.shared.lock();
        // The world was reset at bind: the autopilot starts from that state.
        autopilot.reset(&VehicleView {
            sim: &w.sim,
            origin: w.origin,
        });
        w.autopilot = Some(autopilot);
        drop(w);
        self
    }

    /// Starts paused (as after `simPause(true)`) instead of in real time.
    pub fn start_paused(self, paused: bool) -> Self {
        self.shared.lock().paused = paused;
        self
    }

    /// Serves in background threads.
    pub fn spawn(self) -> ServerHandle {
        let addr = self.local_addr();
        let shared = self.shared.clone();
        let clock = {
            let shared = shared.clone();
            std::thread::spawn(move || run_clock(&shared))
        };
        let accept = {
            let shared = shared.clone();
            std::thread::spawn(move || accept_loop(self.listener, &shared))
        };
        ServerHandle {
            addr,
            shared,
            threads: vec![clock, accept],
        }
    }

    /// Serves until the process ends.
    pub fn run(self) {
        let mut handle = self.spawn();
        for t in std::mem::take(&mut handle.threads) {
            let _ = t.join();
        }
    }
}

impl ServerHandle {
    /// The address the running server listens on.
    pub fn local_addr(&self) -> SocketAddr {
        self.addr
    }

    /// Stops accepting, closes connections, joins the threads.
    pub fn stop(mut self) {
        self.shutdown();
    }

    fn shutdown(&mut self) {
        self.shared.stop.store(true, Ordering::SeqCst);
        // Wake the blocking accept.
        let _ = TcpStream::connect_timeout(&self.addr, Duration::from_secs(1));
        for t in self.threads.drain(..) {
            let _ = t.join();
        }
    }
}

impl Drop for ServerHandle {
    fn drop(&mut self) {
        self.shutdown();
    }
}

/// Advances the world in real time while it is not paused.
fn run_clock(shared: &Shared) {
    let tick = Duration::from_millis(10);
    let mut last = Instant::now();
    while !shared.stop.load(Ordering::SeqCst) {
        std::thread::sleep(tick);
        let now = Instant::now();
        let elapsed = now.duration_since(last).as_secs_f64().min(0.1);
        last = now;
        let mut w = shared.lock();
        if !w.paused {
            w.advance(elapsed);
        }
    }
}

fn accept_loop(listener: TcpListener, shared: &Arc<Shared>) {
    let mut connections = Vec::new();
    for stream in listener.incoming() {
        if shared.stop.load(Ordering::SeqCst) {
            break;
        }
        let Ok(stream) = stream else { continue };
        let shared = shared.clone();
        connections.push(std::thread::spawn(move || {
            serve_connection(stream, &shared)
        }));
        connections.retain(|t: &JoinHandle<()>| !t.is_finished());
    }
    for t in connections {
        let _ = t.join();
    }
}

/// A reply held back until its motion ends.
struct Deferred {
    id: u32,
    motion: u64,
    result: Vec<u8>,
}

fn error_response(id: Option<u32>, message: String) -> Message {
    Message::Response {
        id,
        error: Value::from(message),
        result: Value::Nil,
    }
}

/// What one received message (or decoding failure) calls for.
enum Reply {
    /// Nothing to send (a notify, a stray response, no message yet).
    Nothing,
    /// These bytes, now.
    Now(Vec<u8>),
    /// An answer held until its motion ends.
    Later(Deferred),
    /// The peer closed the connection.
    Closed,
    /// The stream cannot be resynchronised: these bytes say why, then close.
    Fail(Vec<u8>),
}

fn encoded(message: &Message) -> Vec<u8> {
    let mut out = Vec::new();
    message.encode(&mut out);
    out
}

/// The server's answer to what the decoder produced: the one place that
/// maps messages to replies, for sockets ([`serve_connection`]) and for
/// [`Session`] alike.
fn reply(world: &mut ServedWorld, received: Result<Message, RpcError>) -> Reply {
    match received {
        Ok(Message::Request { id, method, params }) => {
            match handlers::handle(world, &method, params) {
                Ok(a) => match a.after_motion {
                    Some(motion) => Reply::Later(Deferred {
                        id,
                        motion,
                        result: a.result,
                    }),
                    None => {
                        let mut out = Vec::new();
                        encode_result_raw(id, &a.result, &mut out);
                        Reply::Now(out)
                    }
                },
                Err(message) => Reply::Now(encoded(&error_response(Some(id), message))),
            }
        }
        Ok(Message::Notify { method, params }) => {
            // No reply, by definition; errors are dropped.
            let _ = handlers::handle(world, &method, params);
            Reply::Nothing
        }
        Ok(Message::Response { .. }) => Reply::Nothing,
        Err(RpcError::InvalidMessage { id, detail }) => {
            Reply::Now(encoded(&error_response(id, detail)))
        }
        Err(RpcError::Closed(_)) => Reply::Closed,
        Err(e) => Reply::Fail(encoded(&error_response(None, e.to_string()))),
    }
}

/// Removes the held answers whose motions have ended, encoded, in order.
fn finished(world: &ServedWorld, deferred: &mut Vec<Deferred>) -> Vec<Vec<u8>> {
    let (done, wait): (Vec<_>, Vec<_>) = deferred
        .drain(..)
        .partition(|d| world.motion_done(d.motion));
    *deferred = wait;
    done.into_iter()
        .map(|d| {
            let mut out = Vec::new();
            encode_result_raw(d.id, &d.result, &mut out);
            out
        })
        .collect()
}

fn serve_connection(stream: TcpStream, shared: &Shared) {
    let mut conn = Connection::new(stream, shared.limits);
    let mut deferred: Vec<Deferred> = Vec::new();
    while !shared.stop.load(Ordering::SeqCst) {
        let wait = if deferred.is_empty() {
            Duration::from_millis(100)
        } else {
            Duration::from_millis(2)
        };
        let received = match conn.recv(Some(wait)) {
            Ok(None) => None,
            Ok(Some(m)) => Some(Ok(m)),
            Err(e) => Some(Err(e)),
        };
        if let Some(received) = received {
            let sent = match reply(&mut shared.lock(), received) {
                Reply::Nothing => Ok(()),
                Reply::Now(bytes) => conn.send_bytes(&bytes),
                Reply::Later(d) => {
                    deferred.push(d);
                    Ok(())
                }
                Reply::Closed => break,
                Reply::Fail(bytes) => {
                    let _ = conn.send_bytes(&bytes);
                    conn.shutdown();
                    break;
                }
            };
            if sent.is_err() {
                break;
            }
        }
        if !deferred.is_empty() {
            let done = finished(&shared.lock(), &mut deferred);
            for bytes in done {
                if conn.send_bytes(&bytes).is_err() {
                    return;
                }
            }
        }
    }
}

/// One connection's handling without a socket: the bytes a client sends in,
/// the bytes `skyfollow serve` answers out, through the same decoder,
/// limits and handlers. No clock runs: the world advances only when a
/// request advances it (`simContinueForTime`), as a paused server's does.
/// For fuzzing the server (fuzz/) and for tests that need exact bytes.
pub struct Session {
    world: ServedWorld,
    decoder: Decoder,
    deferred: Vec<Deferred>,
    closed: bool,
}

impl Session {
    /// A session on `sim` reset for `seed`, paused.
    pub fn new(sim: EmbeddedSim, seed: u64) -> Result<Session, ServeError> {
        let mut world = ServedWorld::new(sim, seed)?;
        world.paused = true;
        Ok(Session {
            world,
            decoder: Decoder::new(Limits::default()),
            deferred: Vec::new(),
            closed: false,
        })
    }

    /// Feeds bytes as one read from the socket; returns what the server
    /// sends in answer (nothing more once the stream has failed).
    pub fn feed(&mut self, bytes: &[u8]) -> Vec<u8> {
        let mut out = Vec::new();
        if self.closed {
            return out;
        }
        self.decoder.feed(bytes);
        loop {
            let received = match self.decoder.next_message() {
                Ok(None) => break,
                Ok(Some(m)) => Ok(m),
                Err(e) => Err(e),
            };
            match reply(&mut self.world, received) {
                Reply::Nothing | Reply::Closed => {}
                Reply::Now(bytes) => out.extend_from_slice(&bytes),
                Reply::Later(d) => self.deferred.push(d),
                Reply::Fail(bytes) => {
                    out.extend_from_slice(&bytes);
                    self.closed = true;
                    return out;
                }
            }
            for bytes in finished(&self.world, &mut self.deferred) {
                out.extend_from_slice(&bytes);
            }
        }
        out
    }

    /// Whether the stream failed (the server would have closed it).
    pub fn is_closed(&self) -> bool {
        self.closed
    }
}

#[cfg(test)]
mod tests;
