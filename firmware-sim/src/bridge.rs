//! Real Gymnasium environments in a Python child process, behind the same [`Env`]
//! interface as the built-in plants: `make("gym:LunarLanderContinuous-v3")`.
//!
//! The child runs `bridge/gym_bridge.py` (embedded in this crate and passed with
//! `python -c`, so an installed binary needs no file beside it) and speaks the compact
//! binary protocol that file documents: a JSON handshake describing the environment, then
//! fixed-size little-endian requests and replies, several environments per process
//! ([`GymBridge::spawn`] with `count > 1`) and per message ([`GymBridge::step_many`]).
//!
//! Which Python: `$TAAC_GYM_PYTHON`, else `.venv-gym/bin/python` under the current
//! directory (what `scripts/setup-gym.sh` creates), else `python3`. Every reply has a
//! deadline (`$TAAC_GYM_TIMEOUT` seconds, 60 by default): a child that hangs is killed
//! and reported, one that crashes is reported with the end of its standard error, and
//! every later call on that bridge fails with the same error rather than hanging.

use crate::env::{Env, EnvError, Spec, Step, Success};
use crate::pipe::{Incoming, Silence};
use std::collections::HashSet;
use std::io::{Read, Write};
use std::process::{Child, ChildStdin, Command, Stdio};
use std::sync::{Arc, Mutex, OnceLock};
use std::time::{Duration, Instant};

/// The child program.
pub const SCRIPT: &str = include_str!("../bridge/gym_bridge.py");
/// The prefix that selects a bridged environment in a plant name.
pub const PREFIX: &str = "gym:";
const MAGIC: &[u8; 4] = b"TGB1";
/// Bounds at or beyond this magnitude stand for infinity (JSON has none).
const INFINITE: f64 = 1e30;
/// The longest handshake or error message a child may announce: far above any real one
/// (a few hundred bytes), so that a child announcing gigabytes is a protocol error, not
/// an allocation.
const MAX_MESSAGE: usize = 1 << 20;
/// The largest observation or action a handshake may describe (the policy file's
/// dimensions are `u16`).
const MAX_DIM: usize = u16::MAX as usize;
/// Bytes of standard error kept to explain a crash.
const STDERR_TAIL: usize = 2000;

/// Why the bridge could not start or answer.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum BridgeError {
    /// The Python interpreter could not be started.
    #[error(
        "cannot start {python}: {reason} (run scripts/setup-gym.sh, or point TAAC_GYM_PYTHON at a Python with gymnasium)"
    )]
    Spawn {
        /// The interpreter tried.
        python: String,
        /// The operating system's reason.
        reason: String,
    },
    /// Python reported an error: a missing package, an unknown id, a failed step.
    #[error("gym:{id}: {message}")]
    Remote {
        /// The environment id.
        id: String,
        /// Python's message.
        message: String,
    },
    /// No reply before the deadline; the child was killed.
    #[error("gym:{id}: no reply within {seconds} s; the Python process was stopped")]
    Timeout {
        /// The environment id.
        id: String,
        /// The deadline.
        seconds: u64,
    },
    /// The child exited.
    #[error("gym:{id}: the Python process exited ({status}){stderr}")]
    Exited {
        /// The environment id.
        id: String,
        /// How it exited.
        status: String,
        /// The end of its standard error, prefixed with ": ", or empty.
        stderr: String,
    },
    /// The child's bytes do not follow the protocol.
    #[error("gym:{id}: protocol error: {reason}")]
    Protocol {
        /// The environment id.
        id: String,
        /// What was wrong.
        reason: String,
    },
}

/// The handshake's description of the environment.
#[derive(Debug, serde::Deserialize)]
struct Handshake {
    obs_dim: usize,
    obs_low: Vec<f64>,
    obs_high: Vec<f64>,
    action_low: Vec<f32>,
    action_high: Vec<f32>,
    max_steps: u32,
    reward_threshold: Option<f64>,
    dt: f64,
    versions: std::collections::BTreeMap<String, String>,
}

/// `s` as a `&'static str`, each distinct text leaked once: [`Spec`] names are static
/// (the built-in plants' are literals), and a process bridges a handful of ids at most.
fn intern(s: String) -> &'static str {
    static SEEN: OnceLock<Mutex<HashSet<&'static str>>> = OnceLock::new();
    let mut seen = SEEN
        .get_or_init(Default::default)
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner);
    if let Some(&old) = seen.get(s.as_str()) {
        return old;
    }
    let new: &'static str = Box::leak(s.into_boxed_str());
    seen.insert(new);
    new
}

