//! Processor in the loop: the closed loop of [`crate::sil`] with every decision made by
//! the firmware build running on an emulated Cortex-M4F (`firmware-m4`'s `pil` binary
//! under `qemu-system-arm -machine mps2-an386`), over the board's UART0 on QEMU's
//! standard input and output.
//!
//! The protocol, little-endian, one request at a time:
//!
//! | request | reply |
//! |---|---|
//! | (start) | `R` |
//! | `P` len:u32, the policy file | 0, or 1 len:u8 message |
//! | `S` seed:u64: bind a decider | 0, or 1 len:u8 message |
//! | `E`: a new episode | 0 |
//! | `D` mode:u8 n:u8 obs:f32 x n | 0 switched:u8 q_repeat:f32 q_switch:f32 counts:u32 m:u8 action:f32 x m; or 2 code:u8 (the policy refused the reading) |
//! | `M`: the stack's high-water mark | bytes:u32 |
//! | `Q`: end | (QEMU exits) |
//!
//! `counts` are the SysTick counts the decision took on the target; QEMU runs with
//! `-icount shift=0` (one instruction per virtual nanosecond) and the board's SysTick
//! counts its 25 MHz core clock, so a count is 40 instructions.

use crate::pipe::{Incoming, Silence};
use crate::sil::{Decide, Decided, SilError};
use std::io::{Read, Write};
use std::path::Path;
use std::process::{Child, ChildStdin, Command, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// Instructions per SysTick count under `-icount shift=0` on mps2-an386.
pub const INSTRUCTIONS_PER_COUNT: u64 = 40;

/// How long the target may take to answer one request.
const TIMEOUT: Duration = Duration::from_secs(30);

/// The most of QEMU's own messages kept for an error (its last bytes).
const STDERR_KEPT: usize = 4096;

/// The emulator: `qemu-system-arm`, or the program `TAAC_QEMU` names (another build of
/// QEMU, or a stand-in in the tests).
fn qemu() -> std::ffi::OsString {
    std::env::var_os("TAAC_QEMU").unwrap_or_else(|| "qemu-system-arm".into())
}

/// The firmware build running in QEMU, deciding for the host's loop.
pub struct Target {
    child: Child,
    stdin: ChildStdin,
    incoming: Incoming,
    /// The last of what QEMU wrote to its standard error, for the errors.
    stderr: Arc<Mutex<Vec<u8>>>,
    /// The policy's action dimension: a reply with another count is the target's fault.
    act_dim: usize,
    /// Every decision so far, with where it was taken and its cost.
    pub timings: Vec<Timing>,
    /// Episodes started (the current one's index is this minus one).
    episodes: u32,
    /// Decisions asked for in the current episode.
    ticks: u32,
}

/// One decision the target took: which episode and tick (both from 0), and how long.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Timing {
    /// Episode of the run, from 0.
    pub episode: u32,
    /// Tick of the episode, from 0.
    pub tick: u32,
    /// Instructions the decision took (SysTick counts times [`INSTRUCTIONS_PER_COUNT`]).
    pub instructions: u64,
}

/// What the decisions of a run cost against a control period at a clock.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RealTime {
    /// Mean instructions per decision.
    pub mean: f64,
    /// The most instructions any decision took, and that decision.
    pub max: Timing,
    /// Instructions one period holds at one instruction per cycle.
    pub budget: f64,
}

impl RealTime {
    /// The costs of `timings` against `period_s` seconds at `clock_hz`; `None` for no
    /// decisions.
    pub fn of(timings: &[Timing], clock_hz: f64, period_s: f64) -> Option<Self> {
        let max = *timings.iter().max_by_key(|t| t.instructions)?;
        let total: u64 = timings.iter().map(|t| t.instructions).sum();
        Some(Self {
            mean: total as f64 / timings.len() as f64,
            max,
            budget: clock_hz * period_s,
        })
    }

    /// The share of the period the mean and the longest decision take.
    pub fn shares(&self) -> (f64, f64) {
        (
            self.mean / self.budget,
            self.max.instructions as f64 / self.budget,
        )
    }

    /// The first decision over the period, if any.
    pub fn first_overrun(timings: &[Timing], budget: f64) -> Option<Timing> {
        timings
            .iter()
            .copied()
            .find(|t| t.instructions as f64 > budget)
    }
}

