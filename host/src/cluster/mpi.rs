//! The MPI job (feature `mpi`): rsmpi over the system's MPI library.

use super::{ClusterError, Processes};
use mpi::datatype::PartitionMut;
use mpi::environment::Universe;
use mpi::topology::SimpleCommunicator;
use mpi::traits::{Communicator, CommunicatorCollectives};
use mpi::Threading;
use std::sync::Mutex;

/// Environment variables an MPI launcher sets in the processes it starts
/// (Open MPI's mpirun, MPICH's Hydra, Slurm's srun with PMI or PMIx).
const LAUNCHER_VARIABLES: [&str; 4] = ["OMPI_COMM_WORLD_SIZE", "PMI_SIZE", "PMI_RANK", "PMIX_RANK"];

/// This process's place in an MPI job: MPI ends when it is dropped.
pub struct Job {
    universe: Universe,
    size: usize,
}

impl Job {
    /// How many processes the job has.
    pub fn size(&self) -> usize {
        self.size
    }

    /// Ends the whole job at once with `code` (every process, not only
    /// this one): for an error that other processes may not share, which
    /// would leave them waiting for this one forever.
    pub fn abort(&self, code: i32) -> ! {
        self.universe.world().abort(code)
    }
}

/// MPI_COMM_WORLD, used by one thread at a time.
struct World(SimpleCommunicator);

// SAFETY: MPI is initialised with `Threading::Serialized` or more, which
// allows calls from any thread as long as no two are concurrent, and every
// call goes through the `Mutex` in `Mpi`.
unsafe impl Send for World {}

struct Mpi {
    world: Mutex<World>,
    rank: usize,
    size: usize,
}

impl Processes for Mpi {
    fn rank(&self) -> usize {
        self.rank
    }

    fn size(&self) -> usize {
        self.size
    }

    fn all_gather(&self, mine: &[u8]) -> Result<Vec<Vec<u8>>, ClusterError> {
        let world = self.world.lock().map_err(|_| ClusterError::Mpi("an exchange was interrupted".into()))?;
        let world = &world.0;
        let len = i32::try_from(mine.len())
            .map_err(|_| ClusterError::Mpi(format!("{} bytes do not fit one MPI message", mine.len())))?;
        let mut counts = vec![0i32; self.size];
        world.all_gather_into(&len, &mut counts[..]);
        let mut displs = Vec::with_capacity(self.size);
        let mut total = 0i32;
        for &c in &counts {
            displs.push(total);
            total = total
                .checked_add(c)
                .ok_or_else(|| ClusterError::Mpi("the results exceed one MPI message".into()))?;
        }
        let mut buf = vec![0u8; total as usize];
        {
            let mut partition = PartitionMut::new(&mut buf[..], &counts[..], &displs[..]);
            world.all_gather_varcount_into(mine, &mut partition);
        }
        Ok(counts.iter().zip(&displs).map(|(&c, &d)| buf[d as usize..(d + c) as usize].to_vec()).collect())
    }
}

/// Whether an MPI launcher started this process.
pub fn launched() -> bool {
    LAUNCHER_VARIABLES.iter().any(|v| std::env::var_os(v).is_some())
}

/// Joins the MPI job this process was started in ([`super::join`]), if an
/// MPI launcher started it; `None` otherwise (one process, no MPI).
pub fn join_if_launched() -> Result<Option<Job>, ClusterError> {
    if !launched() {
        return Ok(None);
    }
    let (universe, threading) = mpi::initialize_with_threading(Threading::Serialized)
        .ok_or_else(|| ClusterError::Mpi("MPI was already initialised".into()))?;
    if threading < Threading::Serialized {
        return Err(ClusterError::Mpi(format!(
            "the MPI library offers {threading:?} threading; flocktune needs Serialized"
        )));
    }
    let world = universe.world();
    let (rank, size) = (world.rank() as usize, world.size() as usize);
    super::join(Box::new(Mpi { world: Mutex::new(World(world)), rank, size }))
        .map_err(|_| ClusterError::Mpi("joined an MPI job twice".into()))?;
    Ok(Some(Job { universe, size }))
}
