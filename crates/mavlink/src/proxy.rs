//! A loopback UDP proxy between a MAVLink vehicle and `fly` that drops,
//! delays and cuts packets: the bad radio link of the fault tests.
//!
//! The vehicle sends to [`Proxy::vehicle_side`]; the proxy forwards to
//! `fly`'s listening address from a socket of its own, and what `fly`
//! answers there goes back to whoever the vehicle side last heard from.

use std::collections::VecDeque;
use std::net::{SocketAddr, UdpSocket};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Condvar, Mutex};
use std::time::{Duration, Instant};

/// The faults applied to packets in both directions.
#[derive(Clone, Debug, Default)]
pub struct Faults {
    /// Fraction of packets dropped, 0..1 (a seeded generator decides).
    pub drop_rate: f64,
    /// Latency added to every packet.
    pub delay: Duration,
    /// Drop everything (the link cut).
    pub cut: bool,
    /// Message ids dropped on the way from the vehicle (e.g. 32,
    /// LOCAL_POSITION_NED: no position estimate).
    pub drop_from_vehicle: Vec<u32>,
}

/// The MAVLink message id of a packet (v1 or v2), if it looks like one.
pub fn message_id(packet: &[u8]) -> Option<u32> {
    match packet.first()? {
        0xFD if packet.len() >= 10 => {
            Some(packet[7] as u32 | (packet[8] as u32) << 8 | (packet[9] as u32) << 16)
        }
        0xFE if packet.len() >= 6 => Some(packet[5] as u32),
        _ => None,
    }
}

/// A running proxy; stops when dropped.
pub struct Proxy {
    vehicle_side: SocketAddr,
    faults: Arc<Mutex<Faults>>,
    stop: Arc<AtomicBool>,
    forwarded: Arc<Mutex<u64>>,
    dropped: Arc<Mutex<u64>>,
}

type Queue = Arc<(Mutex<VecDeque<(Instant, Vec<u8>, SocketAddr)>>, Condvar)>;

impl Proxy {
    /// A proxy in front of `fly` listening at `fly_addr`; `seed` drives the
    /// drops.
    pub fn start(fly_addr: SocketAddr, seed: u64) -> std::io::Result<Proxy> {
        let a = UdpSocket::bind("127.0.0.1:0")?;
        let b = UdpSocket::bind("127.0.0.1:0")?;
        for s in [&a, &b] {
            s.set_read_timeout(Some(Duration::from_millis(50)))?;
        }
        let vehicle_side = a.local_addr()?;
        let faults = Arc::new(Mutex::new(Faults::default()));
        let stop = Arc::new(AtomicBool::new(false));
        let forwarded = Arc::new(Mutex::new(0));
        let dropped: Arc<Mutex<u64>> = Arc::default();
        let vehicle: Arc<Mutex<Option<SocketAddr>>> = Arc::default();
        let (a, b) = (Arc::new(a), Arc::new(b));
        let rng = Arc::new(Mutex::new(seed | 1));
        let pass = {
            let dropped = dropped.clone();
            move |f: &Faults, rng: &Mutex<u64>| {
                let ok = survives(f, rng);
                if !ok {
                    *dropped.lock().unwrap() += 1;
                }
                ok
            }
        };
        // Vehicle -> fly.
        {
            let queue = delayer(b.clone(), stop.clone());
            let (a, faults, stop, vehicle, rng, fwd, pass) = (
                a.clone(),
                faults.clone(),
                stop.clone(),
                vehicle.clone(),
                rng.clone(),
                forwarded.clone(),
                pass.clone(),
            );
            std::thread::spawn(move || {
                let mut buf = [0u8; 2048];
                while !stop.load(Ordering::SeqCst) {
                    let Ok((n, from)) = a.recv_from(&mut buf) else {
                        continue;
                    };
                    *vehicle.lock().unwrap() = Some(from);
                    let f = faults.lock().unwrap().clone();
                    let id = message_id(&buf[..n]);
                    if id.is_some_and(|id| f.drop_from_vehicle.contains(&id)) {
                        continue;
                    }
                    if pass(&f, &rng) {
                        *fwd.lock().unwrap() += 1;
                        push(&queue, f.delay, buf[..n].to_vec(), fly_addr);
                    }
                }
            });
        }
        // fly -> vehicle.
        {
            let queue = delayer(a.clone(), stop.clone());
            let (faults, stop, pass) = (faults.clone(), stop.clone(), pass.clone());
            std::thread::spawn(move || {
                let mut buf = [0u8; 2048];
                while !stop.load(Ordering::SeqCst) {
                    let Ok((n, _)) = b.recv_from(&mut buf) else {
                        continue;
                    };
                    let f = faults.lock().unwrap().clone();
                    let Some(to) = *vehicle.lock().unwrap() else {
                        continue;
                    };
                    if pass(&f, &rng) {
                        push(&queue, f.delay, buf[..n].to_vec(), to);
                    }
                }
            });
        }
        Ok(Proxy {
            vehicle_side,
            faults,
            stop,
            forwarded,
            dropped,
        })
    }

