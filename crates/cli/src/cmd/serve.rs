//! `skyfollow serve`: an embedded world behind AirSim's RPC API, for the
//! official AirSim clients and `--backend airsim`.

use anyhow::Context;
use skyfollow_airsim::Server;
use skyfollow_mavlink::{wire, Flavour, Vehicle, VehicleParams};
use skyfollow_sim::{EmbeddedSim, SimConfig};

/// Options of `skyfollow serve`.
#[derive(clap::Args)]
pub struct ServeArgs {
    /// World: a builtin name (simple, hallway, tiny) or a world TOML file.
    #[arg(long, default_value = "simple")]
    pub world: String,
    /// Address to listen on; loopback by default (port 0 picks a free one).
    #[arg(long, default_value = "127.0.0.1:41451")]
    pub addr: String,
    /// Seed of the episode that AirSim's `reset` starts.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Camera image width in pixels (default: the simulator's, 84).
    #[arg(long)]
    pub width: Option<usize>,
    /// Camera image height in pixels (default: the simulator's, 84).
    #[arg(long)]
    pub height: Option<usize>,
    /// Start paused (as after `simPause(true)`) instead of in real time.
    #[arg(long)]
    pub paused: bool,
    /// Also make the drone a MAVLink vehicle at this address (an emulation
    /// of PX4's documented behaviour, docs/flying.md): `udpout:HOST:PORT`
    /// sends to a ground station or `skyfollow fly` listening there (PX4
    /// SITL sends to 14540 for offboard programs), `udpin:HOST:PORT` answers
    /// whoever sends to it.
    #[arg(long, value_name = "ADDR")]
    pub mavlink: Option<String>,
    /// Which autopilot the MAVLink vehicle emulates: px4 or ardupilot.
    #[arg(long, default_value = "px4", requires = "mavlink")]
    pub mavlink_autopilot: String,
    /// Fault injection: the MAVLink vehicle fails its preflight checks and
    /// denies arming.
    #[arg(long, requires = "mavlink")]
    pub mavlink_deny_arming: bool,
}

/// Loads the world, binds the address, prints it (`listening on ADDR`, the
/// first line on stdout) and serves until the process ends.
pub fn run(args: ServeArgs) -> anyhow::Result<()> {
    let mut cfg = SimConfig::default();
    if let Some(w) = args.width {
        cfg.width = w;
    }
    if let Some(h) = args.height {
        cfg.height = h;
    }
    // The drone's centre climbs to `start_altitude` in eval; it rests
    // `drone_radius` above the floor at its start point, the origin of the
    // vehicle's local frame.
    let start_height = cfg.start_altitude - cfg.drone_radius;
    let sim =
        EmbeddedSim::load(&args.world, cfg).with_context(|| format!("--world {}", args.world))?;
    let mut server = Server::bind(sim, args.seed, &args.addr)
        .with_context(|| {
            format!(
                "--addr {}: expected a free HOST:PORT such as 127.0.0.1:41451",
                args.addr
            )
        })?
        .start_paused(args.paused);
    if let Some(addr) = &args.mavlink {
        let flavour = Flavour::parse(&args.mavlink_autopilot)
            .map_err(|e| anyhow::anyhow!("--mavlink-autopilot: {e}"))?;
        let mut params = VehicleParams::new(flavour);
        // So that `fly` follows from the altitude `eval` starts at:
        // MIS_TAKEOFF_ALT is the height above the start point (the local
        // origin), so the start altitude less the height the drone rests at
        // (1.25 m with the defaults; 1.5 put the drone 0.25 m above eval's).
        params.takeoff_altitude_m = start_height;
        params.deny_arming = args.mavlink_deny_arming;
        let conn = wire::open(addr).map_err(|e| anyhow::anyhow!("--mavlink: {e}"))?;
        server = server.with_autopilot(Box::new(Vehicle::new(conn, params)));
        eprintln!(
            "skyfollow serve: MAVLink vehicle at {addr}, emulating {} from its documentation (not a SITL)",
            args.mavlink_autopilot
        );
    }
    let addr = server.local_addr();
    if !addr.ip().is_loopback() {
        eprintln!("warning: serving on {addr}, reachable from other machines; the AirSim API has no authentication");
    }
    // The first line on stdout says where (scripts read the port from it).
    println!("listening on {addr}");
    eprintln!(
        "skyfollow serve: world {} (seed {}) over AirSim's RPC API; {}; Ctrl-C to stop",
        args.world,
        args.seed,
        if args.paused {
            "paused"
        } else {
            "real-time clock until simPause"
        }
    );
    use std::io::Write;
    std::io::stdout().flush()?;
    server.run();
    Ok(())
}