impl Target {
    /// Starts `elf` in QEMU, loads `policy` into it and binds a decider seeded `seed`.
    ///
    /// # Errors
    /// QEMU cannot start, the target does not answer or refuses the file.
    pub fn start(elf: &Path, policy: &[u8], seed: u64) -> Result<Self, SilError> {
        let fail = |e: String| SilError::Target(e);
        let mut child = Command::new(qemu())
            .args([
                "-machine",
                "mps2-an386",
                "-cpu",
                "cortex-m4",
                "-display",
                "none",
            ])
            .args(["-monitor", "none", "-chardev", "stdio,id=uart,signal=off"])
            .args(["-serial", "chardev:uart", "-icount", "shift=0"])
            .args(["-semihosting-config", "enable=on,target=native", "-kernel"])
            .arg(elf)
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .map_err(|e| {
                fail(format!(
                    "cannot start {}: {e} (install qemu-system-arm; firmware-m4/README.md)",
                    qemu().to_string_lossy()
                ))
            })?;
        let (Some(stdin), Some(stdout), Some(stderr)) =
            (child.stdin.take(), child.stdout.take(), child.stderr.take())
        else {
            let _ = child.kill();
            return Err(fail("QEMU's standard streams could not be piped".into()));
        };
        let act_dim =
            taac_infer::Policy::from_bytes(policy).map_or(0, |p| usize::from(p.model().act_dim));
        let mut target = Self {
            child,
            stdin,
            incoming: Incoming::new(stdout),
            stderr: keep_tail(stderr),
            act_dim,
            timings: Vec::new(),
            episodes: 0,
            ticks: 0,
        };
        if target.take(1)? != b"R" {
            return Err(fail(format!("{} is not the PIL firmware", elf.display())));
        }
        let len =
            u32::try_from(policy.len()).map_err(|_| fail("the policy is too large".into()))?;
        let mut msg = vec![b'P'];
        msg.extend_from_slice(&len.to_le_bytes());
        msg.extend_from_slice(policy);
        target.send(&msg)?;
        target.status()?;
        let mut msg = vec![b'S'];
        msg.extend_from_slice(&seed.to_le_bytes());
        target.send(&msg)?;
        target.status()?;
        Ok(target)
    }

