//! `fly`'s end of the MAVLink link: a reader thread that keeps the
//! autopilot's latest telemetry, command acknowledgements waited for by
//! command, and the flight clock every timeout is measured on.

use crate::wire::{msg, Conn, Sender};
use mavlink::dialects::common::MavMessage;
use mavlink::{MavConnection, MavHeader};
use msg::{MavCmd, MavLandedState, MavModeFlag, MavResult};
use std::collections::VecDeque;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::Instant;

/// The clock of a flight, seconds: the wall clock, or in lock-step the
/// simulated seconds `fly` has advanced the served world by (so that
/// heartbeat and command timeouts mean the same in both).
#[derive(Clone, Debug)]
pub struct FlightClock {
    start: Instant,
    lockstep: Option<Arc<AtomicU64>>,
}

impl FlightClock {
    /// The wall clock.
    pub fn real() -> Self {
        Self {
            start: Instant::now(),
            lockstep: None,
        }
    }

    /// A clock that moves only by [`FlightClock::advance`].
    pub fn lockstep() -> Self {
        Self {
            start: Instant::now(),
            lockstep: Some(Arc::new(AtomicU64::new(0f64.to_bits()))),
        }
    }

    /// Whether this is a lock-step clock.
    pub fn is_lockstep(&self) -> bool {
        self.lockstep.is_some()
    }

    /// Seconds since the flight began.
    pub fn now(&self) -> f64 {
        match &self.lockstep {
            Some(t) => f64::from_bits(t.load(Ordering::SeqCst)),
            None => self.start.elapsed().as_secs_f64(),
        }
    }

    /// Lock-step: the world has advanced `dt` seconds.
    pub fn advance(&self, dt: f64) {
        if let Some(t) = &self.lockstep {
            let now = f64::from_bits(t.load(Ordering::SeqCst)) + dt;
            t.store(now.to_bits(), Ordering::SeqCst);
        }
    }
}

/// What the autopilot last said, with flight-clock time stamps.
#[derive(Clone, Debug, Default)]
pub struct Telemetry {
    /// The last heartbeat of the autopilot.
    pub heartbeat_at: Option<f64>,
    /// Armed, per the heartbeat.
    pub armed: bool,
    /// The heartbeat's `custom_mode`.
    pub custom_mode: u32,
    /// The last `LOCAL_POSITION_NED`: time, position, velocity.
    pub position_at: Option<f64>,
    /// Local NED position, m.
    pub position: [f32; 3],
    /// Local NED velocity, m/s.
    pub velocity: [f32; 3],
    /// Heading from `ATTITUDE`, rad.
    pub yaw: f32,
    /// `EXTENDED_SYS_STATE`'s landed state, once heard.
    pub landed_state: Option<MavLandedState>,
    /// Acknowledgements not yet claimed.
    pub acks: VecDeque<(MavCmd, MavResult)>,
    /// Messages that failed to parse (bad CRC, unknown id).
    pub bad_packets: u64,
}

impl Telemetry {
    /// Height above the local origin, m.
    pub fn altitude(&self) -> f32 {
        -self.position[2]
    }

    /// Whether the autopilot reports being in the air.
    pub fn in_air(&self) -> bool {
        matches!(
            self.landed_state,
            Some(MavLandedState::MAV_LANDED_STATE_IN_AIR)
        )
    }
}

/// The link to one autopilot.
pub struct Link {
    sender: Sender,
    telemetry: Arc<Mutex<Telemetry>>,
    stop: Arc<AtomicBool>,
    target: (u8, u8),
    /// Lock-step: no reader thread; [`Link::sync`] reads the socket in the
    /// caller's thread and stamps what it read with the clock's time.
    inline: Option<(Conn, FlightClock)>,
}

impl Link {
    /// Starts reading `conn`: messages of system `target.0` update the
    /// telemetry (heartbeats only from component `target.1`). On a real
    /// clock a reader thread reads as packets arrive; on a lock-step clock
    /// nothing reads until [`Link::sync`].
    pub fn start(conn: Conn, me: (u8, u8), target: (u8, u8), clock: FlightClock) -> Self {
        let telemetry = Arc::new(Mutex::new(Telemetry::default()));
        let stop = Arc::new(AtomicBool::new(false));
        let inline = if clock.is_lockstep() {
            Some((conn.clone(), clock))
        } else {
            let (conn, telemetry, stop) = (conn.clone(), telemetry.clone(), stop.clone());
            std::thread::spawn(move || read_loop(&conn, &telemetry, &stop, target, &clock));
            None
        };
        Self {
            sender: Sender::new(conn, me.0, me.1),
            telemetry,
            stop,
            target,
            inline,
        }
    }

    /// Lock-step: reads everything in the socket now, in this thread, each
    /// message stamped with the clock's time (a real clock's reader thread
    /// needs nothing). Lock-step calls it after each step of the world: the
    /// vehicle's packets of that step are in the socket by then (loopback
    /// delivers at send, before the server answers `simContinueForTime`), so
    /// what `fly` knows after a step, and when it learnt it, does not depend
    /// on how the threads are scheduled. (A reader thread here made runs
    /// differ: a heartbeat read during the step was stamped with the step's
    /// start or its end depending on the scheduler, which moved a flight's
    /// arming by a whole heartbeat period, docs/flying.md.)
    pub fn sync(&self) {
        let Some((conn, clock)) = &self.inline else {
            return;
        };
        // Bounded, so that a flood cannot stall the flight.
        for _ in 0..100_000 {
            match conn.try_recv() {
                Ok((header, m)) => {
                    let mut t = self.telemetry();
                    absorb(&mut t, self.target, clock.now(), &header, m);
                }
                Err(mavlink::error::MessageReadError::Parse(_)) => {
                    self.telemetry().bad_packets += 1
                }
                Err(mavlink::error::MessageReadError::Io(_)) => break,
            }
        }
    }

