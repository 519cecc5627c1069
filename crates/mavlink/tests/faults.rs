//! `fly` against the emulated vehicle (`serve --mavlink`'s) on loopback,
//! with faults injected: each fault must end in its documented safe state,
//! checked on the vehicle's side. Flights without the proxy run lock-step
//! (simulated time, exact); through the proxy, whose drops and delays are
//! wall time, world and flight run in real time as with SITL. No
//! assertion is on a duration.

use skyfollow_airsim::{AirSimClient, AirSimConfig, AirSimSim, Server, ServerHandle};
use skyfollow_mavlink::proxy::{Faults, Proxy};
use skyfollow_mavlink::{
    fly_episode, wire, Camera, FailsafeAction, Fault, FlightClock, FlightEnd, FlightOutcome,
    FlyConfig, Link, MavlinkFlight, Vehicle, VehicleParams, VehicleStatus,
};
use skyfollow_sim::{CameraSpec, EmbeddedSim, Frame, ImageType, SimConfig, SimError, SimResult};
use skyfollow_task::policy::ServoConfig;
use skyfollow_task::{
    DetectError, Detection, Detector, FollowEnv, GroundTruthConfig, GroundTruthDetector,
    Observation, Policy, ServoPolicy, StepInfo, TaskConfig,
};
use std::net::UdpSocket;
use std::sync::{Arc, Mutex};

/// A served world with the emulated vehicle, and `fly`'s end of the link.
struct Rig {
    server: ServerHandle,
    status: Arc<Mutex<VehicleStatus>>,
    proxy: Option<Arc<Proxy>>,
    fly_socket: Option<UdpSocket>,
    /// Lock-step (no proxy) or real time (through the proxy).
    lockstep: bool,
}

/// The world of the flights: big enough that the servo follows for a
/// while without meeting a wall or the person turning back.
const WORLD: &str = "simple";

/// A rig; with `faults`, the link runs through the proxy, faulty from the
/// vehicle's first packet on.
fn rig(params: VehicleParams, faults: Option<Faults>) -> Rig {
    let with_proxy = faults.is_some();
    let fly_socket = UdpSocket::bind("127.0.0.1:0").unwrap();
    let fly_addr = fly_socket.local_addr().unwrap();
    let proxy = faults.map(|f| {
        let p = Proxy::start(fly_addr, 7).unwrap();
        p.set(f);
        Arc::new(p)
    });
    let to = proxy.as_ref().map_or(fly_addr, |p| p.vehicle_side());
    let vehicle_socket = UdpSocket::bind("127.0.0.1:0").unwrap();
    vehicle_socket.connect(to).unwrap();
    let vehicle = Vehicle::new(
        wire::open_udp(vehicle_socket, false).unwrap(),
        VehicleParams {
            log: false,
            takeoff_altitude_m: 1.5,
            ..params
        },
    );
    let status = vehicle.status();
    let sim = EmbeddedSim::load(WORLD, SimConfig::default()).unwrap();
    let server = Server::bind(sim, 3, "127.0.0.1:0")
        .unwrap()
        .start_paused(!with_proxy)
        .with_autopilot(Box::new(vehicle))
        .spawn();
    Rig {
        server,
        status,
        proxy,
        fly_socket: Some(fly_socket),
        lockstep: !with_proxy,
    }
}

fn px4() -> VehicleParams {
    VehicleParams::new(skyfollow_mavlink::Flavour::Px4)
}

impl Rig {
    fn camera(&self) -> AirSimSim {
        AirSimSim::connect(&AirSimConfig {
            call_timeout_s: 30.0,
            lock_step: self.lockstep,
            ..AirSimConfig::at(&self.server.local_addr().to_string())
        })
        .unwrap()
    }

    /// `fly`'s flight over `camera`.
    fn flight<C: Camera>(&mut self, camera: C, cfg: FlyConfig, arm: bool) -> MavlinkFlight<C> {
        let conn = wire::open_udp(self.fly_socket.take().unwrap(), true).unwrap();
        let clock = if self.lockstep {
            FlightClock::lockstep()
        } else {
            FlightClock::real()
        };
        let link = Link::start(conn, (1, 191), (1, 1), clock.clone());
        MavlinkFlight::new(camera, link, cfg, clock, arm).quiet()
    }

    fn status(&self) -> VehicleStatus {
        self.status.lock().unwrap().clone()
    }

