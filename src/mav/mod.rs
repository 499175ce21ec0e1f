//! The MAVLink link shared by `sim` (the vehicle side) and `fly` (the companion side).
//!
//! One [`Link`] is one MAVLink 2 connection in the ArduPilot dialect ([`dialect`]). It owns a
//! reader thread that feeds every received message into a channel ([`Link::recv_timeout`],
//! [`Link::try_recv`]); sending ([`Link::send`]) never waits behind a blocked reader, which is
//! the stall the `mavlink` crate's single connection object can cause on serial links.
//!
//! Addresses are the `mavlink` crate's: `udpin:HOST:PORT`, `udpout:HOST:PORT`, `tcpin:HOST:PORT`,
//! `tcpout:HOST:PORT`, `serial:DEVICE:BAUD`. For `udpin`/`tcpin` the port may be `0`: the
//! operating system picks a free one and [`Link::local_addr`] says which. A `tcpin` link accepts
//! its one client in the reader thread, so [`Link::open`] returns at once; messages sent before a
//! peer is known (UDP) or connected (TCP) are dropped, as on a radio link.
//!
//! [`Heartbeat`] keeps a heartbeat going from its own thread; [`vehicle_state`] reads the mode and
//! the armed flag from the vehicle's.
//!
//! Network addresses must be loopback unless the caller allows remote ones
//! ([`Address::check_loopback`]).

pub mod frame;

use crate::error::{Error, Result};
use dialect::MavMessage;
pub use mavlink::dialects::ardupilotmega as dialect;
use mavlink::{MavConnection, MavHeader, MavlinkVersion};
use std::net::{SocketAddr, TcpListener, ToSocketAddrs, UdpSocket};
use std::sync::atomic::{AtomicBool, AtomicU8, Ordering};
use std::sync::mpsc::{self, Receiver};
use std::sync::{Arc, Mutex};
use std::time::Duration;

/// A received message with its header.
pub type Received = (MavHeader, MavMessage);

/// ArduPilot Copter flight modes (`custom_mode` in HEARTBEAT) that muralist uses.
pub mod copter {
    /// STABILIZE: manual attitude.
    pub const STABILIZE: u32 = 0;
    /// ALT_HOLD: manual with altitude hold.
    pub const ALT_HOLD: u32 = 2;
    /// AUTO: mission.
    pub const AUTO: u32 = 3;
    /// GUIDED: follows setpoints from a companion or ground station.
    pub const GUIDED: u32 = 4;
    /// LOITER: holds position, pilot nudges.
    pub const LOITER: u32 = 5;
    /// RTL: returns home and lands.
    pub const RTL: u32 = 6;
    /// LAND: descends and disarms.
    pub const LAND: u32 = 9;
    /// BRAKE: stops and holds.
    pub const BRAKE: u32 = 17;

    /// The mode's name, `MODE(n)` for modes this table lacks.
    pub fn name(mode: u32) -> String {
        match mode {
            STABILIZE => "STABILIZE".into(),
            ALT_HOLD => "ALT_HOLD".into(),
            AUTO => "AUTO".into(),
            GUIDED => "GUIDED".into(),
            LOITER => "LOITER".into(),
            RTL => "RTL".into(),
            LAND => "LAND".into(),
            BRAKE => "BRAKE".into(),
            n => format!("MODE({n})"),
        }
    }

    /// The mode number for a name (case-insensitive).
    pub fn from_name(name: &str) -> Option<u32> {
        [STABILIZE, ALT_HOLD, AUTO, GUIDED, LOITER, RTL, LAND, BRAKE]
            .into_iter()
            .find(|&m| self::name(m).eq_ignore_ascii_case(name))
    }
}

/// Type masks of SET_POSITION_TARGET_LOCAL_NED that ArduPilot documents.
pub mod typemask {
    /// Velocity only (position, acceleration, yaw and yaw rate ignored): 0x0DC7.
    pub const VELOCITY: u16 = 3527;
    /// Position only: 0x0DF8.
    pub const POSITION: u16 = 3576;
    /// Velocity and yaw: 0x09C7.
    pub const VELOCITY_YAW: u16 = 2503;
    /// Velocity, acceleration (a feed-forward: ArduPilot's GUIDED `set_velaccel`) and yaw:
    /// 0x0807.
    pub const VELOCITY_ACCEL_YAW: u16 = 2055;
}

