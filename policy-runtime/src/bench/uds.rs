//! A Unix-domain-socket transport carrying the same bytes as the shared-memory services, as a
//! baseline for benchmarks: the sim writes an [`ObservationSample`]'s
//! bytes ([`WireBytes::as_bytes`]) into a stream socket, the policy side reads exactly that many
//! bytes back into a sample and answers with an [`ActionSample`]'s.
//!
//! Messages have fixed sizes (the payload's), so there is no framing. Both ends block (with
//! optional timeouts). After creation, sending and receiving do not allocate (one buffer of the
//! largest payload's size is kept per channel).

use std::io::{self, Read, Write};
use std::os::unix::net::{UnixListener, UnixStream};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use thiserror::Error;

use shared_types::wire::{
    ActionSample, ControlRequest, ControlResponse, ObservationSample, SampleError, WireBytes,
};

/// Size of the largest payload.
const MAX_PAYLOAD: usize = max_usize(
    max_usize(size_of::<ObservationSample>(), size_of::<ActionSample>()),
    max_usize(size_of::<ControlRequest>(), size_of::<ControlResponse>()),
);

const fn max_usize(a: usize, b: usize) -> usize {
    if a > b {
        a
    } else {
        b
    }
}

/// Why a socket operation failed.
#[derive(Debug, Error)]
pub enum UdsError {
    /// An I/O error (a timeout shows as `WouldBlock` or `TimedOut`; a peer that closed its end
    /// as `UnexpectedEof` or `BrokenPipe`).
    #[error("unix socket {what} `{path}`: {source}")]
    Io {
        /// The operation (`bind`, `accept`, `connect`, `send`, `receive`, `configure`).
        what: &'static str,
        /// Socket path (empty for a socket pair).
        path: String,
        /// The error.
        source: io::Error,
    },
    /// The received bytes do not form a payload.
    #[error(transparent)]
    Sample(#[from] SampleError),
}

/// One end of a connected stream socket.
#[derive(Debug)]
pub struct UdsChannel {
    stream: UnixStream,
    path: String,
    buf: Vec<u8>,
}

impl UdsChannel {
    fn new(stream: UnixStream, path: String) -> Self {
        Self {
            stream,
            path,
            buf: vec![0; MAX_PAYLOAD],
        }
    }

    fn io(&self, what: &'static str) -> impl FnOnce(io::Error) -> UdsError + '_ {
        move |source| UdsError::Io {
            what,
            path: self.path.clone(),
            source,
        }
    }

    /// Two connected ends (for two threads of one process).
    pub fn pair() -> Result<(Self, Self), UdsError> {
        let (a, b) = UnixStream::pair().map_err(|source| UdsError::Io {
            what: "pair",
            path: String::new(),
            source,
        })?;
        Ok((Self::new(a, String::new()), Self::new(b, String::new())))
    }

    /// Connects to a [`UdsListener`] at `path`, retrying every millisecond until it exists or
    /// `timeout` has passed.
    pub fn connect(path: &Path, timeout: Duration) -> Result<Self, UdsError> {
        let start = Instant::now();
        loop {
            match UnixStream::connect(path) {
                Ok(stream) => return Ok(Self::new(stream, path.display().to_string())),
                Err(e)
                    if start.elapsed() < timeout
                        && matches!(
                            e.kind(),
                            io::ErrorKind::NotFound | io::ErrorKind::ConnectionRefused
                        ) =>
                {
                    std::thread::sleep(Duration::from_millis(1));
                }
                Err(source) => {
                    return Err(UdsError::Io {
                        what: "connect",
                        path: path.display().to_string(),
                        source,
                    })
                }
            }
        }
    }

    /// Sets the read and write timeouts (`None`: block forever).
    pub fn set_timeout(&self, timeout: Option<Duration>) -> Result<(), UdsError> {
        self.stream
            .set_read_timeout(timeout)
            .and_then(|()| self.stream.set_write_timeout(timeout))
            .map_err(self.io("configure"))
    }

    /// Writes the payload's bytes.
    pub fn send<T: WireBytes>(&mut self, value: &T) -> Result<(), UdsError> {
        let bytes = value.as_bytes();
        let result = self.stream.write_all(bytes);
        result.map_err(self.io("send"))
    }

    /// Reads exactly one payload's bytes. Checks only the length; validate the payload
    /// afterwards.
    pub fn recv<T: WireBytes>(&mut self) -> Result<T, UdsError> {
        let n = size_of::<T>();
        let result = self.stream.read_exact(&mut self.buf[..n]);
        result.map_err(self.io("receive"))?;
        Ok(T::from_bytes(&self.buf[..n])?)
    }
}

/// A listening socket at a path; removes the socket file when dropped.
#[derive(Debug)]
pub struct UdsListener {
    listener: UnixListener,
    path: PathBuf,
}

impl UdsListener {
    /// Binds at `path` (removing a stale socket file first).
    pub fn bind(path: &Path) -> Result<Self, UdsError> {
        let io = |what| {
            move |source| UdsError::Io {
                what,
                path: path.display().to_string(),
                source,
            }
        };
        match std::fs::remove_file(path) {
            Ok(()) => {}
            Err(e) if e.kind() == io::ErrorKind::NotFound => {}
            Err(e) => return Err(io("bind")(e)),
        }
        let listener = UnixListener::bind(path).map_err(io("bind"))?;
        Ok(Self {
            listener,
            path: path.to_owned(),
        })
    }