/// The Python interpreter the bridge starts: `$TAAC_GYM_PYTHON`; else the
/// `.venv-gym/bin/python` of the current directory or of a directory above this program
/// (so `cargo run` and `target/release/...` find the repository's venv); else `python3`.
pub fn python() -> String {
    if let Ok(p) = std::env::var("TAAC_GYM_PYTHON") {
        return p;
    }
    let venv = std::path::Path::new(".venv-gym/bin/python");
    let exe = std::env::current_exe().unwrap_or_default();
    let candidates = std::iter::once(std::path::PathBuf::new())
        .chain(exe.ancestors().skip(1).map(std::path::Path::to_path_buf));
    for dir in candidates {
        let path = dir.join(venv);
        if path.exists() {
            return path.display().to_string();
        }
    }
    "python3".into()
}

/// Whether the bridge's Python (see [`python`]) has the pinned packages; their versions.
///
/// # Errors
/// [`BridgeError::Spawn`] without an interpreter, [`BridgeError::Remote`] with Python's
/// message when a package is missing.
pub fn check() -> Result<String, BridgeError> {
    let python = python();
    let out = Command::new(&python)
        .args([
            "-c",
            "import gymnasium, Box2D, mujoco, numpy; \
             print('gymnasium', gymnasium.__version__, 'Box2D', Box2D.__version__, \
             'mujoco', mujoco.__version__, 'numpy', numpy.__version__)",
        ])
        .output()
        .map_err(|e| BridgeError::Spawn {
            python: python.clone(),
            reason: e.to_string(),
        })?;
    let text = |b: &[u8]| String::from_utf8_lossy(b).trim().to_string();
    if out.status.success() {
        Ok(text(&out.stdout))
    } else {
        let stderr = text(&out.stderr);
        Err(BridgeError::Remote {
            id: "*".into(),
            message: format!(
                "{python}: {} (run scripts/setup-gym.sh)",
                stderr.lines().last().unwrap_or("failed")
            ),
        })
    }
}

fn timeout() -> Duration {
    let seconds = std::env::var("TAAC_GYM_TIMEOUT")
        .ok()
        .and_then(|s| s.parse::<u64>().ok())
        .filter(|&s| s > 0)
        .unwrap_or(60);
    Duration::from_secs(seconds)
}

/// One Python child hosting `count` instances of one Gymnasium environment.
pub struct GymBridge {
    id: String,
    child: Child,
    stdin: ChildStdin,
    incoming: Incoming,
    stderr: Arc<Mutex<Vec<u8>>>,
    timeout: Duration,
    /// Set once the child is gone: every later call returns it.
    failed: Option<BridgeError>,
    obs_dim: usize,
    act_dim: usize,
    count: usize,
}

impl GymBridge {
    /// Starts a child hosting `count` instances of Gymnasium's `id` and reads its
    /// description of the environment.
    ///
    /// # Errors
    /// No Python, a missing package or an unknown id, a child that dies or hangs.
    pub fn spawn(id: &str, count: usize) -> Result<(Self, Spec), BridgeError> {
        Self::spawn_with(&python(), timeout(), id, count)
    }

    /// As [`GymBridge::spawn`], with this interpreter and reply deadline.
    ///
    /// # Errors
    /// See [`GymBridge::spawn`].
    pub fn spawn_with(
        python: &str,
        timeout: Duration,
        id: &str,
        count: usize,
    ) -> Result<(Self, Spec), BridgeError> {
        let mut child = Command::new(python)
            .args(["-u", "-c", SCRIPT, id, &count.max(1).to_string()])
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .map_err(|e| BridgeError::Spawn {
                python: python.to_string(),
                reason: e.to_string(),
            })?;
        let (Some(stdin), Some(stdout), Some(stderr)) =
            (child.stdin.take(), child.stdout.take(), child.stderr.take())
        else {
            let _ = child.kill();
            return Err(BridgeError::Spawn {
                python: python.to_string(),
                reason: "its standard streams could not be piped".into(),
            });
        };
        let incoming = Incoming::new(stdout);
        let tail = Arc::new(Mutex::new(Vec::new()));
        let sink = Arc::clone(&tail);
        std::thread::spawn(move || {
            let mut stderr = stderr;
            let mut buf = [0u8; 4096];
            while let Ok(n @ 1..) = stderr.read(&mut buf) {
                let mut t = sink
                    .lock()
                    .unwrap_or_else(std::sync::PoisonError::into_inner);
                t.extend_from_slice(&buf[..n]);
                let excess = t.len().saturating_sub(STDERR_TAIL);
                t.drain(..excess);
            }
        });
        let mut bridge = GymBridge {
            id: id.to_string(),
            child,
            stdin,
            incoming,
            stderr: tail,
            timeout,
            failed: None,
            obs_dim: 0,
            act_dim: 0,
            count: count.max(1),
        };
        let spec = bridge.handshake()?;
        Ok((bridge, spec))
    }

