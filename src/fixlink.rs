//! The signed fix link from the ground station (`track`) to the drone (`fly`), over UDP (Wi-Fi)
//! and a serial backup radio, and the standoff `fly` sends back.
//!
//! Every frame is 82 bytes, little-endian, authenticated with HMAC-SHA256 under a shared key:
//!
//! | bytes | field | meaning |
//! |---|---|---|
//! | 4 | magic | `MFX` and version 1 |
//! | 1 | kind | 1 = a fix (`x`, `y`, `quality`), 2 = a standoff (`x` = metres from the wall) |
//! | 1 | flags | 0 |
//! | 8 | session | random per sender start |
//! | 8 | seq | counts up from 1 within a session |
//! | 8 | t | capture time, Unix seconds (f64) |
//! | 8, 8 | x, y | metres, wall frame (f64) |
//! | 4 | quality | 0-1 (f32) |
//! | 32 | mac | HMAC-SHA256 of the 50 bytes before it |
//!
//! A receiver ([`Verifier`]) rejects, and counts: frames that are not 82 bytes with the magic
//! (malformed), a wrong MAC (tampered, or corrupted on the radio), a sequence number not above
//! the last accepted one of the same session, or a new session whose time is not after the last
//! accepted frame's (replayed), and a capture time more than [`Verifier::max_age`] from the
//! receiver's clock either way (stale: the two machines' clocks must agree, e.g. by NTP).
//! The key ([`Key`]) is read from a file of at least 32 bytes (raw, or hex text) and never
//! printed: its `Debug` shows only its length.
//!
//! On the serial link frames are written back to back; [`Deframer`] finds them by the magic
//! and the MAC, so a torn or noisy stream costs only the frames it touched.

use crate::error::{Error, Result, Warning};
use hmac::{KeyInit, Mac};
use std::path::Path;

type HmacSha256 = hmac::Hmac<sha2::Sha256>;

/// Frame length, bytes.
pub const FRAME_LEN: usize = 82;

/// The backup radio's serial speed, baud, on both ends (`track --serial-baud`, `fly
/// --fixes-baud`), one value so the two defaults cannot drift apart (115200, the usual ESP32
/// UART speed).
pub const BACKUP_BAUD: u32 = 115_200;

const BODY_LEN: usize = 50;
const MAGIC: [u8; 4] = *b"MFX\x01";
/// Shortest key accepted, bytes.
pub const MIN_KEY: usize = 32;

/// A shared secret. Never printed.
#[derive(Clone, PartialEq, Eq)]
pub struct Key(Vec<u8>);

impl std::fmt::Debug for Key {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Key(<{} bytes, redacted>)", self.0.len())
    }
}

impl Key {
    /// A key from bytes; refuses fewer than [`MIN_KEY`].
    pub fn new(bytes: Vec<u8>) -> Result<Key> {
        if bytes.len() < MIN_KEY {
            return Err(Error::invalid(
                "",
                format!(
                    "the key holds {} bytes; at least {MIN_KEY} are needed (make one with `head -c 32 /dev/urandom > fix.key`)",
                    bytes.len()
                ),
            ));
        }
        Ok(Key(bytes))
    }

    /// Reads a key file: hex text (64 or more hex digits, whitespace ignored) or raw bytes.
    /// A missing file is bad input (exit 2); a warning says when others may read it.
    pub fn from_file(path: &Path) -> Result<(Key, Option<Warning>)> {
        let name = path.display().to_string();
        let bytes = match std::fs::read(path) {
            Ok(b) => b,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
                return Err(Error::invalid("", "the key file does not exist").in_file(&name));
            }
            Err(e) => return Err(Error::read(path, e)),
        };
        let text: Vec<u8> = bytes
            .iter()
            .copied()
            .filter(|b| !b.is_ascii_whitespace())
            .collect();
        let is_hex = text.len() >= 2 * MIN_KEY
            && text.len().is_multiple_of(2)
            && text.iter().all(u8::is_ascii_hexdigit);
        let raw = if is_hex {
            text.chunks(2)
                .map(|c| u8::from_str_radix(std::str::from_utf8(c).unwrap_or("00"), 16).unwrap_or(0))
                .collect()
        } else {
            bytes
        };
        let key = Key::new(raw).map_err(|e| e.in_file(&name))?;
        Ok((key, loose_permissions(path, &name)))
    }
}