    /// Lets the (paused) served world run `s` simulated seconds with
    /// nobody flying.
    fn let_time_pass(&self, s: f64) {
        let mut c =
            AirSimClient::connect(AirSimConfig::at(&self.server.local_addr().to_string())).unwrap();
        c.sim_continue_for_time(s).unwrap();
    }
}

fn task(max_steps: usize) -> TaskConfig {
    TaskConfig {
        max_steps,
        ..TaskConfig::default()
    }
}

fn detector() -> GroundTruthDetector {
    GroundTruthDetector::new(GroundTruthConfig::default()).unwrap()
}

fn servo(env: &FollowEnv<impl skyfollow_sim::Simulator, impl Detector>) -> ServoPolicy {
    let commands = (0..env.action_count())
        .filter_map(|a| env.command(a))
        .collect();
    ServoPolicy::new(ServoConfig::default(), commands, 20.0)
}

/// Always the same action.
struct Constant(usize);
impl Policy for Constant {
    fn name(&self) -> String {
        "constant".into()
    }
    fn act(&mut self, _: &Observation, _: &StepInfo) -> usize {
        self.0
    }
}

fn fly<C: Camera, D: Detector, P: Policy>(
    flight: MavlinkFlight<C>,
    detector: D,
    steps: usize,
    policy: impl FnOnce(&FollowEnv<MavlinkFlight<C>, D>) -> P,
) -> (FlightOutcome, Vec<String>) {
    let mut env = FollowEnv::new(flight, detector, task(steps)).unwrap();
    let mut p = policy(&env);
    let o = fly_episode(&mut env, &mut p, 5);
    (o, env.sim().log().to_vec())
}

fn has(events: &[String], what: &str) -> bool {
    events.iter().any(|e| e.contains(what))
}

/// A flight of 10 hovering steps that must end before take-off: the vehicle
/// never armed and got no setpoint (asserted here), whatever the refusal.
fn stay_on_the_ground(r: &mut Rig, cfg: FlyConfig, arm: bool) -> (FlightOutcome, VehicleStatus) {
    let flight = r.flight(r.camera(), cfg, arm);
    let (o, _) = fly(flight, detector(), 10, |_| Constant(0));
    let s = r.status();
    assert!(!s.armed && s.setpoints == 0, "{s:#?}");
    (o, s)
}

#[test]
fn a_flight_enters_offboard_follows_and_lands() {
    let mut r = rig(px4(), None);
    let flight = r.flight(r.camera(), FlyConfig::default(), true);
    let (o, log) = fly(flight, detector(), 40, servo);
    assert_eq!(o.end, FlightEnd::Completed, "{log:#?}");
    assert_eq!(o.stats.length, 40);
    assert!(o.stats.follow_rate() > 0.5, "{}", o.stats.follow_rate());
    let s = r.status();
    assert!(has(&s.events, "armed"), "{:#?}", s.events);
    assert!(has(&s.events, "mode TAKEOFF -> HOLD"), "{:#?}", s.events);
    assert!(has(&s.events, "mode HOLD -> OFFBOARD"), "{:#?}", s.events);
    // The stream rule was met, not worked around: no OFFBOARD denial.
    assert!(!has(&s.events, "OFFBOARD denied"), "{:#?}", s.events);
    assert!(has(&s.events, "mode OFFBOARD -> LAND"), "{:#?}", s.events);
    assert!(has(&s.events, "touched down"), "{:#?}", s.events);
    assert!(!has(&s.events, "offboard lost"), "{:#?}", s.events);
}

#[test]
fn without_arm_flag_fly_does_not_arm() {
    let mut r = rig(px4(), None);
    let cfg = FlyConfig {
        arm_wait_s: 1.0,
        ..FlyConfig::default()
    };
    let (o, _) = stay_on_the_ground(&mut r, cfg, false);
    assert_eq!(o.end, FlightEnd::Failsafe(Fault::NotArmed));
}

#[test]
fn without_a_position_estimate_fly_does_not_arm() {
    let mut r = rig(
        px4(),
        Some(Faults {
            // LOCAL_POSITION_NED.
            drop_from_vehicle: vec![32],
            ..Faults::default()
        }),
    );
    let cfg = FlyConfig {
        connect_timeout_s: 2.0,
        ..FlyConfig::default()
    };
    let (o, _) = stay_on_the_ground(&mut r, cfg, true);
    assert_eq!(o.end, FlightEnd::Failsafe(Fault::NoPosition));
}