    /// The latest telemetry.
    pub fn telemetry(&self) -> MutexGuard<'_, Telemetry> {
        self.telemetry.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// Sends a message.
    pub fn send(&self, m: &MavMessage) -> Result<(), String> {
        self.sender.send(m)
    }

    /// skyfollow's heartbeat: an onboard controller, no autopilot of its own.
    pub fn send_heartbeat(&self) -> Result<(), String> {
        self.send(&MavMessage::HEARTBEAT(msg::HEARTBEAT_DATA {
            custom_mode: 0,
            mavtype: msg::MavType::MAV_TYPE_ONBOARD_CONTROLLER,
            autopilot: msg::MavAutopilot::MAV_AUTOPILOT_INVALID,
            base_mode: MavModeFlag::empty(),
            system_status: msg::MavState::MAV_STATE_ACTIVE,
            mavlink_version: 3,
        }))
    }

    /// A COMMAND_LONG to the autopilot (`confirmation` counts resends).
    pub fn send_command(
        &self,
        command: MavCmd,
        p: [f32; 7],
        confirmation: u8,
    ) -> Result<(), String> {
        self.send(&MavMessage::COMMAND_LONG(msg::COMMAND_LONG_DATA {
            param1: p[0],
            param2: p[1],
            param3: p[2],
            param4: p[3],
            param5: p[4],
            param6: p[5],
            param7: p[6],
            command,
            target_system: self.target.0,
            target_component: self.target.1,
            confirmation,
        }))
    }

    /// Takes the first unclaimed acknowledgement of `command`.
    pub fn take_ack(&self, command: MavCmd) -> Option<MavResult> {
        let mut t = self.telemetry();
        let i = t.acks.iter().position(|(c, _)| *c == command)?;
        t.acks.remove(i).map(|(_, r)| r)
    }

    /// Forgets unclaimed acknowledgements of `command` (before a new send).
    pub fn clear_acks(&self, command: MavCmd) {
        self.telemetry().acks.retain(|(c, _)| *c != command);
    }
}

impl Drop for Link {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::SeqCst);
    }
}

fn read_loop(
    conn: &Conn,
    telemetry: &Mutex<Telemetry>,
    stop: &AtomicBool,
    target: (u8, u8),
    clock: &FlightClock,
) {
    while !stop.load(Ordering::SeqCst) {
        let received = conn.try_recv();
        let (header, m) = match received {
            Ok(x) => x,
            Err(mavlink::error::MessageReadError::Parse(_)) => {
                telemetry
                    .lock()
                    .unwrap_or_else(|p| p.into_inner())
                    .bad_packets += 1;
                continue;
            }
            Err(mavlink::error::MessageReadError::Io(e)) => {
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                ) {
                    // Nothing there: poll again soon (0.5 ms keeps the
                    // reader cheap and the latency far below the setpoint
                    // period).
                    std::thread::sleep(std::time::Duration::from_micros(500));
                    continue;
                }
                // A refused UDP send (no peer yet) or a closed TCP stream:
                // wait and read again; silence is what the heartbeat
                // timeout watches.
                std::thread::sleep(std::time::Duration::from_millis(20));
                continue;
            }
        };
        let now = clock.now();
        let mut t = telemetry.lock().unwrap_or_else(|p| p.into_inner());
        absorb(&mut t, target, now, &header, m);
    }
}

/// Takes one message of the autopilot (system `target.0`; heartbeats only
/// from component `target.1`) into the telemetry, stamped `now`.
fn absorb(t: &mut Telemetry, target: (u8, u8), now: f64, header: &MavHeader, m: MavMessage) {
    if header.system_id != target.0 as u32 {
        return;
    }
    match m {
        MavMessage::HEARTBEAT(h)
            if header.component_id == target.1
                && h.autopilot != msg::MavAutopilot::MAV_AUTOPILOT_INVALID =>
        {
            t.heartbeat_at = Some(now);
            t.armed = h
                .base_mode
                .contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED);
            t.custom_mode = h.custom_mode;
        }
        MavMessage::LOCAL_POSITION_NED(p) => {
            let v = [p.x, p.y, p.z, p.vx, p.vy, p.vz];
            if v.iter().all(|x| x.is_finite()) {
                t.position_at = Some(now);
                t.position = [p.x, p.y, p.z];
                t.velocity = [p.vx, p.vy, p.vz];
            }
        }
        MavMessage::ATTITUDE(a) if a.yaw.is_finite() => t.yaw = a.yaw,
        MavMessage::EXTENDED_SYS_STATE(s) => t.landed_state = Some(s.landed_state),
        MavMessage::COMMAND_ACK(a) => {
            t.acks.push_back((a.command, a.result));
            // Unclaimed acks of old commands must not pile up.
            while t.acks.len() > 64 {
                t.acks.pop_front();
            }
        }
        _ => {}
    }
}