    /// Where the vehicle must send (its `udpout` address).
    pub fn vehicle_side(&self) -> SocketAddr {
        self.vehicle_side
    }

    /// Changes the faults from now on.
    pub fn set(&self, faults: Faults) {
        *self.faults.lock().unwrap() = faults;
    }

    /// Packets dropped so far (both ways).
    pub fn dropped(&self) -> u64 {
        *self.dropped.lock().unwrap()
    }

    /// Packets forwarded from the vehicle so far.
    pub fn forwarded(&self) -> u64 {
        *self.forwarded.lock().unwrap()
    }
}

impl Drop for Proxy {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::SeqCst);
    }
}

/// Whether a packet survives the faults (a xorshift draw per packet).
fn survives(f: &Faults, rng: &Mutex<u64>) -> bool {
    if f.cut {
        return false;
    }
    if f.drop_rate <= 0.0 {
        return true;
    }
    let mut x = rng.lock().unwrap();
    *x ^= *x << 13;
    *x ^= *x >> 7;
    *x ^= *x << 17;
    ((*x >> 11) as f64 / (1u64 << 53) as f64) >= f.drop_rate
}

fn push(queue: &Queue, delay: Duration, bytes: Vec<u8>, to: SocketAddr) {
    let (q, cv) = &**queue;
    q.lock()
        .unwrap()
        .push_back((Instant::now() + delay, bytes, to));
    cv.notify_one();
}

/// A thread that sends queued packets from `socket` when they are due, in
/// order (a constant delay keeps the order).
fn delayer(socket: Arc<UdpSocket>, stop: Arc<AtomicBool>) -> Queue {
    let queue: Queue = Arc::default();
    let q2 = queue.clone();
    std::thread::spawn(move || {
        let (q, cv) = &*q2;
        let mut guard = q.lock().unwrap();
        while !stop.load(Ordering::SeqCst) {
            let Some((due, _, _)) = guard.front() else {
                guard = cv.wait_timeout(guard, Duration::from_millis(50)).unwrap().0;
                continue;
            };
            let now = Instant::now();
            if *due > now {
                let wait = *due - now;
                guard = cv.wait_timeout(guard, wait).unwrap().0;
                continue;
            }
            let (_, bytes, to) = guard.pop_front().unwrap();
            drop(guard);
            let _ = socket.send_to(&bytes, to);
            guard = q.lock().unwrap();
        }
    });
    queue
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn message_ids_of_both_versions() {
        // v2: magic, len, incompat, compat, seq, sys, comp, id (3 bytes LE).
        assert_eq!(message_id(&[0xFD, 0, 0, 0, 0, 1, 1, 32, 0, 0]), Some(32));
        assert_eq!(
            message_id(&[0xFD, 0, 0, 0, 0, 1, 1, 0x4C, 0x01, 0]),
            Some(332)
        );
        assert_eq!(message_id(&[0xFE, 9, 0, 1, 1, 0]), Some(0));
        assert_eq!(message_id(&[0x00, 1, 2]), None);
        assert_eq!(message_id(&[0xFD, 1]), None);
    }

    #[test]
    fn message_ids_of_rust_mavlink_frames() {
        use crate::wire::msg;
        let m = msg::MavMessage::LOCAL_POSITION_NED(msg::LOCAL_POSITION_NED_DATA::default());
        let mut out = Vec::new();
        mavlink::write_v2_msg(&mut out, mavlink::MavHeader::default(), &m).unwrap();
        assert_eq!(message_id(&out), Some(32));
    }
}