    /// The most stack the target has used so far (its paint's high-water mark), bytes.
    ///
    /// # Errors
    /// The target does not answer.
    pub fn stack_bytes(&mut self) -> Result<u32, SilError> {
        self.send(b"M")?;
        let b = self.take(4)?;
        Ok(u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
    }

    /// Mean instructions per decision so far.
    pub fn instructions_per_decision(&self) -> f64 {
        let total: u64 = self.timings.iter().map(|t| t.instructions).sum();
        total as f64 / self.timings.len().max(1) as f64
    }

    fn send(&mut self, bytes: &[u8]) -> Result<(), SilError> {
        self.stdin
            .write_all(bytes)
            .and_then(|()| self.stdin.flush())
            .map_err(|e| SilError::Target(format!("the target stopped listening: {e}")))
    }

    fn take(&mut self, n: usize) -> Result<Vec<u8>, SilError> {
        self.incoming.take(n, TIMEOUT).map_err(|silence| {
            let _ = self.child.kill();
            let said = self.stderr.lock().map_or_else(
                |_| String::new(),
                |s| String::from_utf8_lossy(&s).trim().to_string(),
            );
            let said = if said.is_empty() {
                String::new()
            } else {
                format!("; QEMU said: {said}")
            };
            SilError::Target(match silence {
                Silence::Timeout => format!("no answer in {} s{said}", TIMEOUT.as_secs()),
                Silence::Closed => format!("QEMU exited{said}"),
            })
        })
    }

    /// The target's message after a status 1: a length byte, then the text.
    fn message(&mut self) -> Result<SilError, SilError> {
        let n = usize::from(self.take(1)?[0]);
        Ok(SilError::Target(
            String::from_utf8_lossy(&self.take(n)?).into_owned(),
        ))
    }

    fn f32(&mut self) -> Result<f32, SilError> {
        let b = self.take(4)?;
        Ok(f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
    }

    /// A 0 reply, or the target's message.
    fn status(&mut self) -> Result<(), SilError> {
        match self.take(1)?[0] {
            0 => Ok(()),
            1 => Err(self.message()?),
            other => Err(SilError::Target(format!("status byte {other}"))),
        }
    }
}

/// Keeps the last [`STDERR_KEPT`] bytes `stream` gives, read by a thread of its own (so
/// that a child that writes much to it neither blocks nor grows this process).
fn keep_tail(mut stream: impl Read + Send + 'static) -> Arc<Mutex<Vec<u8>>> {
    let kept = Arc::new(Mutex::new(Vec::new()));
    let sink = Arc::clone(&kept);
    std::thread::spawn(move || {
        let mut buf = [0u8; 1024];
        while let Ok(n @ 1..) = stream.read(&mut buf) {
            let Ok(mut tail) = sink.lock() else { break };
            tail.extend_from_slice(&buf[..n]);
            let excess = tail.len().saturating_sub(STDERR_KEPT);
            tail.drain(..excess);
        }
    });
    kept
}

impl Decide for Target {
    fn reset(&mut self) -> Result<(), SilError> {
        self.episodes += 1;
        self.ticks = 0;
        self.send(b"E")?;
        self.status()
    }

    fn decide(&mut self, reading: &[f32]) -> Result<Option<Decided>, SilError> {
        let n = u8::try_from(reading.len())
            .map_err(|_| SilError::Target("over 255 observations".into()))?;
        let mut msg = Vec::with_capacity(3 + 4 * reading.len());
        msg.extend_from_slice(&[b'D', 0, n]);
        for x in reading {
            msg.extend_from_slice(&x.to_le_bytes());
        }
        self.send(&msg)?;
        let tick = self.ticks;
        self.ticks += 1;
        match self.take(1)?[0] {
            0 => {
                let switched = self.take(1)?[0] == 1;
                let (q_repeat, q_switch) = (self.f32()?, self.f32()?);
                let c = self.take(4)?;
                let counts = u32::from_le_bytes([c[0], c[1], c[2], c[3]]);
                self.timings.push(Timing {
                    episode: self.episodes.saturating_sub(1),
                    tick,
                    instructions: u64::from(counts) * INSTRUCTIONS_PER_COUNT,
                });
                let m = usize::from(self.take(1)?[0]);
                let action: Vec<f32> = (0..m).map(|_| self.f32()).collect::<Result<_, _>>()?;
                if m != self.act_dim {
                    return Err(SilError::Target(format!(
                        "the target answered tick {tick} with {m} action values; the policy acts on {}",
                        self.act_dim
                    )));
                }
                if let Some(i) = action.iter().position(|a| !a.is_finite()) {
                    return Err(SilError::Target(format!(
                        "the target answered tick {tick} with a non-finite action value ({} at {i})",
                        action[i]
                    )));
                }
                Ok(Some(Decided {
                    switched,
                    q_repeat,
                    q_switch,
                    action,
                }))
            }
            2 => {
                self.take(1)?;
                Ok(None)
            }
            1 => Err(self.message()?),
            other => Err(SilError::Target(format!("status byte {other}"))),
        }
    }
}

impl Drop for Target {
    fn drop(&mut self) {
        let _ = self.stdin.write_all(b"Q").and_then(|()| self.stdin.flush());
        let deadline = Instant::now() + Duration::from_secs(2);
        while Instant::now() < deadline {
            if matches!(self.child.try_wait(), Ok(Some(_))) {
                return;
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn at(episode: u32, tick: u32, instructions: u64) -> Timing {
        Timing {
            episode,
            tick,
            instructions,
        }
    }

    #[test]
    fn real_time_is_the_decisions_against_the_period_at_the_clock() {
        // 64 MHz x 20 ms = 1 280 000 instructions in a period
        let timings = [at(0, 0, 640_000), at(0, 1, 320_000), at(1, 0, 1_600_000)];
        let r = RealTime::of(&timings, 64e6, 0.02).unwrap();
        assert_eq!(r.budget, 1_280_000.0);
        assert_eq!(r.mean, 853_333.333_333_333_4);
        assert_eq!(r.max, at(1, 0, 1_600_000));
        assert_eq!(r.shares(), (853_333.333_333_333_4 / 1_280_000.0, 1.25));
        assert_eq!(
            RealTime::first_overrun(&timings, r.budget),
            Some(at(1, 0, 1_600_000))
        );
        assert_eq!(
            RealTime::first_overrun(&timings, 1_600_000.0),
            None,
            "equal is in time"
        );
        assert_eq!(RealTime::of(&[], 64e6, 0.02), None);
    }
}
