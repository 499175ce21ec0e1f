//! The YDLidar X4 serial protocol: commands, scan packets, angles and whole scans.
//!
//! After the start command (`A5 60`) the X4 answers with a 7-byte response descriptor
//! (`A5 5A 05 00 00 40 81`) and then streams scan packets, little-endian:
//!
//! | bytes | field | meaning |
//! |---|---|---|
//! | 2 | PH | `AA 55` |
//! | 1 | CT | bit 0: 1 = the packet that starts a new revolution |
//! | 1 | LSN | samples in the packet |
//! | 2 | FSA | first sample's angle: `(FSA >> 1) / 64` degrees |
//! | 2 | LSA | last sample's angle, likewise |
//! | 2 | CS | XOR of every other 16-bit word of the packet |
//! | 2 LSN | S | distances: `S / 4` mm, 0 = no return |
//!
//! Angles between FSA and LSA are interpolated linearly (wrapping at 360) and each sample gets
//! the triangulation correction `atan(21.8 (155.3 - D) / (155.3 D))` (D in mm). Angles run
//! clockwise seen from above, 0 straight ahead.
//!
//! [`Parser`] takes bytes as they come: it resynchronises on the next `AA 55` after anything
//! that is not a valid packet (a torn or corrupted stream, the response descriptor) and counts
//! the bad packets and skipped bytes. [`Scanner`] groups samples into revolutions.

/// Start scanning.
pub const CMD_START: [u8; 2] = [0xA5, 0x60];
/// Stop scanning.
pub const CMD_STOP: [u8; 2] = [0xA5, 0x65];
/// Soft reset.
pub const CMD_RESET: [u8; 2] = [0xA5, 0x80];
/// The response descriptor the X4 sends after [`CMD_START`].
pub const START_RESPONSE: [u8; 7] = [0xA5, 0x5A, 0x05, 0x00, 0x00, 0x40, 0x81];
/// The serial speed, baud.
pub const BAUD: u32 = 128_000;
/// Most samples a packet can hold that the parser accepts (the X4 sends up to 40; a larger LSN
/// is taken as corruption rather than waited for).
pub const MAX_SAMPLES: usize = 80;

/// One measurement.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    /// Corrected angle, degrees in `[0, 360)`, clockwise from ahead.
    pub angle: f64,
    /// Distance, metres (0 when nothing returned).
    pub range: f64,
}

/// One decoded packet.
#[derive(Debug, Clone, PartialEq)]
pub struct Packet {
    /// True for the packet that starts a revolution.
    pub start: bool,
    /// Its samples.
    pub samples: Vec<Sample>,
}

/// The triangulation correction for a raw distance in millimetres, degrees.
pub fn angle_correction(mm: f64) -> f64 {
    if mm <= 0.0 {
        0.0
    } else {
        (21.8 * (155.3 - mm) / (155.3 * mm)).atan().to_degrees()
    }
}

/// Encodes a scan packet (the inverse of [`Parser`]): raw angles in degrees, raw distance words.
pub fn encode_packet(start: bool, first_deg: f64, last_deg: f64, raw: &[u16]) -> Vec<u8> {
    let enc = |deg: f64| (((deg.rem_euclid(360.0) * 64.0).round() as u16) << 1) | 1;
    let (fsa, lsa) = (enc(first_deg), enc(last_deg));
    let ct = u8::from(start);
    let lsn = raw.len() as u8;
    let mut cs = 0x55AAu16 ^ u16::from_le_bytes([ct, lsn]) ^ fsa ^ lsa;
    for &s in raw {
        cs ^= s;
    }
    let mut out = Vec::with_capacity(10 + 2 * raw.len());
    out.extend_from_slice(&[0xAA, 0x55, ct, lsn]);
    out.extend_from_slice(&fsa.to_le_bytes());
    out.extend_from_slice(&lsa.to_le_bytes());
    out.extend_from_slice(&cs.to_le_bytes());
    for &s in raw {
        out.extend_from_slice(&s.to_le_bytes());
    }
    out
}

