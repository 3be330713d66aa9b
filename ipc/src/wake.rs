//! The futex wake-up: a blocking wait that is not a socket.
//!
//! iceoryx2 0.10's `ipc::Service` wakes a listener through a Unix datagram socket
//! (`iceoryx2-cal`'s `UnixDatagramShmCountingBitSet`): a `sendto` and a `recvfrom` per
//! notification, so its blocking round trip cannot beat a plain Unix socket. `iceoryx2-cal`
//! also has a shared-memory semaphore trigger (`SemaphoreShmCountingBitSet`, a process-shared
//! `sem_t`), but a service picks its event implementation through the `Service` trait, whose
//! `ServiceInternal` supertrait is iceoryx2's own: no other crate can make a service with it.
//!
//! So quadsim keeps one small segment per instance, `/dev/shm/qs_u<uid>_<instance>_wake.futex`,
//! with one [`Slot`] per direction (towards the policy side, towards the sim side): a sequence
//! word that the sender increments after each sample, and a count of sleepers. The receiver
//! reads the sequence, polls its ports, and only when they are empty sleeps with `FUTEX_WAIT`
//! on the sequence word (a shared mapping, so no `FUTEX_PRIVATE_FLAG`); the kernel returns at
//! once if the word moved since it was read, so no wake-up is lost. The sender calls
//! `FUTEX_WAKE` only when someone sleeps. A receiver that waits this way says so in its slot,
//! and the sender then skips iceoryx2's socket notification, which nobody would read.
//!
//! The sim side creates the segment and removes it when it goes; the policy side opens it once
//! it exists.

use std::fs::OpenOptions;
use std::os::unix::fs::{MetadataExt, OpenOptionsExt};
use std::os::unix::io::AsRawFd;
use std::path::{Path, PathBuf};
use std::sync::atomic::{fence, AtomicU32, Ordering};
use std::time::Duration;

use crate::names::InstanceName;
use crate::shm::SHM_DIR;

/// The last part of the segment's name.
pub const WAKE_SUFFIX: &str = "wake.futex";

/// Bytes of the segment.
const SEGMENT_LEN: usize = 256;
/// The slots' offsets from the start: each on its own 64-byte cache line, apart from the magic
/// word's, so the two directions never share a line.
const TO_POLICY_OFFSET: usize = 64;
const TO_SIM_OFFSET: usize = 192;
/// Marks an initialized segment (its first word).
const MAGIC: u32 = 0x7153_6b57;

/// The direction a slot carries.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Direction {
    /// Sim → policy: observations.
    ToPolicy,
    /// Policy → sim: actions.
    ToSim,
}

/// One direction's words.
#[repr(C)]
pub struct Slot {
    /// Incremented after every sample sent this way.
    seq: AtomicU32,
    /// Receivers inside `FUTEX_WAIT`.
    sleepers: AtomicU32,
    /// 1 while the receiver waits on the futex only (then no iceoryx2 notification is needed).
    futex_receiver: AtomicU32,
}

impl Slot {
    /// The sequence word now (read before polling).
    pub fn seq(&self) -> u32 {
        self.seq.load(Ordering::Acquire)
    }

    /// Sender: one more sample is out; wakes a sleeper. Returns whether the receiver also
    /// wants iceoryx2's notification.
    pub fn notify(&self) -> bool {
        self.seq.fetch_add(1, Ordering::Release);
        // Pairs with the fence in `declare`: either the receiver's poll sees the sample, or
        // this load sees its mode change.
        fence(Ordering::SeqCst);
        if self.sleepers.load(Ordering::Acquire) > 0 {
            futex_wake(&self.seq);
        }
        self.futex_receiver.load(Ordering::Relaxed) == 0
    }

    /// Receiver: from now on waits on the futex (`true`) or on iceoryx2's listener.
    pub fn declare(&self, futex: bool) {
        if (self.futex_receiver.load(Ordering::Relaxed) == 1) != futex {
            self.futex_receiver
                .store(u32::from(futex), Ordering::SeqCst);
        }
        fence(Ordering::SeqCst);
    }

    /// Receiver: sleeps until the sequence word differs from `seen` or `timeout` passes.
    /// Spurious returns are allowed (the caller polls again).
    pub fn sleep(&self, seen: u32, timeout: Duration) {
        self.sleepers.fetch_add(1, Ordering::SeqCst);
        if self.seq.load(Ordering::SeqCst) == seen {
            futex_wait(&self.seq, seen, timeout);
        }
        self.sleepers.fetch_sub(1, Ordering::SeqCst);
    }
}

/// `FUTEX_WAIT` on a shared word (no private flag: the word is in a shared mapping).
fn futex_wait(word: &AtomicU32, expected: u32, timeout: Duration) {
    let ts = libc::timespec {
        tv_sec: timeout.as_secs().min(i64::MAX as u64) as libc::time_t,
        tv_nsec: timeout.subsec_nanos() as libc::c_long,
    };
    // SAFETY: `word` is a live, aligned u32 in a shared mapping; `ts` outlives the call. The
    // result is ignored: EAGAIN (the word moved), EINTR and ETIMEDOUT all mean "poll again".
    unsafe {
        libc::syscall(
            libc::SYS_futex,
            word.as_ptr(),
            libc::FUTEX_WAIT,
            expected,
            &ts as *const libc::timespec,
        );
    }
}