#[cfg(unix)]
fn loose_permissions(path: &Path, name: &str) -> Option<Warning> {
    use std::os::unix::fs::PermissionsExt;
    let mode = std::fs::metadata(path).ok()?.permissions().mode();
    (mode & 0o077 != 0).then(|| {
        Warning::new(
            name,
            format!(
                "the key file is readable by others (mode {:o}); `chmod 600` it",
                mode & 0o777
            ),
        )
    })
}

#[cfg(not(unix))]
fn loose_permissions(_: &Path, _: &str) -> Option<Warning> {
    None
}

/// What a frame carries.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// A camera fix.
    Fix,
    /// The drone's measured standoff, from `fly` to `track`.
    Standoff,
}

/// A verified (or to-be-signed) message.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Message {
    /// What it is.
    pub kind: Kind,
    /// The sender's session.
    pub session: u64,
    /// Sequence number within the session.
    pub seq: u64,
    /// Capture time, Unix seconds.
    pub t: f64,
    /// Wall x, metres (the standoff for [`Kind::Standoff`]).
    pub x: f64,
    /// Wall y, metres.
    pub y: f64,
    /// Quality, 0-1.
    pub quality: f32,
}

/// The current Unix time, seconds.
pub fn now() -> f64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0.0, |d| d.as_secs_f64())
}

/// Signs outgoing frames for one session.
#[derive(Debug, Clone)]
pub struct Signer {
    key: Key,
    session: u64,
    seq: u64,
}

impl Signer {
    /// A signer with a fresh session id (from the clock and the process id: unique, not
    /// secret).
    pub fn new(key: Key) -> Signer {
        let t = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_nanos() as u64);
        let mut z = t ^ (u64::from(std::process::id()) << 32);
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        Signer::with_session(key, z ^ (z >> 31))
    }

    /// A signer with a given session id (tests).
    pub fn with_session(key: Key, session: u64) -> Signer {
        Signer { key, session, seq: 0 }
    }

    /// The next frame.
    pub fn sign(&mut self, kind: Kind, t: f64, x: f64, y: f64, quality: f32) -> [u8; FRAME_LEN] {
        self.seq += 1;
        let mut f = [0u8; FRAME_LEN];
        f[..4].copy_from_slice(&MAGIC);
        f[4] = match kind {
            Kind::Fix => 1,
            Kind::Standoff => 2,
        };
        f[5] = 0;
        f[6..14].copy_from_slice(&self.session.to_le_bytes());
        f[14..22].copy_from_slice(&self.seq.to_le_bytes());
        f[22..30].copy_from_slice(&t.to_le_bytes());
        f[30..38].copy_from_slice(&x.to_le_bytes());
        f[38..46].copy_from_slice(&y.to_le_bytes());
        f[46..50].copy_from_slice(&quality.to_le_bytes());
        let mut mac =
            <HmacSha256 as KeyInit>::new_from_slice(&self.key.0).expect("HMAC takes any key length");
        mac.update(&f[..BODY_LEN]);
        f[BODY_LEN..].copy_from_slice(&mac.finalize().into_bytes());
        f
    }
}

/// Why a frame was rejected.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Reject {
    /// Not a frame (length, magic, kind).
    Malformed,
    /// The MAC does not match: tampered with, corrupted, or another key.
    Tampered,
    /// Seen before (or older than what was accepted).
    Replayed,
    /// Too old or from the future.
    Stale,
}