    fn handshake(&mut self) -> Result<Spec, BridgeError> {
        let magic = self.take(4)?;
        if magic != MAGIC {
            return Err(self.fail_protocol(format!("expected the handshake, read {magic:?}")));
        }
        let payload = self.reply(None)?;
        let h: Handshake = serde_json::from_slice(&payload)
            .map_err(|e| self.fail_protocol(format!("bad handshake: {e}")))?;
        let act_dim = h.action_low.len();
        if h.obs_dim == 0
            || act_dim == 0
            || h.action_high.len() != act_dim
            || h.obs_low.len() != h.obs_dim
            || h.obs_high.len() != h.obs_dim
        {
            return Err(self.fail_protocol("inconsistent dimensions in the handshake".into()));
        }
        if h.obs_dim > MAX_DIM || act_dim > MAX_DIM {
            return Err(self.fail_protocol(format!(
                "the handshake describes {} observations and {act_dim} actions, over the {MAX_DIM} allowed",
                h.obs_dim
            )));
        }
        let actions_ok = h
            .action_low
            .iter()
            .zip(&h.action_high)
            .all(|(l, u)| l.is_finite() && u.is_finite() && l < u);
        let obs_ok = h.obs_low.iter().zip(&h.obs_high).all(|(l, u)| l <= u);
        if !actions_ok || !obs_ok {
            return Err(self.fail_protocol(
                "the handshake's bounds are not low < high (finite, for actions)".into(),
            ));
        }
        if !(h.dt.is_finite() && h.dt > 0.0) || h.max_steps == 0 {
            return Err(self.fail_protocol(format!(
                "the handshake's dt ({}) must be positive and its max_steps ({}) at least 1",
                h.dt, h.max_steps
            )));
        }
        self.obs_dim = h.obs_dim;
        self.act_dim = act_dim;
        let bound = |v: &[f64]| -> Vec<f32> {
            v.iter()
                .map(|&x| match x {
                    x if x >= INFINITE => f32::INFINITY,
                    x if x <= -INFINITE => f32::NEG_INFINITY,
                    x => x as f32,
                })
                .collect()
        };
        let versions: Vec<String> = h.versions.iter().map(|(k, v)| format!("{k} {v}")).collect();
        Ok(Spec {
            name: intern(format!("{PREFIX}{}", self.id)),
            description: intern(format!(
                "Gymnasium's {} in a Python child process ({})",
                self.id,
                versions.join(", ")
            )),
            obs_dim: h.obs_dim,
            obs_low: bound(&h.obs_low),
            obs_high: bound(&h.obs_high),
            // Gymnasium's spaces do not name their channels
            obs_labels: &[],
            action_labels: &[],
            action_low: h.action_low,
            action_high: h.action_high,
            max_steps: h.max_steps,
            dt: h.dt,
            success: h
                .reward_threshold
                .map_or(Success::Unspecified, Success::ReturnAtLeast),
            reward_threshold: h.reward_threshold,
        })
    }

    /// Environments this child hosts.
    pub fn count(&self) -> usize {
        self.count
    }

    /// Resets instance `index` with `seed`; writes its first observation into `obs`.
    ///
    /// # Errors
    /// See [`GymBridge::spawn`]; also an index out of range (a [`BridgeError::Remote`]).
    pub fn reset(&mut self, index: usize, seed: u64, obs: &mut [f32]) -> Result<(), BridgeError> {
        let mut msg = Vec::with_capacity(13);
        msg.push(b'R');
        msg.extend_from_slice(&(index as u32).to_le_bytes());
        msg.extend_from_slice(&seed.to_le_bytes());
        self.send(&msg)?;
        let reply = self.reply(Some(4 * self.obs_dim))?;
        read_f32s(&reply, obs);
        Ok(())
    }

