//! The two POSIX calls the program makes outside SUNDIALS, behind safe functions: the exclusive
//! lock of an output folder and the liveness check of the process that left a
//! temporary file. With `src/sundials/` and `src/kernels/`, the only `unsafe` code in the crate
//! (`lib.rs` denies it elsewhere).

use std::fs::File;
use std::io;
use std::os::unix::io::AsRawFd;

/// Outcome of [`try_lock_exclusive`].
#[derive(Debug)]
pub enum Lock {
    /// The lock is held through `file` until it is closed (or the process dies).
    Taken,
    /// Another open file description holds it.
    HeldElsewhere,
    /// The file system refused (e.g. no flock on it): the error.
    Unsupported(io::Error),
}

/// Takes an exclusive, non-blocking `flock` on `file`.
pub fn try_lock_exclusive(file: &File) -> Lock {
    // SAFETY: flock on a file descriptor `file` owns for the duration of the call.
    let rc = unsafe { libc::flock(file.as_raw_fd(), libc::LOCK_EX | libc::LOCK_NB) };
    if rc == 0 {
        return Lock::Taken;
    }
    let e = io::Error::last_os_error();
    if e.raw_os_error() == Some(libc::EWOULDBLOCK) {
        Lock::HeldElsewhere
    } else {
        Lock::Unsupported(e)
    }
}

/// Whether a process with this pid exists (this one, or one we may not signal).
pub fn process_alive(pid: u32) -> bool {
    let Ok(raw) = libc::pid_t::try_from(pid) else {
        return false;
    };
    // SAFETY: kill with signal 0 sends nothing; it only checks for the process.
    pid == std::process::id()
        || unsafe { libc::kill(raw, 0) == 0 }
        || io::Error::last_os_error().raw_os_error() == Some(libc::EPERM)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_second_lock_on_the_same_file_is_refused_until_the_first_closes() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("lock");
        let a = File::create(&path).unwrap();
        assert!(matches!(try_lock_exclusive(&a), Lock::Taken));
        let b = File::open(&path).unwrap();
        assert!(matches!(try_lock_exclusive(&b), Lock::HeldElsewhere));
        drop(a);
        assert!(matches!(try_lock_exclusive(&b), Lock::Taken));
    }

    #[test]
    fn this_process_is_alive_and_a_pid_beyond_the_range_is_not() {
        assert!(process_alive(std::process::id()));
        assert!(!process_alive(u32::MAX));
    }
}