/// Counts of accepted and rejected frames.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct Counts {
    /// Accepted.
    pub accepted: u64,
    /// Malformed.
    pub malformed: u64,
    /// Tampered or corrupted.
    pub tampered: u64,
    /// Replayed.
    pub replayed: u64,
    /// Stale.
    pub stale: u64,
}

impl Counts {
    /// Rejected frames in all.
    pub fn rejected(&self) -> u64 {
        self.malformed + self.tampered + self.replayed + self.stale
    }
}

/// Checks incoming frames.
#[derive(Debug, Clone)]
pub struct Verifier {
    key: Key,
    /// Largest difference between a frame's capture time and the receiver's clock, s.
    pub max_age: f64,
    last: Option<(u64, u64, f64)>,
    /// What it has seen.
    pub counts: Counts,
    reported: Counts,
    next_report: f64,
}

impl Verifier {
    /// A verifier accepting frames at most `max_age` seconds old.
    pub fn new(key: Key, max_age: f64) -> Verifier {
        Verifier {
            key,
            max_age,
            last: None,
            counts: Counts::default(),
            reported: Counts::default(),
            next_report: f64::NEG_INFINITY,
        }
    }

    /// Verifies a frame received at `now` (Unix seconds).
    pub fn verify(&mut self, frame: &[u8], now: f64) -> std::result::Result<Message, Reject> {
        let r = self.check(frame, now);
        match r {
            Ok(_) => self.counts.accepted += 1,
            Err(Reject::Malformed) => self.counts.malformed += 1,
            Err(Reject::Tampered) => self.counts.tampered += 1,
            Err(Reject::Replayed) => self.counts.replayed += 1,
            Err(Reject::Stale) => self.counts.stale += 1,
        }
        r
    }

    fn check(&mut self, f: &[u8], now: f64) -> std::result::Result<Message, Reject> {
        if f.len() != FRAME_LEN || f[..4] != MAGIC {
            return Err(Reject::Malformed);
        }
        let mut mac =
            <HmacSha256 as KeyInit>::new_from_slice(&self.key.0).expect("HMAC takes any key length");
        mac.update(&f[..BODY_LEN]);
        // Constant-time comparison.
        mac.verify_slice(&f[BODY_LEN..]).map_err(|_| Reject::Tampered)?;
        let u64_at = |i: usize| u64::from_le_bytes(f[i..i + 8].try_into().expect("8 bytes"));
        let f64_at = |i: usize| f64::from_le_bytes(f[i..i + 8].try_into().expect("8 bytes"));
        let kind = match f[4] {
            1 => Kind::Fix,
            2 => Kind::Standoff,
            _ => return Err(Reject::Malformed),
        };
        let m = Message {
            kind,
            session: u64_at(6),
            seq: u64_at(14),
            t: f64_at(22),
            x: f64_at(30),
            y: f64_at(38),
            quality: f32::from_le_bytes(f[46..50].try_into().expect("4 bytes")),
        };
        if ![m.t, m.x, m.y, f64::from(m.quality)]
            .iter()
            .all(|v| v.is_finite())
        {
            return Err(Reject::Malformed);
        }
        if let Some((session, seq, t)) = self.last {
            let fresh = if m.session == session {
                m.seq > seq
            } else {
                m.t > t
            };
            if !fresh {
                return Err(Reject::Replayed);
            }
        }
        if (now - m.t).abs() > self.max_age {
            return Err(Reject::Stale);
        }
        self.last = Some((m.session, m.seq, m.t));
        Ok(m)
    }