/// The transport of an [`Address`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Transport {
    /// UDP server: listens, replies to the last sender.
    UdpIn,
    /// UDP client.
    UdpOut,
    /// TCP server accepting one client.
    TcpIn,
    /// TCP client.
    TcpOut,
    /// A serial device.
    Serial,
}

/// A parsed MAVLink address.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Address {
    /// The transport.
    pub transport: Transport,
    /// `HOST:PORT`, or `DEVICE:BAUD` for serial.
    pub target: String,
}

impl Address {
    /// Parses `udpin:HOST:PORT`, `udpout:…`, `tcpin:…`, `tcpout:…` or `serial:DEVICE:BAUD`.
    pub fn parse(s: &str) -> Result<Address> {
        let (scheme, rest) = s.split_once(':').ok_or_else(|| {
            Error::Usage(format!(
                "{s}: a MAVLink address is SCHEME:HOST:PORT, e.g. udpin:127.0.0.1:14550"
            ))
        })?;
        let transport = match scheme {
            "udpin" => Transport::UdpIn,
            "udpout" | "udp" => Transport::UdpOut,
            "tcpin" => Transport::TcpIn,
            "tcpout" | "tcp" => Transport::TcpOut,
            "serial" => Transport::Serial,
            _ => {
                return Err(Error::Usage(format!(
                    "{s}: unknown scheme `{scheme}` (udpin, udpout, tcpin, tcpout, serial)"
                )));
            }
        };
        if rest
            .rsplit_once(':')
            .is_none_or(|(h, p)| h.is_empty() || p.parse::<u32>().is_err())
        {
            return Err(Error::Usage(format!("{s}: expected {scheme}:HOST:PORT")));
        }
        Ok(Address {
            transport,
            target: rest.to_string(),
        })
    }

    /// The socket address a network address resolves to (the first one).
    pub fn socket_addr(&self) -> Result<SocketAddr> {
        self.target
            .to_socket_addrs()
            .map_err(|e| Error::Usage(format!("{}: {e}", self.target)))?
            .next()
            .ok_or_else(|| Error::Usage(format!("{}: does not resolve", self.target)))
    }

    /// Refuses a network address that is not loopback, unless `allow_remote`.
    pub fn check_loopback(&self, allow_remote: bool) -> Result<()> {
        if self.transport == Transport::Serial || allow_remote {
            return Ok(());
        }
        let a = self.socket_addr()?;
        if a.ip().is_loopback() {
            Ok(())
        } else {
            Err(Error::Usage(format!(
                "{}: not a loopback address; pass --allow-remote to listen or connect beyond this machine",
                self.target
            )))
        }
    }
}

impl std::fmt::Display for Address {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let scheme = match self.transport {
            Transport::UdpIn => "udpin",
            Transport::UdpOut => "udpout",
            Transport::TcpIn => "tcpin",
            Transport::TcpOut => "tcpout",
            Transport::Serial => "serial",
        };
        write!(f, "{scheme}:{}", self.target)
    }
}

type Conn = mavlink::Connection<MavMessage>;

/// One MAVLink connection with a reader thread. `Send + Sync`: share it in an `Arc` between
/// the code that receives and the threads that send (e.g. a [`Heartbeat`]).
pub struct Link {
    conn: Arc<Mutex<Option<Arc<Conn>>>>,
    rx: Mutex<Receiver<Received>>,
    local: Option<SocketAddr>,
    system_id: u8,
    component_id: u8,
    sequence: AtomicU8,
    stop: Arc<AtomicBool>,
    closed: Arc<AtomicBool>,
}

impl std::fmt::Debug for Link {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Link")
            .field("local", &self.local)
            .finish_non_exhaustive()
    }
}

const POLL: Duration = Duration::from_millis(100);

