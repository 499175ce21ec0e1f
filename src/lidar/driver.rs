//! The X4 over a serial port: 128000 baud 8N1, DTR high to run the motor, [`CMD_STOP`] then
//! [`CMD_START`], then revolutions as they come ([`X4::next_scan`]).

use super::protocol::{BAUD, CMD_START, CMD_STOP, Parser, Sample, Scanner, Stats};
use crate::error::{Error, Result};
use std::io::{Read, Write};
use std::time::{Duration, Instant};

/// An open X4.
pub struct X4 {
    port: Box<dyn serialport::SerialPort>,
    name: String,
    parser: Parser,
    scanner: Scanner,
    ready: std::collections::VecDeque<Vec<Sample>>,
}

impl std::fmt::Debug for X4 {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("X4")
            .field("port", &self.name)
            .finish_non_exhaustive()
    }
}

/// Opens a serial port at `baud`; a device that does not exist is a usage error naming it.
pub fn open_port(path: &str, baud: u32) -> Result<Box<dyn serialport::SerialPort>> {
    if !std::path::Path::new(path).exists() {
        return Err(Error::Usage(format!("{path}: no such serial port")));
    }
    serialport::new(path, baud)
        .timeout(Duration::from_millis(50))
        .open()
        .map_err(|e| Error::Runtime(format!("{path}: cannot open the serial port: {e}")))
}

impl X4 {
    /// Opens the device at `path` (e.g. `/dev/ttyUSB0`).
    pub fn open(path: &str) -> Result<X4> {
        let port = open_port(path, BAUD)?;
        Ok(X4 {
            port,
            name: path.to_string(),
            parser: Parser::new(),
            scanner: Scanner::new(),
            ready: Default::default(),
        })
    }

    /// Stops any scan in progress, then starts scanning with the motor on.
    pub fn start(&mut self) -> Result<()> {
        let err = |e: std::io::Error| Error::Runtime(format!("{}: {e}", self.name));
        // Not every adapter (or a pseudo-terminal) has DTR; the motor may be wired on.
        let _ = self.port.write_data_terminal_ready(true);
        self.port.write_all(&CMD_STOP).map_err(err)?;
        std::thread::sleep(Duration::from_millis(10));
        let _ = self.port.clear(serialport::ClearBuffer::Input);
        self.port.write_all(&CMD_START).map_err(err)?;
        self.port.flush().map_err(err)
    }

    /// Stops scanning and the motor.
    pub fn stop(&mut self) -> Result<()> {
        self.port
            .write_all(&CMD_STOP)
            .map_err(|e| Error::Runtime(format!("{}: {e}", self.name)))?;
        let _ = self.port.write_data_terminal_ready(false);
        Ok(())
    }

    /// The next whole revolution, waiting at most `timeout`; `None` when none completed in time.
    pub fn next_scan(&mut self, timeout: Duration) -> Result<Option<Vec<Sample>>> {
        let end = Instant::now() + timeout;
        let mut buf = [0u8; 2048];
        loop {
            if let Some(s) = self.ready.pop_front() {
                return Ok(Some(s));
            }
            if Instant::now() >= end {
                return Ok(None);
            }
            match self.port.read(&mut buf) {
                Ok(0) => std::thread::sleep(Duration::from_millis(2)),
                Ok(n) => {
                    for p in self.parser.push(&buf[..n]) {
                        if let Some(scan) = self.scanner.push(&p) {
                            self.ready.push_back(scan);
                        }
                    }
                }
                Err(e) if e.kind() == std::io::ErrorKind::TimedOut => {}
                Err(e) => return Err(Error::Runtime(format!("{}: {e}", self.name))),
            }
        }
    }

    /// What the parser has seen.
    pub fn stats(&self) -> Stats {
        self.parser.stats
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_missing_port_is_named() {
        let e = X4::open("/dev/nonexistent-muralist-tty").unwrap_err();
        assert_eq!(
            e.to_string(),
            "/dev/nonexistent-muralist-tty: no such serial port"
        );
        assert_eq!(e.exit_code(), 2);
    }
}

#[cfg(all(test, unix))]
mod pty_tests {
    use super::*;
    use crate::lidar::render::{BrickWall, LidarPose};
    use crate::sim::rng::Noise;
    use serialport::SerialPort;

    #[test]
    fn the_driver_reads_scans_from_a_pseudo_terminal() {
        let (mut master, slave) = serialport::TTYPort::pair().expect("a pseudo-terminal");
        let name = slave.name().expect("the slave has a name");
        let mut x4 = X4::open(&name).expect("opens the slave side");
        x4.start().unwrap();
        let mut cmd = [0u8; 4];
        master.set_timeout(Duration::from_secs(2)).unwrap();
        master.read_exact(&mut cmd).unwrap();
        assert_eq!(cmd, [0xA5, 0x65, 0xA5, 0x60], "stop, then start");
        let wall = BrickWall::default();
        let mut noise = Noise::new(1);
        let pose = LidarPose::level(0.0, 0.5, 0.5, 0.0);
        let mut bytes = crate::lidar::protocol::START_RESPONSE.to_vec();
        for _ in 0..3 {
            bytes.extend(wall.bytes(&pose, &mut noise));
        }
        master.write_all(&bytes).unwrap();
        let mut n = 0;
        while let Some(scan) = x4.next_scan(Duration::from_secs(2)).unwrap() {
            assert!(
                scan.len() > 300,
                "the half facing the wall returns: {}",
                scan.len()
            );
            n += 1;
            if n == 2 {
                break;
            }
        }
        assert_eq!(
            n, 2,
            "two whole revolutions (the third ends only when a fourth starts)"
        );
        assert_eq!(x4.stats().bad_packets, 0);
        drop(slave);
    }
}