    /// A grouped warning of the frames rejected since the last one, at most one every
    /// `period` seconds (so a flood of bad frames cannot flood stderr); `None` when there is
    /// nothing new or it is too soon.
    pub fn warning(&mut self, now: f64, period: f64) -> Option<Warning> {
        let c = self.counts;
        let new = Counts {
            accepted: c.accepted - self.reported.accepted,
            malformed: c.malformed - self.reported.malformed,
            tampered: c.tampered - self.reported.tampered,
            replayed: c.replayed - self.reported.replayed,
            stale: c.stale - self.reported.stale,
        };
        if new.rejected() == 0 || now < self.next_report {
            return None;
        }
        self.reported = c;
        self.next_report = now + period;
        let parts: Vec<String> = [
            ("tampered or corrupted", new.tampered),
            ("replayed", new.replayed),
            ("stale", new.stale),
            ("malformed", new.malformed),
        ]
        .iter()
        .filter(|(_, n)| *n > 0)
        .map(|(k, n)| format!("{n} {k}"))
        .collect();
        Some(Warning::new(
            "fix link",
            format!(
                "{} frames rejected ({}); {} accepted in all",
                new.rejected(),
                parts.join(", "),
                c.accepted
            ),
        ))
    }
}

/// Finds frames in a byte stream (the serial backup link).
#[derive(Debug, Default, Clone)]
pub struct Deframer {
    buf: Vec<u8>,
    /// Bytes skipped looking for frames.
    pub skipped: u64,
}

impl Deframer {
    /// An empty deframer.
    pub fn new() -> Deframer {
        Deframer::default()
    }

