//! The crew's side: keys in fly's terminal, and the voice.
//!
//! [`Keys`] reads single key presses from the terminal fly runs in (stdin when it is a
//! terminal and the plan comes from a file, else `/dev/tty`), with the terminal switched to
//! character mode (no line editing, no echo; Ctrl-C still sends SIGINT) and put back when fly
//! ends. [`Voice`] speaks through `espeak-ng`, one message at a time on its own thread, never
//! holding up the control loop; when messages pile up the oldest are dropped.

use crate::error::{Error, Result};
use std::io::Read;
use std::os::fd::{AsFd, OwnedFd};
use std::sync::mpsc::{self, Receiver, Sender};

/// Key presses from the terminal.
pub struct Keys {
    rx: Receiver<u8>,
    restore: Option<(OwnedFd, rustix::termios::Termios)>,
}

impl std::fmt::Debug for Keys {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Keys").finish_non_exhaustive()
    }
}

impl Keys {
    /// Starts reading keys; `None` when fly has no terminal.
    pub fn start(plan_on_stdin: bool) -> Option<Keys> {
        let stdin = std::io::stdin();
        let fd: OwnedFd = if !plan_on_stdin && rustix::termios::isatty(stdin.as_fd()) {
            stdin.as_fd().try_clone_to_owned().ok()?
        } else {
            let f = std::fs::OpenOptions::new().read(true).open("/dev/tty").ok()?;
            if !rustix::termios::isatty(f.as_fd()) {
                return None;
            }
            f.into()
        };
        let old = rustix::termios::tcgetattr(&fd).ok()?;
        let mut raw = old.clone();
        raw.local_modes
            .remove(rustix::termios::LocalModes::ICANON | rustix::termios::LocalModes::ECHO);
        raw.special_codes[rustix::termios::SpecialCodeIndex::VMIN] = 1;
        raw.special_codes[rustix::termios::SpecialCodeIndex::VTIME] = 0;
        let _ = rustix::termios::tcsetattr(&fd, rustix::termios::OptionalActions::Now, &raw);
        let reader = fd.try_clone().ok()?;
        let (tx, rx) = mpsc::channel();
        std::thread::Builder::new()
            .name("fly-keys".into())
            .spawn(move || {
                let mut f = std::fs::File::from(reader);
                let mut b = [0u8; 1];
                while let Ok(1) = f.read(&mut b) {
                    if tx.send(b[0]).is_err() {
                        break;
                    }
                }
            })
            .ok()?;
        Some(Keys {
            rx,
            restore: Some((fd, old)),
        })
    }

    /// The next key pressed, if any.
    pub fn try_key(&self) -> Option<u8> {
        self.rx.try_recv().ok()
    }

    /// Waits up to `timeout` for a key.
    pub fn key_timeout(&self, timeout: std::time::Duration) -> Option<u8> {
        self.rx.recv_timeout(timeout).ok()
    }
}

impl Drop for Keys {
    fn drop(&mut self) {
        if let Some((fd, old)) = self.restore.take() {
            let _ = rustix::termios::tcsetattr(&fd, rustix::termios::OptionalActions::Now, &old);
        }
    }
}

/// Speech through espeak-ng.
#[derive(Debug)]
pub struct Voice {
    tx: Option<Sender<String>>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl Voice {
    /// Starts the voice with `program` (normally `espeak-ng`); refuses when it cannot run.
    pub fn start(program: &str) -> Result<Voice> {
        let ok = std::process::Command::new(program)
            .arg("--version")
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null())
            .status()
            .map(|s| s.success())
            .unwrap_or(false);
        if !ok {
            return Err(Error::Usage(format!(
                "--voice: {program} is not installed or does not run (Debian: apt-get install espeak-ng)"
            )));
        }
        let (tx, rx) = mpsc::channel::<String>();
        let program = program.to_string();
        let thread = std::thread::Builder::new()
            .name("fly-voice".into())
            .spawn(move || {
                let mut queue: std::collections::VecDeque<String> = Default::default();
                while let Ok(m) = rx.recv() {
                    queue.push_back(m);
                    while let Ok(m) = rx.try_recv() {
                        queue.push_back(m);
                    }
                    while queue.len() > 3 {
                        queue.pop_front();
                    }
                    if let Some(m) = queue.pop_front() {
                        let _ = std::process::Command::new(&program)
                            .args(["-s", "165", "--", &m])
                            .stdout(std::process::Stdio::null())
                            .stderr(std::process::Stdio::null())
                            .status();
                    }
                }
                for m in queue {
                    let _ = std::process::Command::new(&program)
                        .args(["-s", "165", "--", &m])
                        .stdout(std::process::Stdio::null())
                        .stderr(std::process::Stdio::null())
                        .status();
                }
            })
            .map_err(|e| Error::Runtime(format!("cannot start the voice: {e}")))?;
        Ok(Voice {
            tx: Some(tx),
            thread: Some(thread),
        })
    }

    /// Queues a message to speak.
    pub fn say(&self, text: &str) {
        if let Some(tx) = &self.tx {
            let _ = tx.send(text.to_string());
        }
    }
}

impl Drop for Voice {
    fn drop(&mut self) {
        self.tx.take();
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_missing_speech_program_is_a_clear_usage_error() {
        let e = Voice::start("/nonexistent/espeak-ng").unwrap_err();
        assert_eq!(e.exit_code(), 2);
        assert!(e.to_string().contains("espeak-ng"), "{e}");
    }

    #[cfg(unix)]
    #[test]
    fn messages_are_spoken_in_order() {
        use std::os::unix::fs::PermissionsExt;
        let dir = tempfile::tempdir().unwrap();
        let said = dir.path().join("said.txt");
        let prog = dir.path().join("espeak-ng");
        std::fs::write(
            &prog,
            format!(
                "#!/bin/sh\n[ \"$1\" = --version ] && exit 0\nshift 3\necho \"$*\" >> {}\n",
                said.display()
            ),
        )
        .unwrap();
        std::fs::set_permissions(&prog, std::fs::Permissions::from_mode(0o755)).unwrap();
        let v = Voice::start(prog.to_str().unwrap()).unwrap();
        v.say("landing");
        drop(v);
        assert_eq!(std::fs::read_to_string(&said).unwrap().trim(), "landing");
    }
}