/// Counters of what the parser saw.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Stats {
    /// Valid packets.
    pub packets: u64,
    /// Packets with a bad checksum or an impossible sample count.
    pub bad_packets: u64,
    /// Bytes skipped while looking for a packet header.
    pub skipped_bytes: u64,
}

/// A streaming packet parser.
#[derive(Debug, Default, Clone)]
pub struct Parser {
    buf: Vec<u8>,
    /// What it has seen so far.
    pub stats: Stats,
}

impl Parser {
    /// A parser with an empty buffer.
    pub fn new() -> Parser {
        Parser::default()
    }

    /// Adds bytes and returns the packets they complete.
    pub fn push(&mut self, bytes: &[u8]) -> Vec<Packet> {
        self.buf.extend_from_slice(bytes);
        let mut out = Vec::new();
        let mut pos = 0;
        loop {
            // Find the next header.
            let Some(h) = self.buf[pos..].windows(2).position(|w| w == [0xAA, 0x55]) else {
                // Keep a trailing 0xAA: it may be the first half of a header.
                let keep = usize::from(self.buf.last() == Some(&0xAA) && self.buf.len() > pos);
                self.stats.skipped_bytes += (self.buf.len() - pos - keep) as u64;
                pos = self.buf.len() - keep;
                break;
            };
            self.stats.skipped_bytes += h as u64;
            pos += h;
            if self.buf.len() < pos + 10 {
                break;
            }
            let p = &self.buf[pos..];
            let lsn = p[3] as usize;
            if lsn == 0 || lsn > MAX_SAMPLES {
                self.stats.bad_packets += 1;
                pos += 2;
                continue;
            }
            let len = 10 + 2 * lsn;
            if p.len() < len {
                break;
            }
            let word = |i: usize| u16::from_le_bytes([p[i], p[i + 1]]);
            let mut cs = word(0) ^ word(2) ^ word(4) ^ word(6);
            for i in 0..lsn {
                cs ^= word(10 + 2 * i);
            }
            if cs != word(8) {
                self.stats.bad_packets += 1;
                pos += 2;
                continue;
            }
            out.push(decode(
                p[2] & 1 == 1,
                word(4),
                word(6),
                (0..lsn).map(|i| word(10 + 2 * i)),
            ));
            self.stats.packets += 1;
            pos += len;
        }
        self.buf.drain(..pos);
        // A stream of garbage without headers cannot grow the buffer.
        if self.buf.len() > 4096 {
            let n = self.buf.len() - 1;
            self.stats.skipped_bytes += n as u64;
            self.buf.drain(..n);
        }
        out
    }
}

fn decode(start: bool, fsa: u16, lsa: u16, raw: impl ExactSizeIterator<Item = u16>) -> Packet {
    let first = f64::from(fsa >> 1) / 64.0;
    let last = f64::from(lsa >> 1) / 64.0;
    let n = raw.len();
    let mut diff = last - first;
    if diff < 0.0 {
        diff += 360.0;
    }
    let samples = raw
        .enumerate()
        .map(|(i, s)| {
            let mm = f64::from(s) / 4.0;
            let base = if n > 1 {
                first + diff * i as f64 / (n - 1) as f64
            } else {
                first
            };
            Sample {
                angle: (base + angle_correction(mm)).rem_euclid(360.0),
                range: mm / 1000.0,
            }
        })
        .collect();
    Packet { start, samples }
}

/// Groups packets into revolutions: a scan is every sample from one start packet to the next.
#[derive(Debug, Default, Clone)]
pub struct Scanner {
    current: Vec<Sample>,
    started: bool,
}

impl Scanner {
    /// An empty scanner.
    pub fn new() -> Scanner {
        Scanner::default()
    }