    /// Accepts one connection, waiting at most `timeout`.
    pub fn accept(&self, timeout: Duration) -> Result<UdsChannel, UdsError> {
        let io = |what| {
            move |source| UdsError::Io {
                what,
                path: self.path.display().to_string(),
                source,
            }
        };
        self.listener.set_nonblocking(true).map_err(io("accept"))?;
        let start = Instant::now();
        let stream = loop {
            match self.listener.accept() {
                Ok((stream, _)) => break stream,
                Err(e) if e.kind() == io::ErrorKind::WouldBlock && start.elapsed() < timeout => {
                    std::thread::sleep(Duration::from_millis(1));
                }
                Err(e) => return Err(io("accept")(e)),
            }
        };
        stream.set_nonblocking(false).map_err(io("accept"))?;
        Ok(UdsChannel::new(stream, self.path.display().to_string()))
    }

    /// The socket path.
    pub fn path(&self) -> &Path {
        &self.path
    }
}

impl Drop for UdsListener {
    fn drop(&mut self) {
        // Best effort: the file may already be gone.
        let _ = std::fs::remove_file(&self.path);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use shared_types::sample::SensorSample;
    use shared_types::wire::Done;

    #[test]
    fn uds_round_trip_same_bytes() {
        let (mut sim, mut policy) = UdsChannel::pair().expect("socket pair");
        let mut obs = ObservationSample::new(1, 3, Done::Running, SensorSample::default());
        obs.sensor.q_joint[2] = 0.5;
        sim.send(&obs).expect("send observation");
        let got: ObservationSample = policy.recv().expect("receive observation");
        assert_eq!(got.as_bytes(), obs.as_bytes());
        let action = ActionSample::new(1, 3, [0.25; 12]);
        policy.send(&action).expect("send action");
        let back: ActionSample = sim.recv().expect("receive action");
        assert_eq!(back, action);
        assert_eq!(back.admit(1, 3), Ok(shared_types::wire::Admit::Fresh));
    }

    #[test]
    fn uds_listener_connect_and_timeout() {
        let path =
            std::env::temp_dir().join(format!("quadsim-uds-test-{}.sock", std::process::id()));
        let listener = UdsListener::bind(&path).expect("bind");
        assert!(matches!(
            listener.accept(Duration::from_millis(20)),
            Err(UdsError::Io { what: "accept", .. })
        ));
        let client = std::thread::spawn({
            let path = path.clone();
            move || UdsChannel::connect(&path, Duration::from_secs(5))
        });
        let mut server = listener.accept(Duration::from_secs(5)).expect("accept");
        let mut client = client.join().expect("join").expect("connect");
        client.send(&ControlRequest::stats()).expect("send");
        let req: ControlRequest = server.recv().expect("recv");
        assert_eq!(req, ControlRequest::stats());
        server
            .set_timeout(Some(Duration::from_millis(10)))
            .expect("timeout");
        assert!(server.recv::<ControlRequest>().is_err());
        drop(listener);
        assert!(!path.exists());
    }
}