    /// Adds bytes; returns the messages of the frames they complete, verified by `v` (whose
    /// counts record the rejections).
    pub fn push(&mut self, bytes: &[u8], v: &mut Verifier, now: f64) -> Vec<Message> {
        self.buf.extend_from_slice(bytes);
        let mut out = Vec::new();
        let mut pos = 0;
        while let Some(i) = self.buf[pos..].windows(4).position(|w| w == MAGIC) {
            self.skipped += i as u64;
            pos += i;
            if self.buf.len() < pos + FRAME_LEN {
                break;
            }
            match v.verify(&self.buf[pos..pos + FRAME_LEN], now) {
                Ok(m) => {
                    out.push(m);
                    pos += FRAME_LEN;
                }
                // A frame torn on the radio: look for the next magic inside it.
                Err(Reject::Tampered | Reject::Malformed) => pos += 4,
                Err(_) => pos += FRAME_LEN,
            }
        }
        if self.buf[pos..].windows(4).all(|w| w != MAGIC) {
            // Keep at most a magic's length of tail: it may be a frame's start.
            let keep = (self.buf.len() - pos).min(3);
            self.skipped += (self.buf.len() - pos - keep) as u64;
            pos = self.buf.len() - keep;
        }
        self.buf.drain(..pos);
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn key() -> Key {
        Key::new((0u8..32).collect()).unwrap()
    }

    #[test]
    fn a_signed_fix_verifies_and_round_trips() {
        let mut s = Signer::with_session(key(), 42);
        let f = s.sign(Kind::Fix, 100.0, 1.25, 2.5, 0.9);
        let mut v = Verifier::new(key(), 0.2);
        let m = v.verify(&f, 100.05).unwrap();
        assert_eq!(
            (m.kind, m.session, m.seq, m.t, m.x, m.y, m.quality),
            (Kind::Fix, 42, 1, 100.0, 1.25, 2.5, 0.9)
        );
        assert_eq!(v.counts.accepted, 1);
    }

    #[test]
    fn tampered_replayed_and_stale_frames_are_rejected_and_counted() {
        let mut s = Signer::with_session(key(), 1);
        let mut v = Verifier::new(key(), 0.2);
        let f1 = s.sign(Kind::Fix, 10.0, 1.0, 1.0, 1.0);
        let f2 = s.sign(Kind::Fix, 10.02, 1.0, 1.1, 1.0);
        assert!(v.verify(&f1, 10.01).is_ok());
        let mut bad = f2;
        bad[31] ^= 1; // x changed in flight
        assert_eq!(v.verify(&bad, 10.03), Err(Reject::Tampered));
        assert!(v.verify(&f2, 10.03).is_ok());
        assert_eq!(v.verify(&f1, 10.04), Err(Reject::Replayed), "an old frame again");
        assert_eq!(
            v.verify(&f2, 10.04),
            Err(Reject::Replayed),
            "the same frame again"
        );
        let late = s.sign(Kind::Fix, 10.5, 1.0, 1.0, 1.0);
        assert_eq!(v.verify(&late, 11.0), Err(Reject::Stale));
        let other_key = Key::new(vec![7; 32]).unwrap();
        let forged = Signer::with_session(other_key, 1).sign(Kind::Fix, 11.0, 0.0, 0.0, 1.0);
        assert_eq!(v.verify(&forged, 11.0), Err(Reject::Tampered));
        assert_eq!(v.verify(&f1[..40], 11.0), Err(Reject::Malformed));
        // A restarted sender (new session) is accepted while its frames are fresh and newer.
        let mut s2 = Signer::with_session(key(), 2);
        assert!(v.verify(&s2.sign(Kind::Fix, 12.0, 0.0, 0.0, 1.0), 12.0).is_ok());
        // ...and the old session's frames are now replays even within the age.
        let mut s_old = Signer::with_session(key(), 1);
        for _ in 0..5 {
            s_old.sign(Kind::Fix, 0.0, 0.0, 0.0, 0.0);
        }
        assert_eq!(
            v.verify(&s_old.sign(Kind::Fix, 11.99, 0.0, 0.0, 1.0), 12.0),
            Err(Reject::Replayed)
        );
        assert_eq!(
            v.counts,
            Counts {
                accepted: 3,
                malformed: 1,
                tampered: 2,
                replayed: 3,
                stale: 1
            }
        );
        let w = v.warning(12.0, 10.0).unwrap().to_string();
        assert!(
            w.contains("7 frames rejected (2 tampered or corrupted, 3 replayed, 1 stale, 1 malformed)"),
            "{w}"
        );
        assert!(v.warning(12.5, 10.0).is_none(), "nothing new");
    }

    #[test]
    fn the_key_is_never_shown_and_short_or_missing_keys_are_refused() {
        let k = key();
        let shown = format!("{k:?}");
        assert!(
            !shown.contains("1, 2, 3") && shown.contains("redacted"),
            "{shown}"
        );
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("short.key");
        std::fs::write(&p, b"0123456789").unwrap();
        let e = Key::from_file(&p).unwrap_err();
        assert!(e.to_string().contains("holds 10 bytes; at least 32"), "{e}");
        assert_eq!(e.exit_code(), 2);
        let e = Key::from_file(&dir.path().join("none.key")).unwrap_err();
        assert!(
            e.to_string().ends_with("none.key: the key file does not exist"),
            "{e}"
        );
        assert_eq!(e.exit_code(), 2);
        let hex = dir.path().join("hex.key");
        std::fs::write(
            &hex,
            "00112233445566778899aabbccddeeff00112233445566778899aabbccddeeff\n",
        )
        .unwrap();
        let (k, _) = Key::from_file(&hex).unwrap();
        assert_eq!(k.0.len(), 32);
        assert_eq!(k.0[1], 0x11);
    }

    #[test]
    fn frames_are_found_in_a_noisy_serial_stream() {
        let mut s = Signer::with_session(key(), 5);
        let mut v = Verifier::new(key(), 1.0);
        let mut stream = vec![0x00, 0x4d, 0x46];
        stream.extend(s.sign(Kind::Fix, 1.0, 1.0, 0.0, 1.0));
        let mut torn = s.sign(Kind::Fix, 1.1, 2.0, 0.0, 1.0).to_vec();
        torn.truncate(30);
        stream.extend(torn);
        stream.extend(s.sign(Kind::Fix, 1.2, 3.0, 0.0, 1.0));
        let mut d = Deframer::new();
        let mut got = Vec::new();
        for chunk in stream.chunks(7) {
            got.extend(d.push(chunk, &mut v, 1.2));
        }
        assert_eq!(got.iter().map(|m| m.x).collect::<Vec<_>>(), vec![1.0, 3.0]);
        assert_eq!(v.counts.tampered, 1, "the torn frame");
    }
}