#[test]
fn arming_denied_ends_on_the_ground() {
    let mut r = rig(
        VehicleParams {
            deny_arming: true,
            ..px4()
        },
        None,
    );
    let (o, s) = stay_on_the_ground(&mut r, FlyConfig::default(), true);
    match &o.end {
        FlightEnd::Failsafe(Fault::Refused { command, result }) => {
            assert!(
                command.contains("ARM_DISARM") && result.contains("DENIED"),
                "{command} {result}"
            );
        }
        other => panic!("{other:?}"),
    }
    assert!(has(&s.events, "arming denied"), "{:#?}", s.events);
}

/// The ground-truth detector that goes blind after `after` frames.
struct BlindAfter {
    inner: GroundTruthDetector,
    after: usize,
    seen: usize,
}
impl Detector for BlindAfter {
    fn name(&self) -> &str {
        "blind-after"
    }
    fn required_images(&self) -> &[ImageType] {
        self.inner.required_images()
    }
    fn detect(&mut self, frame: &Frame) -> Result<Vec<Detection>, DetectError> {
        self.seen += 1;
        if self.seen > self.after {
            return Ok(Vec::new());
        }
        self.inner.detect(frame)
    }
}

fn lost_person(action: &str) -> (FlightOutcome, Vec<String>, VehicleStatus) {
    let mut r = rig(px4(), None);
    let cfg = FlyConfig {
        lost_timeout_s: 3.0,
        lost_action: action.into(),
        ..FlyConfig::default()
    };
    let flight = r.flight(r.camera(), cfg, true);
    let blind = BlindAfter {
        inner: detector(),
        after: 6,
        seen: 0,
    };
    let (o, log) = fly(flight, blind, 200, |_| Constant(0));
    (o, log, r.status())
}

#[test]
fn a_lost_person_holds_position_then_commands_hold() {
    let (o, log, s) = lost_person("hold");
    match o.end {
        FlightEnd::Failsafe(Fault::Lost { seconds, action }) => {
            assert!(seconds >= 3.0);
            assert_eq!(action, FailsafeAction::Hold);
        }
        other => panic!("{other:?}"),
    }
    assert!(has(&log, "person lost: holding position"), "{log:#?}");
    assert!(o.stats.length < 200);
    assert_eq!(s.mode, "HOLD", "{:#?}", s.events);
    assert!(has(&s.events, "mode OFFBOARD -> HOLD"), "{:#?}", s.events);
    assert!(!has(&s.events, "offboard lost"), "{:#?}", s.events);
}

#[test]
fn a_lost_person_can_end_in_a_landing() {
    let (o, _, s) = lost_person("land");
    assert!(
        matches!(
            o.end,
            FlightEnd::Failsafe(Fault::Lost {
                action: FailsafeAction::Land,
                ..
            })
        ),
        "{:?}",
        o.end
    );
    assert_eq!(s.mode, "LAND", "{:#?}", s.events);
}

/// A camera that fails after `after` frames.
struct Unplugged {
    inner: AirSimSim,
    after: usize,
    frames: usize,
}
impl Camera for Unplugged {
    fn start_episode(&mut self, seed: u64) -> SimResult<()> {
        self.inner.start_episode(seed)
    }
    fn capture(&mut self, requests: &[ImageType]) -> SimResult<Frame> {
        self.frames += 1;
        if self.frames > self.after {
            return Err(SimError::Backend("camera unplugged (test)".into()));
        }
        Camera::capture(&mut self.inner, requests)
    }
    fn spec(&self) -> CameraSpec {
        Camera::spec(&self.inner)
    }
    fn advance(&mut self, dt: f64) -> SimResult<()> {
        self.inner.advance(dt)
    }
}

#[test]
fn a_stale_policy_stops_streaming_and_commands_hold() {
    let mut r = rig(px4(), None);
    let camera = Unplugged {
        inner: r.camera(),
        after: 10,
        frames: 0,
    };
    let flight = r.flight(camera, FlyConfig::default(), true);
    let (o, _) = fly(flight, detector(), 100, servo);
    assert!(
        matches!(&o.end, FlightEnd::Failsafe(Fault::Stale(why)) if why.contains("unplugged")),
        "{:?}",
        o.end
    );
    let before = r.status();
    assert_eq!(before.mode, "HOLD", "{:#?}", before.events);
    assert!(
        has(&before.events, "mode OFFBOARD -> HOLD"),
        "{:#?}",
        before.events
    );
    // Streaming stopped: no setpoint arrives any more.
    r.let_time_pass(2.0);
    let after = r.status();
    assert_eq!(after.setpoints, before.setpoints);
    assert_eq!(after.mode, "HOLD");
    assert!(after.speed_m_s < 0.05, "{}", after.speed_m_s);
}

