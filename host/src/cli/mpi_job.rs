//! The command line in an MPI job (feature `mpi`): the first process
//! speaks for the job; the others' standard output and error go to
//! `/dev/null`, except for an error of their own.

use flocktune::cluster::mpi::{join_if_launched, Job};
use flocktune::cluster::ClusterError;
use std::io::Write as _;
use std::os::fd::{FromRawFd as _, OwnedFd, RawFd};

/// This process's place in the MPI job it was started in.
pub(crate) struct JobGuard {
    job: Job,
    rank: usize,
    /// The standard error this process had before it was silenced.
    stderr: Option<OwnedFd>,
}

/// Joins the MPI job this process was started in, if any (`None` when no
/// MPI launcher started it), and silences every process but the first.
pub(crate) fn join() -> Result<Option<JobGuard>, ClusterError> {
    let Some(job) = join_if_launched()? else { return Ok(None) };
    let rank = flocktune::cluster::rank();
    let stderr = if rank == 0 { None } else { silence() };
    if rank == 0 && job.size() > 1 {
        explain_when_stopped();
    }
    Ok(Some(JobGuard { job, rank, stderr }))
}

/// What the first process says when the MPI launcher stops it because
/// another process of the job died.
const STOPPED: &[u8] = b"error: the MPI job was stopped: one of its processes died or was killed \
(the launcher names it); an optimisation keeps the checkpoint of its last finished \
generation: run the same command again with --resume, on any number of processes\n";

/// Says [`STOPPED`] on standard error when the launcher ends this process
/// with SIGTERM (as Open MPI does to the others when one dies).
fn explain_when_stopped() {
    extern "C" fn on_term(_: libc::c_int) {
        // SAFETY: write and _exit are async-signal-safe; STOPPED is static.
        unsafe {
            libc::write(2, STOPPED.as_ptr().cast(), STOPPED.len());
            libc::_exit(143);
        }
    }
    // SAFETY: installs a handler that only calls async-signal-safe functions.
    unsafe {
        libc::signal(libc::SIGTERM, on_term as extern "C" fn(libc::c_int) as libc::sighandler_t);
    }
}

impl JobGuard {
    /// Reports `e` and, in a job of several processes, ends all of them
    /// (the others would otherwise wait for this one forever). Each
    /// generation's checkpoint is already in place, so the run resumes
    /// with `--resume` and any number of processes.
    pub(crate) fn fail(&self, e: &anyhow::Error) {
        if self.job.size() < 2 {
            return;
        }
        let line = format!("error: process {} of {}: {e:#}\n", self.rank, self.job.size());
        match &self.stderr {
            Some(fd) => {
                if let Ok(fd) = fd.try_clone() {
                    let _ = std::fs::File::from(fd).write_all(line.as_bytes());
                }
            }
            None => {
                let _ = std::io::stderr().write_all(line.as_bytes());
            }
        }
        self.job.abort(1)
    }
}

/// Points standard output and error at `/dev/null`; the old standard
/// error, to report this process's own error.
fn silence() -> Option<OwnedFd> {
    // SAFETY: dup, open and dup2 on this process's own descriptors; the
    // duplicate is owned by the returned OwnedFd alone.
    unsafe {
        let saved: RawFd = libc::dup(2);
        let null = libc::open(c"/dev/null".as_ptr(), libc::O_WRONLY);
        if null >= 0 {
            libc::dup2(null, 1);
            libc::dup2(null, 2);
            libc::close(null);
        }
        (saved >= 0).then(|| OwnedFd::from_raw_fd(saved))
    }
}