impl Link {
    /// Opens `address` and starts the reader; messages go out as `system_id`/`component_id`.
    pub fn open(address: &Address, system_id: u8, component_id: u8) -> Result<Link> {
        let io_err = |e: std::io::Error| Error::Runtime(format!("{address}: {e}"));
        let stop = Arc::new(AtomicBool::new(false));
        let closed = Arc::new(AtomicBool::new(false));
        let slot: Arc<Mutex<Option<Arc<Conn>>>> = Arc::new(Mutex::new(None));
        let (tx, rx) = mpsc::channel();
        let mut local = None;
        let ready = |c: Conn| {
            let mut c = c;
            c.set_protocol_version(MavlinkVersion::V2);
            c.set_allow_recv_any_version(true);
            Arc::new(c)
        };
        // How the reader thread obtains its connection: at once for all but `tcpin`, whose
        // connection the thread accepts (so that `open` does not wait for a client).
        let make: Box<dyn FnOnce() -> std::io::Result<Conn> + Send> = match address.transport {
            Transport::UdpIn => {
                let sock = UdpSocket::bind(address.socket_addr()?).map_err(io_err)?;
                local = sock.local_addr().ok();
                let cfg = mavlink::UdpConfig::from_socket(sock, mavlink::UdpMode::Udpin)
                    .map_err(io_err)?
                    .read_timeout(POLL);
                let conn = mavlink::Connectable::connect::<MavMessage>(&cfg).map_err(io_err)?;
                *slot.lock().expect("the link mutex is never poisoned") = Some(ready(conn));
                Box::new(|| Err(std::io::Error::other("connected already")))
            }
            Transport::TcpIn => {
                let listener = TcpListener::bind(address.socket_addr()?).map_err(io_err)?;
                local = listener.local_addr().ok();
                listener.set_nonblocking(true).map_err(io_err)?;
                let stop = stop.clone();
                Box::new(move || {
                    loop {
                        match listener.accept() {
                            Ok((stream, _)) => {
                                stream.set_nonblocking(false)?;
                                stream.set_read_timeout(Some(POLL))?;
                                stream.set_nodelay(true)?;
                                let cfg = mavlink::TcpConfig::from_stream(stream)?;
                                return mavlink::Connectable::connect::<MavMessage>(&cfg);
                            }
                            Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => {
                                if stop.load(Ordering::Relaxed) {
                                    return Err(std::io::Error::other("link closed"));
                                }
                                std::thread::sleep(Duration::from_millis(20));
                            }
                            Err(e) => return Err(e),
                        }
                    }
                })
            }
            _ => {
                let conn = mavlink::connect::<MavMessage>(&address.to_string()).map_err(io_err)?;
                *slot.lock().expect("the link mutex is never poisoned") = Some(ready(conn));
                Box::new(|| Err(std::io::Error::other("connected already")))
            }
        };
        let is_udp = matches!(address.transport, Transport::UdpIn | Transport::UdpOut);
        let (slot2, stop2, closed2) = (slot.clone(), stop.clone(), closed.clone());
        std::thread::Builder::new()
            .name("mavlink-reader".into())
            .spawn(move || {
                let existing = slot2.lock().expect("the link mutex is never poisoned").clone();
                let conn = match existing {
                    Some(c) => c,
                    None => match make() {
                        Ok(c) => {
                            let c = ready(c);
                            *slot2.lock().expect("the link mutex is never poisoned") = Some(c.clone());
                            c
                        }
                        Err(_) => {
                            closed2.store(true, Ordering::Relaxed);
                            return;
                        }
                    },
                };
                while !stop2.load(Ordering::Relaxed) {
                    match conn.recv() {
                        Ok(m) => {
                            if tx.send(m).is_err() {
                                break;
                            }
                        }
                        Err(mavlink::error::MessageReadError::Io(e)) => match e.kind() {
                            std::io::ErrorKind::WouldBlock
                            | std::io::ErrorKind::TimedOut
                            | std::io::ErrorKind::Interrupted => {}
                            // A UDP peer that went away makes the next read fail on some systems.
                            std::io::ErrorKind::ConnectionRefused | std::io::ErrorKind::ConnectionReset
                                if is_udp => {}
                            _ => break,
                        },
                        // A frame that does not parse (unknown message, bad CRC): skip it.
                        Err(_) => {}
                    }
                }
                closed2.store(true, Ordering::Relaxed);
            })
            .map_err(|e| Error::Runtime(format!("cannot start the MAVLink reader: {e}")))?;
        Ok(Link {
            conn: slot,
            rx: Mutex::new(rx),
            local,
            system_id,
            component_id,
            sequence: AtomicU8::new(0),
            stop,
            closed,
        })
    }