    /// Steps several instances in one message: `actions[k] = (index, action in the
    /// environment's units)`; observation `k` goes to `obs[k * obs_dim..]`, step `k` to
    /// `steps[k]`.
    ///
    /// # Errors
    /// See [`GymBridge::spawn`]; also a Python exception in `step`, and buffers or
    /// actions of the wrong size ([`BridgeError::Protocol`], nothing sent).
    pub fn step_many(
        &mut self,
        actions: &[(usize, &[f32])],
        obs: &mut [f32],
        steps: &mut [Step],
    ) -> Result<(), BridgeError> {
        let n = actions.len();
        if obs.len() < n * self.obs_dim
            || steps.len() < n
            || actions.iter().any(|(_, a)| a.len() != self.act_dim)
        {
            return Err(BridgeError::Protocol {
                id: self.id.clone(),
                reason: format!(
                    "step_many of {n} environments needs {n} actions of {} values, {} observation values and {n} steps",
                    self.act_dim,
                    n * self.obs_dim
                ),
            });
        }
        let mut msg = Vec::with_capacity(5 + n * (4 + 4 * self.act_dim));
        msg.push(b'S');
        msg.extend_from_slice(&(actions.len() as u32).to_le_bytes());
        for &(index, action) in actions {
            msg.extend_from_slice(&(index as u32).to_le_bytes());
            for &a in action {
                msg.extend_from_slice(&a.to_le_bytes());
            }
        }
        self.send(&msg)?;
        let row = 4 * self.obs_dim + 9;
        let reply = self.reply(Some(row * actions.len()))?;
        for (k, chunk) in reply.chunks_exact(row).enumerate() {
            let (o, rest) = chunk.split_at(4 * self.obs_dim);
            read_f32s(o, &mut obs[k * self.obs_dim..(k + 1) * self.obs_dim]);
            let reward = f64::from_le_bytes(rest[..8].try_into().unwrap_or([0; 8]));
            steps[k] = Step {
                reward,
                terminated: rest[8] & 1 != 0,
                truncated: rest[8] & 2 != 0,
            };
        }
        Ok(())
    }

    fn send(&mut self, msg: &[u8]) -> Result<(), BridgeError> {
        if let Some(e) = &self.failed {
            return Err(e.clone());
        }
        if self
            .stdin
            .write_all(msg)
            .and_then(|()| self.stdin.flush())
            .is_err()
        {
            return Err(self.fail_exited());
        }
        Ok(())
    }

    /// Reads one reply: a status byte, then `len` bytes (or, with `None`, a length
    /// and that many bytes); status 1 carries Python's error message.
    fn reply(&mut self, len: Option<usize>) -> Result<Vec<u8>, BridgeError> {
        let status = self.take(1)?[0];
        let sized = |this: &mut Self| -> Result<Vec<u8>, BridgeError> {
            let n = u32::from_le_bytes(this.take(4)?.try_into().unwrap_or([0; 4])) as usize;
            if n > MAX_MESSAGE {
                return Err(this.fail_protocol(format!(
                    "a message of {n} bytes announced, over the {MAX_MESSAGE} allowed"
                )));
            }
            this.take(n)
        };
        match (status, len) {
            (0, Some(n)) => self.take(n),
            (0, None) => sized(self),
            (1, _) => {
                let message = String::from_utf8_lossy(&sized(self)?).into_owned();
                Err(BridgeError::Remote {
                    id: self.id.clone(),
                    message,
                })
            }
            (other, _) => Err(self.fail_protocol(format!("status byte {other}"))),
        }
    }

    /// The next `n` bytes from the child, waiting at most the timeout.
    fn take(&mut self, n: usize) -> Result<Vec<u8>, BridgeError> {
        if let Some(e) = &self.failed {
            return Err(e.clone());
        }
        match self.incoming.take(n, self.timeout) {
            Ok(bytes) => Ok(bytes),
            Err(Silence::Timeout) => {
                let _ = self.child.kill();
                let _ = self.child.wait();
                Err(self.fail(BridgeError::Timeout {
                    id: self.id.clone(),
                    seconds: self.timeout.as_secs(),
                }))
            }
            Err(Silence::Closed) => Err(self.fail_exited()),
        }
    }

    fn fail(&mut self, e: BridgeError) -> BridgeError {
        self.failed = Some(e.clone());
        e
    }

    fn fail_protocol(&mut self, reason: String) -> BridgeError {
        let _ = self.child.kill();
        let _ = self.child.wait();
        self.fail(BridgeError::Protocol {
            id: self.id.clone(),
            reason,
        })
    }

