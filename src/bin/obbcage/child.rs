//! One model of a batch in its own process: started, watched against the clock, killed when it
//! runs too long, and its end read from the kernel (exit code or signal, peak memory).

use std::fs::File;
use std::os::unix::process::CommandExt;
use std::path::Path;
use std::process::{Command, Stdio};
use std::thread::sleep;
use std::time::{Duration, Instant};

/// How a child ended.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Ending {
    /// It exited with this code.
    Exited(i32),
    /// A signal ended it (an abort, a crash, the kernel's out-of-memory killer).
    Signaled(i32),
    /// It ran past the timeout and was killed.
    TimedOut,
}

/// What a child run leaves behind.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Run {
    pub(crate) ending: Ending,
    pub(crate) seconds: f64,
    /// Peak resident memory, in MiB (the kernel's `ru_maxrss`).
    pub(crate) peak_memory_mib: f64,
}

/// Limits a child runs under.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Limits {
    pub(crate) timeout: Duration,
    /// Address-space cap in bytes (`RLIMIT_AS`), if any: past it allocations fail in the child.
    pub(crate) memory_bytes: Option<u64>,
}

/// Runs `command` to its end, its standard error into `log`, under `limits`.
pub(crate) fn run(mut command: Command, log: &Path, limits: Limits) -> std::io::Result<Run> {
    let log = File::create(log)?;
    command
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::from(log));
    let memory = limits.memory_bytes;
    // SAFETY: the closure runs in the forked child before exec and calls only async-signal-safe
    // functions (prctl, setrlimit), allocating nothing.
    unsafe {
        command.pre_exec(move || {
            // A batch that is killed takes its children with it instead of leaving them running.
            libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGKILL);
            if let Some(bytes) = memory {
                let limit = libc::rlimit {
                    rlim_cur: bytes,
                    rlim_max: bytes,
                };
                if libc::setrlimit(libc::RLIMIT_AS, &limit) != 0 {
                    return Err(std::io::Error::last_os_error());
                }
            }
            Ok(())
        });
    }
    let start = Instant::now();
    let child = command.spawn()?;
    let pid = child.id() as libc::pid_t;
    let exited = Exit::watch(pid);
    let mut timed_out = false;
    loop {
        let (done, status, usage) = wait(pid, !timed_out)?;
        if done {
            let seconds = start.elapsed().as_secs_f64();
            let ending = if timed_out {
                Ending::TimedOut
            } else if libc::WIFEXITED(status) {
                Ending::Exited(libc::WEXITSTATUS(status))
            } else {
                Ending::Signaled(libc::WTERMSIG(status))
            };
            return Ok(Run {
                ending,
                seconds,
                peak_memory_mib: usage.ru_maxrss as f64 / 1024.0,
            });
        }
        let left = limits.timeout.saturating_sub(start.elapsed());
        if left.is_zero() {
            // SAFETY: `pid` is our child and not yet reaped, so the number is still its.
            unsafe { libc::kill(pid, libc::SIGKILL) };
            timed_out = true;
            continue;
        }
        exited.wait(left);
    }
}

/// Waits for a child's end without reaping it: on a pidfd where the kernel has them (Linux
/// 5.3 and later), so the wait ends the moment the child does; else in short sleeps.
struct Exit {
    pidfd: Option<libc::c_int>,
    poll: std::cell::Cell<Duration>,
}

impl Exit {
    fn watch(pid: libc::pid_t) -> Exit {
        // SAFETY: a plain system call on our own child's number.
        let fd = unsafe { libc::syscall(libc::SYS_pidfd_open, pid, 0) };
        Exit {
            pidfd: (fd >= 0).then_some(fd as libc::c_int),
            poll: std::cell::Cell::new(Duration::from_millis(2)),
        }
    }

    /// Returns when the child may have ended, or after `at_most`.
    fn wait(&self, at_most: Duration) {
        match self.pidfd {
            Some(fd) => {
                let mut p = libc::pollfd {
                    fd,
                    events: libc::POLLIN,
                    revents: 0,
                };
                let ms = at_most.as_millis().clamp(1, i32::MAX as u128) as libc::c_int;
                // SAFETY: one valid pollfd; an interrupted poll just returns early.
                unsafe { libc::poll(&mut p, 1, ms) };
            }
            None => {
                let step = self.poll.get();
                sleep(step.min(at_most));
                self.poll.set((step * 2).min(Duration::from_millis(50)));
            }
        }
    }
}

impl Drop for Exit {
    fn drop(&mut self) {
        if let Some(fd) = self.pidfd {
            // SAFETY: our own descriptor, closed once.
            unsafe { libc::close(fd) };
        }
    }
}

/// `wait4` on `pid`: blocking unless `poll`; returns whether it ended, its status and its
/// resource use.
fn wait(pid: libc::pid_t, poll: bool) -> std::io::Result<(bool, i32, libc::rusage)> {
    let mut status = 0;
    // SAFETY: rusage is plain data that wait4 fills in.
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    let flags = if poll { libc::WNOHANG } else { 0 };
    loop {
        // SAFETY: valid pointers to locals; `pid` is our unreaped child.
        let r = unsafe { libc::wait4(pid, &mut status, flags, &mut usage) };
        if r == pid {
            return Ok((true, status, usage));
        }
        if r == 0 {
            return Ok((false, 0, usage));
        }
        let e = std::io::Error::last_os_error();
        if e.kind() != std::io::ErrorKind::Interrupted {
            return Err(e);
        }
    }
}