    /// Adds a packet; returns the finished revolution when this packet starts the next one. The
    /// partial revolution before the first start packet is dropped.
    pub fn push(&mut self, p: &Packet) -> Option<Vec<Sample>> {
        let mut done = None;
        if p.start {
            if self.started && !self.current.is_empty() {
                done = Some(std::mem::take(&mut self.current));
            }
            self.current.clear();
            self.started = true;
        }
        if self.started {
            self.current.extend(p.samples.iter().filter(|s| s.range > 0.0));
        }
        done
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_packet_round_trips_with_interpolated_corrected_angles() {
        let raw = [2000u16, 4000, 0, 8000];
        let bytes = encode_packet(false, 10.0, 13.0, &raw);
        let mut p = Parser::new();
        let pk = p.push(&bytes);
        assert_eq!(pk.len(), 1);
        let s = &pk[0].samples;
        assert_eq!(s.len(), 4);
        assert!((s[0].range - 0.5).abs() < 1e-12);
        assert!((s[0].angle - (10.0 + angle_correction(500.0))).rem_euclid(360.0) < 1e-9);
        assert!((s[1].angle - (11.0 + angle_correction(1000.0))).abs() < 1e-9);
        assert_eq!(s[2].range, 0.0);
        assert!((s[2].angle - 12.0).abs() < 1e-9, "no return: no correction");
        assert_eq!(
            p.stats,
            Stats {
                packets: 1,
                bad_packets: 0,
                skipped_bytes: 0
            }
        );
    }

    #[test]
    fn the_correction_is_the_documented_formula() {
        // At 155.3 mm it vanishes; nearer it is positive, farther negative.
        assert!(angle_correction(155.3).abs() < 1e-12);
        assert!(angle_correction(100.0) > 0.0);
        let c = angle_correction(500.0);
        assert!((c - (21.8f64 * (155.3 - 500.0) / (155.3 * 500.0)).atan().to_degrees()).abs() < 1e-12);
        assert!((c + 5.53).abs() < 0.01, "{c}");
    }

    #[test]
    fn a_torn_stream_resynchronises_and_counts_bad_packets() {
        let good = encode_packet(true, 0.0, 0.0, &[1000]);
        let other = encode_packet(false, 1.0, 5.0, &[1000, 1100, 1200]);
        let mut corrupt = other.clone();
        corrupt[12] ^= 0x40;
        let mut stream = START_RESPONSE.to_vec();
        stream.extend(&good);
        stream.extend(&corrupt);
        stream.extend(&other[..5]); // torn: the rest never comes
        stream.extend(&[0x13, 0x37]);
        stream.extend(&other);
        let mut p = Parser::new();
        // Fed a byte at a time, as a serial port may deliver it.
        let mut got = Vec::new();
        for b in &stream {
            got.extend(p.push(std::slice::from_ref(b)));
        }
        assert_eq!(got.len(), 2, "the good packet and the last one");
        assert!(got[0].start && !got[1].start);
        assert_eq!(got[1].samples.len(), 3);
        assert!(p.stats.bad_packets >= 1, "{:?}", p.stats);
        assert!(p.stats.skipped_bytes >= 7, "{:?}", p.stats);
        // Garbage alone neither panics nor grows the buffer.
        let junk: Vec<u8> = (0..100_000u32).map(|i| (i * 7 % 251) as u8).collect();
        p.push(&junk);
        assert!(p.buf.len() <= 4096);
    }

    #[test]
    fn scans_run_from_start_packet_to_start_packet() {
        let mut sc = Scanner::new();
        let pk = |start: bool, n: usize| Packet {
            start,
            samples: vec![
                Sample {
                    angle: 1.0,
                    range: 1.0
                };
                n
            ],
        };
        assert!(
            sc.push(&pk(false, 5)).is_none(),
            "before the first start: dropped"
        );
        assert!(sc.push(&pk(true, 1)).is_none());
        assert!(sc.push(&pk(false, 40)).is_none());
        let scan = sc.push(&pk(true, 1)).unwrap();
        assert_eq!(scan.len(), 41);
    }
}