    /// The bound local address of a `udpin`/`tcpin` link.
    pub fn local_addr(&self) -> Option<SocketAddr> {
        self.local
    }

    /// True once a connection exists (a TCP client was accepted; always for UDP).
    pub fn connected(&self) -> bool {
        self.conn
            .lock()
            .expect("the link mutex is never poisoned")
            .is_some()
    }

    /// True when the reader has ended (the TCP peer closed, or the link was closed).
    pub fn is_closed(&self) -> bool {
        self.closed.load(Ordering::Relaxed)
    }

    /// Sends a message; returns false when it could not go out (no peer yet, or an error).
    pub fn send(&self, msg: &MavMessage) -> bool {
        let Some(conn) = self
            .conn
            .lock()
            .expect("the link mutex is never poisoned")
            .clone()
        else {
            return false;
        };
        let header = MavHeader {
            system_id: u32::from(self.system_id),
            component_id: self.component_id,
            sequence: self.sequence.fetch_add(1, Ordering::Relaxed),
        };
        matches!(conn.send(&header, msg), Ok(n) if n > 0)
    }

    /// The next received message, waiting at most `timeout`.
    pub fn recv_timeout(&self, timeout: Duration) -> Option<Received> {
        self.rx
            .lock()
            .expect("the link mutex is never poisoned")
            .recv_timeout(timeout)
            .ok()
    }

    /// The next received message if one is waiting.
    pub fn try_recv(&self) -> Option<Received> {
        self.rx
            .lock()
            .expect("the link mutex is never poisoned")
            .try_recv()
            .ok()
    }

    /// Stops the reader thread (it ends within its poll period, 100 ms).
    pub fn close(&self) {
        self.stop.store(true, Ordering::Relaxed);
    }
}

impl Drop for Link {
    fn drop(&mut self) {
        self.close();
    }
}

