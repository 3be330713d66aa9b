//! Errors of a recording; each names the file it concerns.

use std::path::PathBuf;

use crate::rerun;

/// Why a recording could not be made.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    /// The file could not be created (missing directory, permissions …).
    #[error("cannot create Rerun recording {}: {source}", .path.display())]
    Create {
        /// The recording's path.
        path: PathBuf,
        /// Rerun's error.
        #[source]
        source: rerun::RecordingStreamError,
    },
    /// Rerun refused data while writing.
    #[error("cannot write to Rerun recording {}: {source}", .path.display())]
    Write {
        /// The recording's path.
        path: PathBuf,
        /// Rerun's error.
        #[source]
        source: rerun::RecordingStreamError,
    },
    /// Flushing to disk failed or timed out.
    #[error("cannot flush Rerun recording {}: {source}", .path.display())]
    Flush {
        /// The recording's path.
        path: PathBuf,
        /// Rerun's error.
        #[source]
        source: rerun::sink::SinkFlushError,
    },
    /// The finished file could not be checked.
    #[error("cannot read back Rerun recording {}: {source}", .path.display())]
    Io {
        /// The recording's path.
        path: PathBuf,
        /// The I/O error.
        #[source]
        source: std::io::Error,
    },
    /// The finished file is empty: the writer thread failed (Rerun logs why).
    #[error("Rerun recording {} is empty after closing it", .path.display())]
    Empty {
        /// The recording's path.
        path: PathBuf,
    },
    /// The robot, terrain or options are unusable.
    #[error("invalid input for Rerun recording {}: {reason}", .path.display())]
    InvalidInput {
        /// The recording's path.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
    /// A step's data is unusable; nothing of the step was written.
    #[error("invalid step {step} for Rerun recording {}: {reason}", .path.display())]
    InvalidStep {
        /// The recording's path.
        path: PathBuf,
        /// The step's index.
        step: u64,
        /// What is wrong.
        reason: String,
    },
}