/// Cuts the proxy's link at step `at`, acting as a constant policy.
struct CutAt {
    proxy: Arc<Proxy>,
    at: usize,
}
impl Policy for CutAt {
    fn name(&self) -> String {
        "cut".into()
    }
    fn act(&mut self, _: &Observation, info: &StepInfo) -> usize {
        if info.step == self.at {
            self.proxy.set(Faults {
                cut: true,
                ..Faults::default()
            });
        }
        0
    }
}

#[test]
fn a_cut_link_stops_fly_and_the_vehicle_holds() {
    let mut r = rig(px4(), Some(Faults::default()));
    let proxy = r.proxy.clone().unwrap();
    let flight = r.flight(r.camera(), FlyConfig::default(), true);
    let (o, log) = fly(flight, detector(), 200, |_| CutAt { proxy, at: 8 });
    assert!(
        matches!(o.end, FlightEnd::Failsafe(Fault::HeartbeatLost(s)) if s > 3.0),
        "{:?} {log:#?}",
        o.end
    );
    // The vehicle's offboard-loss failsafe: Hold after COM_OF_LOSS_T (the
    // world runs in real time; fly waited the heartbeat timeout, longer).
    let s = r.status();
    assert_eq!(s.mode, "HOLD", "{:#?}", s.events);
    assert!(has(&s.events, "offboard lost"), "{:#?}", s.events);
    assert!(s.armed && s.speed_m_s < 0.05, "{s:#?}");
}

#[test]
fn dropped_and_delayed_packets_still_fly_the_flight() {
    let mut r = rig(
        px4(),
        Some(Faults {
            drop_rate: 0.1,
            delay: std::time::Duration::from_millis(15),
            ..Faults::default()
        }),
    );
    // Heartbeat loss is `a_cut_link...`'s test: here a longer timeout keeps
    // three 1 Hz heartbeats lost in a row (drops, or the real-time world's
    // threads starved on a loaded machine: seen once in CI) from ending
    // the flight this test is about.
    let cfg = FlyConfig {
        command_attempts: 6,
        heartbeat_timeout_s: 8.0,
        ..FlyConfig::default()
    };
    let flight = r.flight(r.camera(), cfg, true);
    let (o, log) = fly(flight, detector(), 40, servo);
    assert_eq!(o.end, FlightEnd::Completed, "{log:#?}");
    assert!(r.proxy.as_ref().unwrap().dropped() > 0);
    let s = r.status();
    assert!(has(&s.events, "mode HOLD -> OFFBOARD"), "{:#?}", s.events);
}

#[test]
fn a_fence_breach_commands_hold() {
    let mut r = rig(px4(), None);
    let cfg = FlyConfig {
        fence_radius_m: 1.0,
        ..FlyConfig::default()
    };
    let flight = r.flight(r.camera(), cfg, true);
    let (o, _) = fly(flight, detector(), 100, |_| Constant(1));
    assert!(
        matches!(o.end, FlightEnd::Failsafe(Fault::Fence { distance, .. }) if distance > 1.0),
        "{:?}",
        o.end
    );
    let s = r.status();
    assert_eq!(s.mode, "HOLD", "{:#?}", s.events);
}

#[test]
fn ardupilot_guided_flies_the_flight() {
    let mut r = rig(
        VehicleParams::new(skyfollow_mavlink::Flavour::ArduPilot),
        None,
    );
    let cfg = FlyConfig {
        autopilot: "ardupilot".into(),
        ..FlyConfig::default()
    };
    let flight = r.flight(r.camera(), cfg, true);
    let (o, log) = fly(flight, detector(), 30, servo);
    assert_eq!(o.end, FlightEnd::Completed, "{log:#?}");
    let s = r.status();
    assert!(has(&s.events, "-> GUIDED"), "{:#?}", s.events);
    assert!(has(&s.events, "mode GUIDED -> LAND"), "{:#?}", s.events);
}