/// `FUTEX_WAKE` of one sleeper on a shared word.
fn futex_wake(word: &AtomicU32) {
    // SAFETY: `word` is a live, aligned u32 in a shared mapping.
    unsafe {
        libc::syscall(libc::SYS_futex, word.as_ptr(), libc::FUTEX_WAKE, 1u32);
    }
}

/// Why the wake segment could not be made or opened.
#[derive(Debug, thiserror::Error)]
pub enum WakeError {
    /// The file could not be created, sized, checked or mapped.
    #[error("{path}: cannot {op} the futex wake segment: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// What failed.
        op: &'static str,
        /// The OS's error.
        #[source]
        source: std::io::Error,
    },
}

/// The mapped segment of an instance. The sim side's copy removes the file when dropped.
pub struct WakeSegment {
    base: *mut u8,
    path: PathBuf,
    owner: bool,
}

impl WakeSegment {
    /// The segment's path for `instance`.
    pub fn path(instance: &InstanceName) -> PathBuf {
        Path::new(SHM_DIR).join(format!("{}{WAKE_SUFFIX}", instance.file_prefix()))
    }

    /// Sim side: creates (or takes over) the segment, owner-only, and removes it on drop.
    pub fn create(instance: &InstanceName) -> Result<Self, WakeError> {
        let path = Self::path(instance);
        let io = |op, source| WakeError::Io {
            path: path.clone(),
            op,
            source,
        };
        let file = OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .mode(0o600)
            .custom_flags(libc::O_NOFOLLOW)
            .open(&path)
            .map_err(|e| io("create", e))?;
        file.set_len(SEGMENT_LEN as u64)
            .map_err(|e| io("size", e))?;
        let base = map(&file).map_err(|e| io("map", e))?;
        let seg = Self {
            base,
            path,
            owner: true,
        };
        // A leftover of a server that died may hold a sleeper count or a mode: start clean.
        for dir in [Direction::ToPolicy, Direction::ToSim] {
            let slot = seg.slot(dir);
            slot.sleepers.store(0, Ordering::Relaxed);
            slot.futex_receiver.store(0, Ordering::Relaxed);
        }
        seg.magic().store(MAGIC, Ordering::Release);
        Ok(seg)
    }

    /// Policy side: opens the segment if the sim side has made it (`None` otherwise).
    pub fn open(instance: &InstanceName) -> Option<Self> {
        let path = Self::path(instance);
        let file = OpenOptions::new()
            .read(true)
            .write(true)
            .custom_flags(libc::O_NOFOLLOW)
            .open(&path)
            .ok()?;
        let meta = file.metadata().ok()?;
        // SAFETY: geteuid has no preconditions.
        let me = unsafe { libc::geteuid() };
        if !meta.is_file() || meta.len() < SEGMENT_LEN as u64 || meta.uid() != me {
            return None;
        }
        let base = map(&file).ok()?;
        let seg = Self {
            base,
            path,
            owner: false,
        };
        (seg.magic().load(Ordering::Acquire) == MAGIC).then_some(seg)
    }

    fn magic(&self) -> &AtomicU32 {
        // SAFETY: the mapping is SEGMENT_LEN bytes, page-aligned, and lives as long as `self`.
        unsafe { &*(self.base as *const AtomicU32) }
    }

    /// The slot of one direction.
    pub fn slot(&self, dir: Direction) -> &Slot {
        let offset = match dir {
            Direction::ToPolicy => TO_POLICY_OFFSET,
            Direction::ToSim => TO_SIM_OFFSET,
        };
        // SAFETY: both offsets leave a whole `Slot` (12 bytes, align 4) inside the SEGMENT_LEN
        // mapping, which lives as long as `self`; its words are only used atomically.
        unsafe { &*(self.base.add(offset) as *const Slot) }
    }
}

/// Removes `instance`'s wake segment when no server holds the instance's serving lock: what a
/// server killed with `kill -9` leaves. A server takes the lock before it makes the segment, so
/// a live one's segment is never removed.
pub fn remove_if_stale(instance: &InstanceName) {
    let path = WakeSegment::path(instance);
    // SAFETY: getuid cannot fail.
    let me = unsafe { libc::getuid() };
    let ours =
        std::fs::symlink_metadata(&path).is_ok_and(|m| m.file_type().is_file() && m.uid() == me);
    if ours && crate::lock::holder(&crate::lock::lock_path(instance)).is_none() {
        let _ = std::fs::remove_file(&path);
    }
}

impl Drop for WakeSegment {
    fn drop(&mut self) {
        // SAFETY: `base` is the start of a SEGMENT_LEN mapping made by `map` and not used after.
        unsafe { libc::munmap(self.base.cast(), SEGMENT_LEN) };
        if self.owner {
            let _ = std::fs::remove_file(&self.path);
        }
    }
}

fn map(file: &std::fs::File) -> std::io::Result<*mut u8> {
    // SAFETY: a fresh shared mapping of an open file of at least SEGMENT_LEN bytes.
    let p = unsafe {
        libc::mmap(
            std::ptr::null_mut(),
            SEGMENT_LEN,
            libc::PROT_READ | libc::PROT_WRITE,
            libc::MAP_SHARED,
            file.as_raw_fd(),
            0,
        )
    };
    if p == libc::MAP_FAILED {
        Err(std::io::Error::last_os_error())
    } else {
        Ok(p.cast())
    }
}
