//! Evaluations spread over the processes of an MPI job, or kept in one.
//!
//! Every process of a job runs the same command with the same settings
//! and the same seeded generators (SPMD): they draw the same strings and
//! the same trials, in the same order. Where the work fans out (a
//! generation's simulations, a verification's trials), [`map_ordered`]
//! gives each process an equal block of the indices, runs its block on
//! its own threads, and exchanges the results (encoded exactly, with
//! postcard) so that every process holds all of them, in index order.
//! What follows is then the same computation on every process, which is
//! why the outputs do not depend on the number of processes. Only the
//! first process ([`is_root`]) writes files and prints.
//!
//! Without the `mpi` feature, or when the program was not started by an
//! MPI launcher, there is one process and [`map_ordered`] is a parallel
//! map on the calling thread pool.

#[cfg(feature = "mpi")]
pub mod mpi;

use rayon::prelude::*;
use serde::de::DeserializeOwned;
use serde::Serialize;
use std::fmt;
use std::sync::OnceLock;

/// Why spreading work over the processes failed.
#[derive(Clone, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum ClusterError {
    /// Another process could not do its share; its error.
    Remote {
        /// The process (rank).
        rank: usize,
        /// Its error, as it put it.
        message: String,
    },
    /// Another process's results could not be decoded.
    Garbled {
        /// The process (rank).
        rank: usize,
    },
    /// The MPI library could not be started or used.
    Mpi(String),
}

impl fmt::Display for ClusterError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Remote { rank, message } => write!(f, "process {rank} of the MPI job: {message}"),
            Self::Garbled { rank } => {
                write!(f, "the results of process {rank} of the MPI job arrived garbled")
            }
            Self::Mpi(e) => write!(f, "MPI: {e}"),
        }
    }
}

impl std::error::Error for ClusterError {}

/// The processes of a job, as [`map_ordered`] needs them.
pub trait Processes: Send + Sync {
    /// This process's rank, 0 to `size() - 1`.
    fn rank(&self) -> usize;
    /// How many processes the job has.
    fn size(&self) -> usize;
    /// Sends `mine` to every process and returns every process's bytes,
    /// by rank (this one's included). Every process must call it the same
    /// number of times.
    fn all_gather(&self, mine: &[u8]) -> Result<Vec<Vec<u8>>, ClusterError>;
}

static PROCESSES: OnceLock<Box<dyn Processes>> = OnceLock::new();

/// Makes `processes` the job this program belongs to; it can be set once,
/// before any work (later calls hand it back).
pub fn join(processes: Box<dyn Processes>) -> Result<(), Box<dyn Processes>> {
    PROCESSES.set(processes)
}

/// This process's rank (0 without a job).
pub fn rank() -> usize {
    PROCESSES.get().map_or(0, |p| p.rank())
}

/// How many processes share the work (1 without a job).
pub fn size() -> usize {
    PROCESSES.get().map_or(1, |p| p.size())
}

/// Whether this process writes the outputs: the first of the job.
pub fn is_root() -> bool {
    rank() == 0
}

/// The indices `lo..hi` that process `rank` of `size` runs out of `n`:
/// consecutive blocks whose lengths differ by at most one.
pub const fn block(n: usize, rank: usize, size: usize) -> (usize, usize) {
    (n * rank / size, n * (rank + 1) / size)
}

/// `f(0), ..., f(n - 1)` in order, each computed once somewhere in the
/// job (in parallel on each process's thread pool) and known to every
/// process afterwards.
///
/// An error of `f` on this process is returned as it is; one on another
/// process as `remote(ClusterError::Remote { .. })` (the same error, as
/// text), so every process stops at the same point.
pub fn map_ordered<T, E, F>(n: usize, f: F, remote: impl Fn(ClusterError) -> E) -> Result<Vec<T>, E>
where
    T: Serialize + DeserializeOwned + Send,
    E: fmt::Display + Send,
    F: Fn(usize) -> Result<T, E> + Sync + Send,
{
    let Some(processes) = PROCESSES.get().filter(|p| p.size() > 1) else {
        return (0..n).into_par_iter().map(f).collect();
    };
    let (me, size) = (processes.rank(), processes.size());
    let (lo, hi) = block(n, me, size);
    let mine: Result<Vec<T>, E> = (lo..hi).into_par_iter().map(&f).collect();
    let shared: Result<&Vec<T>, String> = mine.as_ref().map_err(|e| e.to_string());
    let bytes = postcard::to_allocvec(&shared).map_err(|e| remote(ClusterError::Mpi(e.to_string())))?;
    let all = processes.all_gather(&bytes).map_err(&remote)?;
    let mut mine = Some(mine?);
    let mut out = Vec::with_capacity(n);
    for (rank, part) in all.iter().enumerate() {
        if rank == me {
            // Our own block, as computed (not decoded).
            out.extend(mine.take().into_iter().flatten());
            continue;
        }
        let decoded: Result<Vec<T>, String> =
            postcard::from_bytes(part).map_err(|_| remote(ClusterError::Garbled { rank }))?;
        let part = decoded.map_err(|message| remote(ClusterError::Remote { rank, message }))?;
        let (lo, hi) = block(n, rank, size);
        if part.len() != hi - lo {
            return Err(remote(ClusterError::Garbled { rank }));
        }
        out.extend(part);
    }
    Ok(out)
}