    fn fail_exited(&mut self) -> BridgeError {
        let status = match self.child.wait() {
            Ok(s) => s.to_string(),
            Err(e) => e.to_string(),
        };
        // the stderr reader may still be draining the pipe
        std::thread::sleep(Duration::from_millis(50));
        let tail = self
            .stderr
            .lock()
            .map(|t| String::from_utf8_lossy(&t).into_owned())
            .unwrap_or_default();
        let last = tail.trim().lines().last().unwrap_or("").to_string();
        self.fail(BridgeError::Exited {
            id: self.id.clone(),
            status,
            stderr: if last.is_empty() {
                String::new()
            } else {
                format!(": {last}")
            },
        })
    }
}

impl Drop for GymBridge {
    fn drop(&mut self) {
        if self.failed.is_none() {
            let _ = self.stdin.write_all(b"Q");
            let _ = self.stdin.flush();
            let deadline = Instant::now() + Duration::from_secs(2);
            while Instant::now() < deadline {
                if let Ok(Some(_)) = self.child.try_wait() {
                    return;
                }
                std::thread::sleep(Duration::from_millis(5));
            }
        }
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn read_f32s(bytes: &[u8], out: &mut [f32]) {
    for (o, b) in out.iter_mut().zip(bytes.chunks_exact(4)) {
        *o = f32::from_le_bytes([b[0], b[1], b[2], b[3]]);
    }
}

/// One bridged environment as an [`Env`]: actions in `[-1, 1]` scaled to the
/// environment's bounds, the [`Env`] contract enforced on this side (a finished episode
/// must be reset, with the caller's seed, so runs are reproducible).
pub struct GymEnv {
    bridge: Arc<Mutex<GymBridge>>,
    index: usize,
    spec: Spec,
    action: Vec<f32>,
    running: bool,
}

impl GymEnv {
    /// `count` environments `id` sharing one child process.
    ///
    /// # Errors
    /// See [`GymBridge::spawn`].
    pub fn many(id: &str, count: usize) -> Result<Vec<GymEnv>, BridgeError> {
        let (bridge, spec) = GymBridge::spawn(id, count)?;
        Ok(Self::handles(bridge, &spec))
    }

    /// One environment `id` in its own child process.
    ///
    /// # Errors
    /// See [`GymBridge::spawn`].
    pub fn new(id: &str) -> Result<GymEnv, BridgeError> {
        let (bridge, spec) = GymBridge::spawn(id, 1)?;
        let mut handles = Self::handles(bridge, &spec);
        Ok(handles.swap_remove(0))
    }

    /// One handle per environment of `bridge`.
    pub fn handles(bridge: GymBridge, spec: &Spec) -> Vec<GymEnv> {
        let count = bridge.count();
        let bridge = Arc::new(Mutex::new(bridge));
        (0..count)
            .map(|index| GymEnv {
                bridge: Arc::clone(&bridge),
                index,
                action: vec![0.0; spec.act_dim()],
                spec: spec.clone(),
                running: false,
            })
            .collect()
    }
}

/// The shared child, locked (a poisoned lock still holds a usable bridge: every call
/// on it checks the child's state).
fn lock(bridge: &Mutex<GymBridge>) -> std::sync::MutexGuard<'_, GymBridge> {
    bridge
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner)
}

fn bridge_error(e: BridgeError) -> EnvError {
    EnvError::Bridge(e.to_string())
}

impl Env for GymEnv {
    fn spec(&self) -> &Spec {
        &self.spec
    }

    fn reset(&mut self, seed: u64, obs: &mut [f32]) -> Result<(), EnvError> {
        if obs.len() != self.spec.obs_dim {
            return Err(EnvError::ObsBufferLength {
                plant: self.spec.name,
                expected: self.spec.obs_dim,
                found: obs.len(),
            });
        }
        self.running = false;
        let index = self.index;
        lock(&self.bridge)
            .reset(index, seed, obs)
            .map_err(bridge_error)?;
        self.running = true;
        Ok(())
    }

    fn step(&mut self, action: &[f32], obs: &mut [f32]) -> Result<Step, EnvError> {
        crate::env::check_step(&self.spec, action, obs)?;
        if !self.running {
            return Err(EnvError::NeedsReset);
        }
        crate::env::scale_action(&self.spec, action, &mut self.action);
        let mut steps = [Step {
            reward: 0.0,
            terminated: false,
            truncated: false,
        }];
        let result = lock(&self.bridge).step_many(&[(self.index, &self.action)], obs, &mut steps);
        result.map_err(|e| {
            self.running = false;
            bridge_error(e)
        })?;
        let [step] = steps;
        self.running = !(step.terminated || step.truncated);
        Ok(step)
    }
}
