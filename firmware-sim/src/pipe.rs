//! The standard output of a child process read with deadlines: a thread forwards what
//! the child writes, and [`Incoming::take`] waits for exactly the bytes a reply needs, at
//! most a given time, so that a child that hangs is noticed instead of waited for. Shared
//! by the Gymnasium bridge and the processor-in-the-loop target.

use std::io::Read;
use std::sync::mpsc::{Receiver, RecvTimeoutError, channel};
use std::time::{Duration, Instant};

/// Why [`Incoming::take`] got no reply.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Silence {
    /// Nothing came in time.
    Timeout,
    /// The child closed its output (it exited).
    Closed,
}

/// What a child has written and not yet been taken.
pub struct Incoming {
    chunks: Receiver<Vec<u8>>,
    pending: Vec<u8>,
}

impl Incoming {
    /// Starts forwarding `output` (a child's standard output).
    pub fn new(mut output: impl Read + Send + 'static) -> Self {
        let (tx, chunks) = channel();
        std::thread::spawn(move || {
            let mut buf = vec![0u8; 1 << 16];
            while let Ok(n @ 1..) = output.read(&mut buf) {
                if tx.send(buf[..n].to_vec()).is_err() {
                    break;
                }
            }
        });
        Self {
            chunks,
            pending: Vec::new(),
        }
    }

    /// The next `n` bytes, waiting at most `timeout` for them.
    ///
    /// # Errors
    /// [`Silence`]: they did not come in time, or the child closed its output.
    pub fn take(&mut self, n: usize, timeout: Duration) -> Result<Vec<u8>, Silence> {
        let deadline = Instant::now() + timeout;
        while self.pending.len() < n {
            let left = deadline.saturating_duration_since(Instant::now());
            match self.chunks.recv_timeout(left) {
                Ok(chunk) => self.pending.extend_from_slice(&chunk),
                Err(RecvTimeoutError::Timeout) => return Err(Silence::Timeout),
                Err(RecvTimeoutError::Disconnected) => return Err(Silence::Closed),
            }
        }
        Ok(self.pending.drain(..n).collect())
    }
}