/// A thread that sends a heartbeat on a [`Link`] every `period` until dropped.
#[derive(Debug)]
pub struct Heartbeat {
    stop: Arc<AtomicBool>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl Heartbeat {
    /// Starts sending `msg` now and then every `period`.
    pub fn start(link: Arc<Link>, msg: MavMessage, period: Duration) -> Result<Heartbeat> {
        let stop = Arc::new(AtomicBool::new(false));
        let stop2 = stop.clone();
        let thread = std::thread::Builder::new()
            .name("mavlink-heartbeat".into())
            .spawn(move || {
                while !stop2.load(Ordering::Relaxed) && !link.is_closed() {
                    link.send(&msg);
                    // Sleep in short slices so that dropping the handle is prompt.
                    let until = std::time::Instant::now() + period;
                    while std::time::Instant::now() < until && !stop2.load(Ordering::Relaxed) {
                        std::thread::sleep(Duration::from_millis(10).min(period));
                    }
                }
            })
            .map_err(|e| Error::Runtime(format!("cannot start the heartbeat: {e}")))?;
        Ok(Heartbeat {
            stop,
            thread: Some(thread),
        })
    }
}

impl Drop for Heartbeat {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// Mode and armed state from a vehicle's HEARTBEAT.
pub fn vehicle_state(hb: &dialect::HEARTBEAT_DATA) -> (u32, bool) {
    (
        hb.custom_mode,
        hb.base_mode
            .contains(dialect::MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED),
    )
}

/// A HEARTBEAT as a ground station or companion computer sends it (MAV_TYPE_GCS).
pub fn gcs_heartbeat() -> MavMessage {
    MavMessage::HEARTBEAT(dialect::HEARTBEAT_DATA {
        custom_mode: 0,
        mavtype: dialect::MavType::MAV_TYPE_GCS,
        autopilot: dialect::MavAutopilot::MAV_AUTOPILOT_INVALID,
        base_mode: dialect::MavModeFlag::empty(),
        system_status: dialect::MavState::MAV_STATE_ACTIVE,
        mavlink_version: 3,
    })
}

/// A COMMAND_LONG to system 1, component 1.
pub fn command_long(command: dialect::MavCmd, params: [f32; 7]) -> MavMessage {
    MavMessage::COMMAND_LONG(dialect::COMMAND_LONG_DATA {
        param1: params[0],
        param2: params[1],
        param3: params[2],
        param4: params[3],
        param5: params[4],
        param6: params[5],
        param7: params[6],
        command,
        target_system: 1,
        target_component: 1,
        confirmation: 0,
    })
}

/// The text of a STATUSTEXT, up to its first NUL.
pub fn statustext(t: &dialect::STATUSTEXT_DATA) -> String {
    let bytes: &[u8] = &t.text[..];
    let end = bytes.iter().position(|&b| b == 0).unwrap_or(bytes.len());
    String::from_utf8_lossy(&bytes[..end]).into_owned()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn addresses_parse_and_loopback_is_enforced() {
        let a = Address::parse("udpin:127.0.0.1:14550").unwrap();
        assert_eq!(a.transport, Transport::UdpIn);
        assert!(a.check_loopback(false).is_ok());
        let remote = Address::parse("tcpin:0.0.0.0:5760").unwrap();
        assert!(remote.check_loopback(false).is_err());
        assert!(remote.check_loopback(true).is_ok());
        assert!(Address::parse("udpin:127.0.0.1").is_err());
        assert!(Address::parse("http://x").is_err());
        assert_eq!(a.to_string(), "udpin:127.0.0.1:14550");
    }

    #[test]
    fn copter_mode_names_round_trip() {
        for m in [copter::GUIDED, copter::LOITER, copter::LAND, copter::BRAKE] {
            assert_eq!(copter::from_name(&copter::name(m)), Some(m));
        }
        assert_eq!(copter::from_name("guided"), Some(4));
        assert_eq!(copter::name(99), "MODE(99)");
    }

    #[test]
    fn a_heartbeat_thread_beats_until_dropped() {
        let server = Link::open(&Address::parse("udpin:127.0.0.1:0").unwrap(), 1, 1).unwrap();
        let port = server.local_addr().unwrap().port();
        let client = Arc::new(
            Link::open(
                &Address::parse(&format!("udpout:127.0.0.1:{port}")).unwrap(),
                255,
                190,
            )
            .unwrap(),
        );
        let hb = Heartbeat::start(client.clone(), gcs_heartbeat(), Duration::from_millis(100)).unwrap();
        let mut n = 0;
        let end = std::time::Instant::now() + Duration::from_secs(5);
        while n < 3 && std::time::Instant::now() < end {
            if let Some((_, MavMessage::HEARTBEAT(h))) = server.recv_timeout(Duration::from_millis(50)) {
                assert_eq!(vehicle_state(&h), (0, false));
                n += 1;
            }
        }
        assert_eq!(n, 3, "three beats arrive");
        drop(hb);
        while server.recv_timeout(Duration::from_millis(150)).is_some() {}
        assert!(
            server.recv_timeout(Duration::from_millis(300)).is_none(),
            "silent once dropped"
        );
    }

    #[test]
    fn udp_links_exchange_messages_over_loopback() {
        let server = Link::open(&Address::parse("udpin:127.0.0.1:0").unwrap(), 1, 1).unwrap();
        let port = server.local_addr().unwrap().port();
        let client = Link::open(
            &Address::parse(&format!("udpout:127.0.0.1:{port}")).unwrap(),
            255,
            190,
        )
        .unwrap();
        assert!(client.send(&gcs_heartbeat()));
        let (h, m) = server
            .recv_timeout(Duration::from_secs(5))
            .expect("the heartbeat arrives");
        assert_eq!(h.system_id, 255);
        assert!(matches!(m, MavMessage::HEARTBEAT(_)));
        // The server now knows its peer and can answer.
        assert!(server.send(&gcs_heartbeat()));
        let (h, _) = client
            .recv_timeout(Duration::from_secs(5))
            .expect("the reply arrives");
        assert_eq!(h.system_id, 1);
    }
}
